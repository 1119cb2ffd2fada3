"""A model is what it was trained on, however it was made (issue 18 section 3, issue 21 item 14).

``build(name, dataset=train)`` and ``model.fit(train)`` attach the data's conventions; ``.keras``
files from ``model.save`` and ``ModelCheckpoint`` keep them; a model without them gets one clear
error for a BVH / Motion seed, never a backend shape error or output in normalised units.
"""
from __future__ import annotations

import warnings

import keras
import numpy as np
import pytest

import motionzoo
from motionzoo.cli import main
from motionzoo.conventions import ATTACH_HINT, Conventions, ConventionsError

TINY = dict(units=16)
DATA = dict(fps=30, window=20, step=10, batch_size=8, seed=0, cache_dir=False, verbose=0,
            cm_per_unit=2.5)
WHAT = "(normaliser, representation, skeleton, fps, window, cm per unit)"
BVH_NEEDS = ("must be put into the units, representation, joint order and frame rate it was trained "
             "on, and only they say which (raw arrays in the model's own units, (N, T, 3J), need none)")


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    """Two 120 fps synthetic takes (300 frames, 64 joints) and the hip height range at 30 fps."""
    paths = [str(p) for p in motionzoo.datasets.make_synthetic(
        tmp_path_factory.mktemp("corpus"), n_files=2, n_frames=300, seed=1)]
    hips = np.concatenate([motionzoo.read_bvh(p).positions()[:, 0, 1] for p in paths])
    return paths, (float(hips.min()), float(hips.max()))


@pytest.fixture(scope="module")
def global_train(corpus):
    return motionzoo.MotionSequence(corpus[0], **DATA)


@pytest.fixture(scope="module")
def local_train(corpus):
    return motionzoo.MotionSequence(corpus[0], targets="sequence", representation="local", **DATA)


def _fitted(name, train):
    keras.utils.set_random_seed(0)
    model = motionzoo.build(name, dataset=train, **TINY)
    model.fit(train, epochs=1, steps_per_epoch=2, verbose=0)
    return model


@pytest.fixture(scope="module")
def models(global_train, local_train):
    """Python-built models, the way the README shows: build(..., dataset=train) then fit."""
    return {"lstm3_small": _fitted("lstm3_small", global_train),
            "lstm3_long_small": _fitted("lstm3_long_small", local_train)}


def _bare(train):
    """A model built without its data (input_dim only): it carries no conventions."""
    keras.utils.set_random_seed(0)
    return motionzoo.build("lstm3_small", input_dim=train.n_features, window=20, **TINY)


def _same_conventions(a: Conventions, b: Conventions) -> None:
    assert a.get_config() == b.get_config()


# ------------------------------------------------------------------ attaching them
def test_build_with_a_dataset_attaches_its_conventions(models, global_train, local_train):
    for name, train in (("lstm3_small", global_train), ("lstm3_long_small", local_train)):
        conv = models[name].conventions
        assert isinstance(conv, Conventions)
        assert conv.fps == 30.0 and conv.window == 20 and conv.cm_per_unit == 2.5
        assert conv.representation_name == train.representation
        assert conv.skeleton == train.skeleton
        np.testing.assert_array_equal(conv.normalizer.mean_, train.normalizer.mean_)
        np.testing.assert_array_equal(conv.normalizer.scale_, train.normalizer.scale_)
    assert models["lstm3_long_small"].conventions.representation.n_features == 195
    # the model records the windows it is trained on, not the entry's default (200 / 60)
    assert models["lstm3_small"].window == 20
    assert models["lstm3_small"].zoo_config["data"]["window"] == 20


def test_fit_on_a_motion_sequence_attaches_its_conventions(global_train):
    model = _bare(global_train)
    assert model.conventions is None
    x, y = global_train[0]
    model.fit(x, y, epochs=1, verbose=0)                     # arrays say nothing about the data
    assert model.conventions is None
    model.fit(global_train, epochs=1, steps_per_epoch=1, verbose=0)
    _same_conventions(model.conventions, Conventions.from_dataset(global_train))
    assert model.conventions.fps == 30.0 and model.conventions.window == 20


def test_fit_replaces_conventions_with_those_of_the_data_it_is_fitted_on(global_train, corpus):
    other = motionzoo.MotionSequence(corpus[0], **{**DATA, "fps": 60, "cm_per_unit": None})
    model = _bare(global_train)
    model.fit(global_train, epochs=1, steps_per_epoch=1, verbose=0)
    model.fit(other, epochs=1, steps_per_epoch=1, verbose=0)
    assert model.conventions.fps == 60.0 and model.conventions.cm_per_unit is None


