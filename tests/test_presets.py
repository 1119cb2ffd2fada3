"""Models that carry their conventions, motionzoo.load, and the shipped presets."""
from __future__ import annotations

import json
import shutil
import warnings

import keras
import numpy as np
import pytest

import motionzoo
from motionzoo.cli import main
from motionzoo.conventions import Conventions
from motionzoo.data import Normalizer
from motionzoo.presets import PresetError, load_preset, preset_card, regression_figures

PRESET = "lstm3_long_small"
# two held-out test takes of the preset's split (benchmarks/quality.py file_split, seed 0)
WALK = "dataset-1_walk_feminine_001.bvh"
RUN = "dataset-1_run_proud_001.bvh"


@pytest.fixture(scope="module")
def tiny():
    """A units=8 global-positions model on the synthetic skeleton, carrying conventions."""
    sk = motionzoo.datasets.synthetic_skeleton()
    keras.utils.set_random_seed(0)
    model = motionzoo.build("lstm1_small", skeleton=sk, units=8, window=20)
    rng = np.random.default_rng(0)
    norm = Normalizer().fit(rng.normal(size=(100, 3 * sk.n_joints)) * 5 + 50)
    model.conventions = Conventions(normalizer=norm, skeleton=sk, fps=60, window=20)
    return model


@pytest.fixture(scope="module")
def preset():
    return motionzoo.load(PRESET)


def test_conventions_survive_keras_save_and_load(tiny, tmp_path):
    tiny.save(tmp_path / "m.keras")
    loaded = keras.saving.load_model(tmp_path / "m.keras")
    conv = loaded.conventions
    assert isinstance(conv, Conventions) and conv.fps == 60 and conv.window == 20
    assert conv.skeleton == tiny.conventions.skeleton
    assert conv.cm_per_unit is None   # not given: the scale stays unknown, not 1 cm
    np.testing.assert_allclose(conv.normalizer.scale_, tiny.conventions.normalizer.scale_)
    assert motionzoo.load(tmp_path / "m.keras").conventions.window == 20


def test_generate_uses_the_models_conventions(tiny, tmp_path):
    seed = np.random.default_rng(1).normal(size=(2, 20, 192)).astype("float32") + 50
    own = motionzoo.generate(tiny, seed, 5, verbose=0)
    with pytest.warns(DeprecationWarning, match="normalizer= is no longer needed"):
        given = motionzoo.generate(tiny, seed, 5, normalizer=tiny.conventions.normalizer, verbose=0)
    np.testing.assert_allclose(own, given)
    bare = motionzoo.build("lstm1_small", input_dim=192, units=8, window=20, compile=False)
    bare.set_weights(tiny.get_weights())
    with warnings.catch_warnings(record=True) as caught:   # no conventions: no deprecation
        warnings.simplefilter("always")
        explicit = motionzoo.generate(bare, seed, 5, normalizer=tiny.conventions.normalizer, verbose=0)
    assert not [w for w in caught if "no longer needed" in str(w.message)]
    np.testing.assert_allclose(own, explicit, atol=1e-5)


def test_a_motion_seed_gives_a_motion_at_the_models_fps(tiny, tmp_path):
    path = motionzoo.datasets.make_synthetic(tmp_path, n_files=1, n_frames=200, seed=2)[0]
    source = motionzoo.read_bvh(path)
    motion = motionzoo.generate(tiny, path, 7, include_seed=True, verbose=0)
    assert isinstance(motion, motionzoo.Motion)
    assert motion.n_frames == 20 + 7 and abs(motion.fps - 60) < 1e-6
    assert motion.skeleton.names == tiny.conventions.skeleton.names
    motionzoo.write_bvh(tmp_path / "out.bvh", motion)
    # the seed window is the source resampled to 60 fps (every other frame of the 120 fps file)
    np.testing.assert_allclose(motion.positions()[:20], source.positions()[:40:2], atol=1e-3)
    with pytest.raises(ValueError, match=r"window starting at frame 95 does not fit"):
        motionzoo.generate(tiny, source, 3, start=95)


def test_unknown_preset_lists_the_available_ones_with_suggestions():
    with pytest.raises(PresetError, match=r"unknown preset 'lstm3_long_smal'; did you mean "
                                          r"'lstm3_long_small'.*Available presets: .*lstm3_long_small"):
        motionzoo.load("lstm3_long_smal")