def test_fit_refuses_a_sequence_of_another_width(local_train):
    model = motionzoo.build("lstm3_small", input_dim=192, **TINY)
    with pytest.raises(ValueError) as caught:
        model.fit(local_train, epochs=1, verbose=0)
    assert str(caught.value) == (
        "MotionModel.fit: the MotionSequence has 195 values per frame (local representation, 64 "
        "joints), the model takes 192; build the model for this data with "
        "motionzoo.build(name, dataset=train)")
    assert model.conventions is None


def test_from_dataset_prefers_the_datasets_values_to_the_config(global_train):
    conv = Conventions.from_dataset(global_train, {"data": {"window": 60, "representation": "local"}})
    assert conv.window == 20 and conv.representation_name == "global"


def test_build_warns_when_the_dataset_is_not_the_entrys_data(global_train):
    with pytest.warns(UserWarning) as caught:
        model = motionzoo.build("lstm3_long_small", dataset=global_train, targets="next", **TINY)
    assert str(caught[0].message) == (
        "build('lstm3_long_small'): the dataset has representation 'global' (the entry's: "
        "'local'); the model is trained on the dataset's data and its conventions record them. "
        "Make the dataset as the entry says (MotionSequence(..., representation=...), or all three "
        "parts with motionzoo.runs.make_splits(motionzoo.model_config('lstm3_long_small'), paths)) "
        "to get the recipe")
    assert model.conventions.representation_name == "global"


def test_build_warns_that_fit_refuses_a_dataset_of_other_targets(global_train):
    with pytest.warns(UserWarning) as caught:
        motionzoo.build("lstm3_long_small", dataset=global_train, representation="global", **TINY)
    message = str(caught[0].message)
    assert message.startswith("build('lstm3_long_small'): the dataset has targets 'next' (the entry's: "
                              "'sequence'); ")
    assert ", but it predicts the entry's targets, so fit() refuses this dataset. " in message


@pytest.mark.parametrize("name, data, found, want", [
    ("lstm3_long_small", "global_train", "next", "sequence"),
    ("lstm3_small", "local_train", "sequence", "next"),
])
def test_fit_refuses_a_sequence_of_other_targets(name, data, found, want, request):
    # before: a (B, T, D) prediction against (B, D) targets failed inside Keras' loss with
    # "The size of tensor a (32) must match the size of tensor b (200)"
    train = request.getfixturevalue(data)
    with pytest.warns(UserWarning):   # build's own warning about the dataset
        model = motionzoo.build(name, dataset=train, **TINY)
    mode = {"next": "last", "sequence": "sequence"}[want]
    what = {"next": "the frame after each window", "sequence": "the next frame at every frame"}
    window, targets = motionzoo.model_config(name)["data"]["window"], want
    for kwargs, where in (({}, "the MotionSequence"), ({"validation_data": train}, "validation_data")):
        fit_on = train if where == "the MotionSequence" else None
        with pytest.raises(ValueError) as caught:
            model.fit(fit_on, epochs=1, verbose=0, **kwargs)
        assert str(caught.value) == (
            f"MotionModel.fit: {where} has targets={found!r} ({what[found]}), but this model "
            f"(output_mode={mode!r}) predicts {what[want]}; make the data with targets={want!r} "
            f"(motionzoo.split(paths, targets={want!r}, ...) or MotionSequence(..., "
            f"targets={want!r})); or all three parts as the entry {name!r} makes them (window "
            f"{window}, targets {targets!r}, ...): "
            f"motionzoo.runs.make_splits(motionzoo.model_config({name!r}), paths)")


def test_fine_tuning_on_data_of_another_normaliser_warns_and_the_models_own_does_not(corpus, tmp_path):
    paths = corpus[0]
    first = motionzoo.MotionSequence(paths[:1], **DATA)
    keras.utils.set_random_seed(0)
    model = motionzoo.build("lstm3_small", dataset=first, **TINY)
    other = motionzoo.MotionSequence(paths[1:], **DATA)   # its own normaliser, fitted on the other take
    with warnings.catch_warnings():
        warnings.simplefilter("error")   # fresh weights: another normaliser is no loss to them
        model.fit(other, epochs=1, verbose=0)
    assert model.conventions.normalizer is other.normalizer
    model.save(tmp_path / "m.keras")
    trained = motionzoo.load(tmp_path / "m.keras")
    with pytest.warns(UserWarning, match=r"^MotionModel.fit: the model's weights were trained on data "
                                         r"scaled by its own normaliser .* To fine-tune, make the data "
                                         r"with the model's: motionzoo.runs.make_splits\(config, paths, "
                                         r"normalizer=model.conventions.normalizer\)"):
        trained.fit(first, epochs=1, verbose=0)
    assert trained.conventions.normalizer is first.normalizer   # the model takes the data's
    again = motionzoo.load(tmp_path / "m.keras")
    same = motionzoo.MotionSequence(paths[:1], normalizer=again.conventions.normalizer, **DATA)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again.fit(same, epochs=1, verbose=0)


# ------------------------------------------------------------------ generating from a BVH path
def test_a_model_fitted_on_mapped_joints_takes_a_raw_seed_of_another_naming(bvh_dir):
    # before: "generate: seed .../01_01.bvh has a different skeleton from the model's: it lacks
    # joints ['LeftHipJoint', ...]": a model built in Python records no joint map, so the seed
    # (MotionBuilder names) was not renamed as its training data (3ds-Max names) had been
    from motionzoo.data.joint_map import map_motion

    train = motionzoo.MotionSequence([str(bvh_dir / "cmu_bvh11" / "131_01.bvh")], joint_map="auto", **DATA)
    keras.utils.set_random_seed(0)
    model = motionzoo.build("lstm3_small", dataset=train, **TINY)
    raw = bvh_dir / "cmu_fairmotion" / "01_01.bvh"
    names = list(model.conventions.skeleton.names)
    assert not set(names) <= set(motionzoo.read_bvh(raw).skeleton.names)
    motion = motionzoo.generate(model, str(raw), 5, verbose=0)
    renamed = motionzoo.generate(model, map_motion(motionzoo.read_bvh(raw), "auto"), 5, verbose=0)
    assert list(motion.skeleton.names) == names and motion.n_frames == 5
    np.testing.assert_array_equal(motion.positions(), renamed.positions())


@pytest.mark.parametrize("name", ["lstm3_small", "lstm3_long_small"])
def test_a_python_built_model_generates_from_a_bvh_path_in_the_datas_units(models, corpus, name):
    # before: lstm3_long_small raised "mat1 and mat2 shapes cannot be multiplied", lstm3_small
    # returned hips at ~0.0 (normalised units) at 120 fps
    paths, (low, high) = corpus
    motion = motionzoo.generate(models[name], paths[0], 30, verbose=0)
    assert isinstance(motion, motionzoo.Motion)
    assert motion.n_frames == 30 and abs(motion.fps - 30.0) < 1e-9
    hips = motion.positions()[:, 0, 1]
    assert np.isfinite(hips).all()
    assert low <= hips.min() and hips.max() <= high, (hips.min(), hips.max(), low, high)


@pytest.mark.parametrize("name, extra", [("lstm3_small", {}),
                                         ("lstm3_long_small", dict(targets="sequence",
                                                                   representation="local"))])
def test_python_built_models_generate_on_a_real_cmu_rig_in_its_units(bvh_dir, name, extra):
    # the case: CMU takes (120 fps, hips ~9-18 units high) at the recipe's 30 fps
    takes = [str(bvh_dir / "cmu_bvh11" / f"131_0{i}.bvh") for i in (1, 2)]
    train = motionzoo.MotionSequence(takes, fps=30, window=30, step=10, batch_size=16, seed=0,
                                     cache_dir=False, verbose=0, **extra)
    hips = np.concatenate([motionzoo.read_bvh(t).positions()[:, 0, 1] for t in takes])
    model = _fitted(name, train)
    motion = motionzoo.generate(model, bvh_dir / "cmu_bvh11" / "131_03.bvh", 40, verbose=0)
    assert abs(motion.fps - 30.0) < 1e-9 and motion.skeleton.names == train.skeleton.names
    height = motion.positions()[:, 0, 1]
    assert hips.min() <= height.min() and height.max() <= hips.max(), (height.min(), height.max())


# ------------------------------------------------------------------ saving keeps them
@pytest.mark.parametrize("name", ["lstm3_small", "lstm3_long_small"])
def test_model_save_and_load_model_keep_conventions_and_generations(models, corpus, tmp_path, name):
    model = models[name]
    model.save(tmp_path / "m.keras")
    for loaded in (keras.saving.load_model(tmp_path / "m.keras"), motionzoo.load(tmp_path / "m.keras")):
        _same_conventions(loaded.conventions, model.conventions)
        a = motionzoo.generate(model, corpus[0][1], 12, verbose=0)
        b = motionzoo.generate(loaded, corpus[0][1], 12, verbose=0)
        np.testing.assert_array_equal(a.positions(), b.positions())
        assert a.fps == b.fps