def test_a_corrupt_preset_names_the_file_and_both_hashes(tmp_path):
    copy = tmp_path / PRESET
    shutil.copytree(motionzoo.presets.preset_dir(PRESET), copy)
    data = bytearray((copy / "weights.npz").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (copy / "weights.npz").write_bytes(bytes(data))
    expected = json.loads((copy / "card.json").read_text())["weights"]["sha256"]
    with pytest.raises(PresetError) as info:
        load_preset(copy)
    message = str(info.value)
    assert str(copy / "weights.npz") in message and expected in message
    assert motionzoo.presets.sha256_file(copy / "weights.npz") in message


def test_preset_carries_its_conventions_and_prints_its_licence_once(capsys):
    motionzoo.presets._LICENCE_SHOWN.discard(PRESET)
    model = load_preset(PRESET)
    load_preset(PRESET)
    err = capsys.readouterr().err
    assert err.count("motionzoo: preset") == 1 and "CC BY-NC 4.0" in err
    assert "Bandai Namco Research Inc." in err
    conv = model.conventions
    assert (conv.representation_name, conv.fps, conv.window) == ("local", 30.0, 60)
    assert conv.skeleton.n_joints == 22 and PRESET in motionzoo.list_presets()


@pytest.mark.parametrize("name", [PRESET, "lstm3_small", "lstm3_long_small_gauss", "lstm3_long_small_384"])
def test_preset_regenerates_the_figures_of_its_card(name, bvh_dir):
    """The CI check of the shipped weights: same takes, same frames, the card's figures."""
    spec = preset_card(name)["regression"]
    assert spec["files"] == [WALK, RUN]
    measured = regression_figures(motionzoo.load(name), bvh_dir, spec)
    for column, recorded in spec["figures"].items():
        assert measured[column] == pytest.approx(recorded, rel=spec["rtol"]), column


def test_generate_from_a_bvh_seed_with_the_preset(preset, bvh_dir, tmp_path):
    motion = motionzoo.generate(preset, bvh_dir / "bandai_namco_dataset1" / WALK, 90, verbose=0)
    assert motion.n_frames == 90 and abs(motion.fps - 30) < 1e-6
    pos = motion.positions()
    assert np.isfinite(pos).all()
    hips = motion.skeleton.index("Hips")
    assert 60 < pos[:, hips, 1].min() and pos[:, hips, 1].max() < 120   # stays upright (cm)


def test_cli_presets_and_generate_with_a_preset(bvh_dir, tmp_path, capsys):
    assert main(["presets"]) == 0
    out = capsys.readouterr().out
    assert PRESET in out and "CC BY-NC 4.0" in out
    target = tmp_path / "walk.bvh"
    assert main(["generate", "--preset", PRESET, "--seed",
                 str(bvh_dir / "bandai_namco_dataset1" / WALK), "--frames", "30",
                 "--out", str(target)]) == 0
    assert motionzoo.read_bvh(target).n_frames == 60 + 30
    assert main(["generate", "--preset", "nope", "--seed", str(bvh_dir / "bandai_namco_dataset1" / WALK),
                 "--out", str(target)]) == 1
    assert "unknown preset 'nope'" in capsys.readouterr().err


def test_cli_evaluates_presets_on_bvh_data(bvh_dir, tmp_path, capsys):
    takes = [str(bvh_dir / "bandai_namco_dataset1" / f) for f in (WALK, RUN)]
    out = tmp_path / "eval"
    assert main(["evaluate", "--preset", PRESET, "--preset", "lstm3_small", "--data", *takes,
                 "--out", str(out), "--n-frames", "20", "--n-seeds", "3"]) == 0
    table = json.loads((out / "table.json").read_text())
    text = json.dumps(table)
    assert PRESET in text and "lstm3_small" in text and "ground truth" in text
    assert (out / "fig1_ijv_per_frame.png").is_file()
    capsys.readouterr()
    # presets alone have no test split: --data is required, said in one line
    assert main(["evaluate", "--preset", PRESET, "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "pass --data" in err and len(err.strip().splitlines()) == 1
    assert main(["evaluate", "--out", str(out)]) == 1
    assert "nothing to evaluate" in capsys.readouterr().err


def test_presets_ship_a_checked_seed_clip(tmp_path):
    from motionzoo.presets import preset_dir, preset_seed

    path = preset_seed(PRESET)
    clip = motionzoo.read_bvh(path)
    assert clip.n_frames == preset_card(PRESET)["conventions"]["window"] == 60
    assert preset_card(PRESET)["seed"]["source"].startswith(WALK)   # a held-out take
    copy = tmp_path / PRESET
    shutil.copytree(preset_dir(PRESET), copy)
    (copy / "seed.bvh").write_text(path.read_text().replace("Frames:", "Frames: "))
    with pytest.raises(PresetError, match=r"seed.bvh: sha256 mismatch"):
        preset_seed(copy)


def test_pose_strip_names_bad_rows():
    from motionzoo import plots

    with pytest.raises(ValueError, match="columns >= 2"):
        plots.plot_pose_strip({"a": (np.zeros((5, 2, 3)), [-1, 0], 2)}, columns=1)
    bad = np.zeros((5, 2, 3))
    bad[3, 1, 0] = np.nan
    with pytest.raises(ValueError, match="row 'broken' contains NaN"):
        plots.plot_pose_strip({"broken": (bad, [-1, 0], 2)})


def test_cli_generate_with_a_preset_needs_no_data(tmp_path, capsys):
    target = tmp_path / "walk.npz"
    assert main(["generate", "--preset", PRESET, "--frames", "20", "--out", str(target)]) == 0
    assert "seed.bvh" in capsys.readouterr().out
    assert np.load(target)["positions"].shape[0] == 60 + 20   # the seed clip, then 20 new frames
    # a folder that is no run has no held-out take to continue
    assert main(["generate", str(tmp_path), "--frames", "5", "--out", str(target)]) == 1
    err = capsys.readouterr().err
    assert f"{tmp_path} is not a complete motionzoo run: pass --seed FILE.bvh" in err
    assert len(err.strip().splitlines()) == 1


def test_cli_the_conditioned_preset_takes_labels_with_no_data(tmp_path, capsys):
    gif = tmp_path / "proud.gif"
    assert main(["generate", "--preset", "lstm3_long_small_cond", "--label", "content=walk-left",
                 "--label", "style=proud", "--frames", "12", "--out", str(gif)]) == 0
    assert gif.read_bytes()[:6] == b"GIF89a"

    def positions(*labels):
        out = tmp_path / "x.npz"
        flags = [a for label in labels for a in ("--label", label)]
        assert main(["generate", "--preset", "lstm3_long_small_cond", *flags, "--frames", "30",
                     "--out", str(out)]) == 0
        return np.load(out)["positions"]

    walk, bow = positions("content=walk", "style=old"), positions("content=bow", "style=old")
    assert walk.shape == bow.shape and walk.shape[0] == 60 + 30
    np.testing.assert_array_equal(walk[:60], bow[:60])          # the same seed clip
    assert np.abs(walk[60:] - bow[60:]).max() > 1.0             # cm: the labels change the motion
    capsys.readouterr()
    assert main(["generate", "--preset", "lstm3_long_small_cond", "--label", "content=jump",
                 "--label", "style=old", "--out", str(gif)]) == 1
    assert "unknown content label 'jump'" in capsys.readouterr().err


def test_cli_evaluate_samples_the_stochastic_preset_only(bvh_dir, tmp_path):
    takes = [str(bvh_dir / "bandai_namco_dataset1" / f) for f in (WALK, RUN)]

    def table(name, *flags):
        out = tmp_path / name
        assert main(["evaluate", "--preset", "lstm3_long_small_cond", "--preset", PRESET, "--data", *takes,
                     "--out", str(out), "--n-frames", "20", "--n-seeds", "3", *flags]) == 0
        return json.loads((out / "table.json").read_text())

    # the conditioned preset continues each seed as its take's labels (read from its file name)
    drawn = table("a", "--sample", "--temperature", "0.5")["table"]
    again, mean = table("b", "--sample", "--temperature", "0.5")["table"], table("c")["table"]
    assert drawn == again                                    # random state 0 by default
    assert drawn[PRESET] == mean[PRESET]                     # no stochastic head: as before
    assert drawn["lstm3_long_small_cond"]["MID_avg"] != mean["lstm3_long_small_cond"]["MID_avg"]


def test_cli_evaluate_reads_labels_the_conditioned_preset_way(bvh_dir, tmp_path, capsys):
    take = tmp_path / "my_take.bvh"
    shutil.copy(bvh_dir / "bandai_namco_dataset1" / WALK, take)
    assert main(["evaluate", "--preset", "lstm3_long_small_cond", "--data", str(take),
                 "--out", str(tmp_path / "e"), "--n-frames", "5", "--n-seeds", "1"]) == 1
    err = capsys.readouterr().err
    assert "my_take.bvh" in err and "does not match the labels pattern" in err