def test_model_checkpoint_files_carry_the_conventions_fit_attached(global_train, corpus, tmp_path):
    model = _bare(global_train)   # fit, not build, is what gives this one its conventions
    path = tmp_path / "ckpt.keras"
    model.fit(global_train, epochs=1, steps_per_epoch=2, verbose=0,
              callbacks=[keras.callbacks.ModelCheckpoint(path)])
    loaded = keras.saving.load_model(path)
    _same_conventions(loaded.conventions, model.conventions)
    a = motionzoo.generate(model, corpus[0][0], 10, verbose=0)
    b = motionzoo.generate(loaded, corpus[0][0], 10, verbose=0)
    np.testing.assert_array_equal(a.positions(), b.positions())


@pytest.mark.filterwarnings("ignore:the (data are too small|validation split|test split)")
def test_a_shipped_preset_and_a_motionzoo_train_run_still_load(corpus, tmp_path):
    preset = motionzoo.load("lstm3_long_small")   # conventions from card.json, weights from .npz
    assert (preset.conventions.fps, preset.conventions.window) == (30.0, 60)
    motion = motionzoo.generate(preset, motionzoo.presets.preset_seed("lstm3_long_small"), 3, verbose=0)
    assert motion.n_frames == 3 and motion.skeleton.names == preset.conventions.skeleton.names
    run = tmp_path / "run"
    assert main(["train", "lstm1_small", "--data", *corpus[0], "--out", str(run), "--epochs", "1",
                 "units=8", "window=20", "step=20", "--verbose", "0", "--quality-seeds", "0"]) == 0
    for source in (run, run / "model.keras"):
        model = motionzoo.load(source)                # conventions from model.keras's config
        assert model.conventions.window == 20 and model.conventions.fps == 120.0
        assert motionzoo.generate(model, corpus[0][0], 4, verbose=0).n_frames == 4


# ------------------------------------------------------------------ without them: one clear error
def test_a_bvh_or_motion_seed_for_a_model_without_conventions_is_refused(global_train, corpus):
    model = _bare(global_train)
    path = corpus[0][0]
    with pytest.raises(ConventionsError) as caught:
        motionzoo.generate(model, path, 5, verbose=0)
    assert str(caught.value) == (f"generate: the model does not carry its conventions {WHAT}; seed "
                                 f"{path} {BVH_NEEDS}. To attach them, {ATTACH_HINT}")
    with pytest.raises(ConventionsError) as caught:
        motionzoo.generate(model, motionzoo.read_bvh(path), 5, verbose=0)
    assert str(caught.value) == (f"generate: the model does not carry its conventions {WHAT}; a "
                                 f"Motion seed {BVH_NEEDS}. To attach them, {ATTACH_HINT}")
    assert "build it with motionzoo.build(name, dataset=train)" in ATTACH_HINT


@pytest.fixture(scope="module")
def plain_keras(tmp_path_factory):
    """A plain Keras model (no motionzoo class) saved as .keras: it can carry no conventions."""
    path = tmp_path_factory.mktemp("plain") / "plain.keras"
    keras.Sequential([keras.Input((None, 192)), keras.layers.LSTM(4), keras.layers.Dense(192)]).save(path)
    return path


def test_a_plain_keras_file_gets_the_clis_message_in_python(plain_keras, corpus):
    # before: Keras' own shape errors, with ANSI colour codes
    model = keras.saving.load_model(plain_keras)
    with pytest.raises(ConventionsError) as caught:
        motionzoo.generate(model, corpus[0][0], 5, verbose=0)
    assert "does not carry its conventions" in str(caught.value)
    with pytest.raises(ConventionsError) as caught:
        motionzoo.generate(model, np.zeros((2, 20, 93), "float32"), 5, verbose=0)
    message = str(caught.value)
    assert message == (
        f"generate: the model takes 192 values per frame = 3 x 64 joints, the seed has 93; seeds are "
        f"(N, T, 3J) or (T, 3J) joint-major positions, or (T, J, 3) / (N, T, J, 3). The model does "
        f"not carry its conventions {WHAT}; an array seed is fed to it as it is, so it must be in "
        f"the model's own units and layout. To attach them, {ATTACH_HINT}")
    assert "\x1b" not in message
    assert motionzoo.generate(model, np.zeros((2, 20, 192), "float32"), 3, verbose=0).shape == (2, 3, 192)


def test_a_fixed_window_keras_model_names_the_window_it_takes(tmp_path):
    path = tmp_path / "fixed.keras"
    keras.Sequential([keras.Input((20, 6)), keras.layers.LSTM(4), keras.layers.Dense(6)]).save(path)
    model = keras.saving.load_model(path)
    with pytest.raises(ConventionsError) as caught:
        motionzoo.generate(model, np.zeros((1, 10, 6), "float32"), 2, verbose=0)
    assert str(caught.value) == (
        f"generate: the model takes 20-frame windows, the seed has 10 frames. The model does not "
        f"carry its conventions {WHAT}; an array seed is fed to it as it is, so it must be in the "
        f"model's own units and layout. To attach them, {ATTACH_HINT}")
    assert motionzoo.generate(model, np.zeros((1, 20, 6), "float32"), 2, verbose=0).shape == (1, 2, 6)


def test_the_cli_refuses_a_plain_keras_file_with_the_same_words(plain_keras, corpus, tmp_path, capsys):
    assert main(["generate", str(plain_keras), "--seed", corpus[0][0], "--frames", "5",
                 "--out", str(tmp_path / "x.bvh")]) == 1
    err = capsys.readouterr().err
    assert f"{plain_keras}: the model does not carry its conventions {WHAT}; a BVH seed needs " \
           f"them. To attach them, {ATTACH_HINT}" in err
    assert not (tmp_path / "x.bvh").exists()


def test_a_carrying_model_refuses_frames_of_another_width_without_a_backend_error(models):
    with pytest.raises(ValueError) as caught:
        motionzoo.generate(models["lstm3_small"], np.zeros((1, 20, 93), "float32"), 3, verbose=0)
    assert not isinstance(caught.value, ConventionsError)
    assert str(caught.value) == (
        "generate: the model takes 192 values per frame = 3 x 64 joints, the seed has 93; seeds are "
        "(N, T, 3J) or (T, 3J) joint-major positions, or (T, J, 3) / (N, T, J, 3)")
    with pytest.raises(ValueError) as caught:
        motionzoo.generate(models["lstm3_long_small"], np.zeros((1, 20, 93), "float32"), 3, verbose=0)
    assert str(caught.value) == ("LocalRepresentation.encode: expected (..., F, 192) frames for 64 "
                                 "joints; found shape (1, 20, 93)")


# ------------------------------------------------------------------ (F, J, 3) array seeds
def test_joint_position_seeds_are_taken_and_returned_in_their_layout(models, global_train):
    model = models["lstm3_small"]
    seeds, _ = global_train.seeds(2, 20)              # (2, 20, 192) raw global positions
    flat = motionzoo.generate(model, seeds, 6, verbose=0)
    joints = motionzoo.generate(model, seeds.reshape(2, 20, 64, 3), 6, verbose=0)
    assert joints.shape == (2, 6, 64, 3)
    np.testing.assert_array_equal(joints.reshape(2, 6, 192), flat)
    one = motionzoo.generate(model, seeds[0].reshape(20, 64, 3), 6, verbose=0)
    assert one.shape == (6, 64, 3)
    np.testing.assert_allclose(one.reshape(6, 192), flat[0], atol=1e-5)


def test_a_seed_in_neither_layout_names_both(models):
    with pytest.raises(ValueError) as caught:
        motionzoo.generate(models["lstm3_small"], np.zeros((20, 31, 3), "float32"), 3, verbose=0)
    assert str(caught.value) == (
        "generate: a seed of shape (20, 31, 3) fits neither layout: as (T, J, 3) joint positions "
        "it has 31 joints, the model has 64; as (N, T, 3J) frames it has 3 values per frame, the "
        "model takes 192 (3 x 64 joints)")


def test_a_seed_of_another_skeleton_is_refused_with_what_to_do_instead(models, bvh_dir):
    # before: the hint was to rename with the 'auto' map, which generate has tried by then
    seed = bvh_dir / "cmu_fairmotion" / "01_01.bvh"
    own = set(motionzoo.read_bvh(seed).skeleton.names)
    lacks = [n for n in models["lstm3_small"].conventions.skeleton.names if n not in own]
    with pytest.raises(ValueError) as caught:
        motionzoo.generate(models["lstm3_small"], str(seed), 5, verbose=0)
    assert str(caught.value) == (
        f"generate: seed {seed} has a different skeleton from the model's: it lacks joints "
        f"{lacks[:5]} ... (model: 64 joints, seed: 31), "
        f"also under the known families' names (--joint-map auto, tried). Seed the model with a take of "
        f"its own skeleton (a preset's: motionzoo.presets.preset_seed(name)), rename the seed's joints "
        f"with a map of your own (motionzoo.data.joint_map.map_motion(seed, {{'old': 'new', ...}}), "
        f"--joint-map map.yaml), or train a model on this skeleton (motionzoo train ENTRY --data FILES)")
