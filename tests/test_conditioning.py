"""Label conditioning (issue 19 section 1): labels beside every frame, schedules, no-seed starts."""
from __future__ import annotations

import keras
import numpy as np
import pytest

import motionzoo
from motionzoo.data import MotionSequence
from motionzoo.data.labels import LabelError, TakeLabels
from motionzoo.models.conditioning import LabelConditioning, check_schedule_frames
from motionzoo.models.stepper import FrameStepper
from motionzoo.synthesis import label_schedule, neutral_seed, prepare_seed

WALK_OLD = {"content": "walk", "style": "old"}


# ---------------------------------------------------------------- LabelConditioning as data
def test_ids_take_one_label_per_field_or_one_per_sequence():
    cond = LabelConditioning("bandai", embedding_dim=4)
    labels = TakeLabels.from_preset("bandai")
    run, walk = labels.encode("content", "run"), labels.encode("content", "walk")
    old = labels.encode("style", "old")
    assert cond.ids({"content": "run", "style": "old"}, 2).tolist() == [[run, old], [run, old]]
    assert cond.ids({"content": ["run", "walk"], "style": "old"}, 2).tolist() == [[run, old], [walk, old]]
    assert cond.ids(np.array([run, old]), 3).tolist() == [[run, old]] * 3
    assert cond.width == 8 and cond.fields == ("content", "style")
    assert cond.decode(np.array([[run, old]])) == [{"content": "run", "style": "old"}]


@pytest.mark.parametrize("labels, message", [
    ({"content": "jump", "style": "old"}, "unknown content label 'jump'.*The known content labels: bow"),
    ({"content": "run"}, r"labels miss field\(s\) \['style'\]"),
    ({"content": "run", "style": "old", "speed": "fast"}, "unknown label field 'speed'"),
    ({"content": ["run"], "style": "old"}, r"one label or one per sequence \(2\)"),
    (None, "conditioned on content \\(16 labels\\), style \\(15 labels\\); pass labels="),
    (np.array([99, 0]), "content label id 99 is out of range"),
])
def test_bad_labels_name_the_value_and_the_labels_the_model_knows(labels, message):
    with pytest.raises(LabelError, match=message):
        LabelConditioning("bandai").ids(labels, 2)


@pytest.mark.parametrize("frames, message", [
    ([300, 600], "starts at frame 0"),
    ([0, 300, 300], "must increase; found 300 then 300"),
    ([0, 2.5], "integers >= 0; found 2.5"),
])
def test_a_schedule_starts_at_0_and_increases(frames, message):
    with pytest.raises(LabelError, match=message):
        check_schedule_frames(frames)


def test_the_conditioning_config_round_trips():
    cond = LabelConditioning("bandai", embedding_dim=3,
                             poses={"features": {"content": {"run": [1.0, 2.0]}}, "fixed": [0.5]})
    again = LabelConditioning.from_config(cond.get_config())
    assert again.get_config() == cond.get_config() and again.embedding_dim == 3
    assert again.neutral_frame(again.ids({"content": "run", "style": "old"}, 1)).tolist() == [[1.0, 2.0]]
    with pytest.raises(LabelError, match="no training take had the labels"):
        again.neutral_frame(again.ids({"content": "walk", "style": "old"}, 1))


# ---------------------------------------------------------------------- the model
def _model(units=16, dim=12, **kw):
    return motionzoo.build("lstm3_long_small_cond", input_dim=dim, units=units, **kw)


def test_build_without_data_uses_the_presets_fixed_vocabularies_and_plain_entries_stay_plain():
    model = _model()
    assert model.conditioned and model.conditioning.fields == ("content", "style")
    assert model.recurrent_input_dim == 12 + 2 * 16
    plain = motionzoo.build("lstm3_long_small", input_dim=12, units=16)
    assert not plain.conditioned and plain.conditioning is None
    # the conditioned model adds exactly the two embeddings and the wider first kernel
    extra = model.count_params() - plain.count_params()
    gauss = motionzoo.build("lstm3_long_small_gauss", input_dim=12, units=16).count_params()
    assert extra == (gauss - plain.count_params()) + 16 * 16 + 15 * 16 + 32 * 4 * 16


def test_call_and_step_agree_and_labels_change_the_prediction():
    keras.utils.set_random_seed(0)
    model = _model()
    x = np.random.default_rng(0).normal(size=(2, 6, 12)).astype("float32")
    ids = model.conditioning.ids(WALK_OLD, 2)
    y = keras.ops.convert_to_numpy(model({"frames": x, "labels": ids}))
    states, cond = model.get_initial_state(2), model.label_condition(ids)
    for t in range(6):
        frame, states = model.step(x[:, t], states, condition=cond)
    np.testing.assert_allclose(keras.ops.convert_to_numpy(frame), y[:, -1], atol=1e-5)
    other = model.conditioning.ids({"content": "bow", "style": "old"}, 2)
    y2 = keras.ops.convert_to_numpy(model({"frames": x, "labels": other}))
    assert np.abs(y2 - y).max() > 1e-3
    # labels per step (B, T, F): constant rows give the same as (B, F)
    per_step = np.repeat(ids[:, None], 6, axis=1)
    np.testing.assert_allclose(keras.ops.convert_to_numpy(model({"frames": x, "labels": per_step})), y,
                               atol=1e-6)


def test_a_conditioned_model_refuses_frames_without_labels_and_a_plain_one_refuses_labels():
    model = _model()
    x = np.zeros((1, 4, 12), "float32")
    with pytest.raises(ValueError, match="is conditioned on content"):
        model(x)
    with pytest.raises(ValueError, match="pass condition=model.label_condition"):
        model.step(x[:, 0], model.get_initial_state(1))
    plain = motionzoo.build("lstm3_long_small", input_dim=12, units=16)
    with pytest.raises(ValueError, match="is not conditioned on labels"):
        plain({"frames": x, "labels": np.zeros((1, 2), "int64")})


def test_the_frame_stepper_runs_the_label_embeddings_exactly():
    keras.utils.set_random_seed(1)
    model = _model(output_head="deterministic")
    x = np.random.default_rng(1).normal(size=(3, 12)).astype("float32")
    ids = model.conditioning.ids({"content": ["run", "bow", "walk"], "style": "old"}, 3)
    cond = model.label_condition(ids)
    stepper = FrameStepper.from_model(model, 3)
    states = model.get_initial_state(3)
    stepper.set_states(states)
    for _ in range(3):
        want, states = model.step(x, states, condition=cond)
        got = stepper(x, condition=cond)
        np.testing.assert_allclose(keras.ops.convert_to_numpy(got), keras.ops.convert_to_numpy(want),
                                   atol=2e-6)
    with pytest.raises(ValueError, match="pass condition="):
        stepper(x)


# ---------------------------------------------------------------- data and training
@pytest.fixture(scope="module")
def labelled(walk_bow_files):
    return MotionSequence(walk_bow_files, window=20, step=20, batch_size=8, fps=30,
                          representation="local", labels="bandai", targets="sequence",
                          augment=["mirror"], seed=0, verbose=False)


def test_label_inputs_give_every_window_its_takes_labels(labelled):
    ds = labelled.with_label_inputs()
    x, y = ds[0]
    assert set(x) == {"frames", "labels"} and x["frames"].shape == (8, 20, labelled.n_features)
    sel, _ = ds._selection(0)
    want = np.stack([ds.window_labels[f][sel] for f in ("content", "style")], axis=1)
    np.testing.assert_array_equal(x["labels"], want)   # walk and bow: mirroring changes neither


def test_a_mirrored_walk_left_window_is_labelled_walk_right(bvh_dir):
    folder = bvh_dir / "bandai_namco_dataset1"
    ds = MotionSequence([str(folder / "dataset-1_walk-left_normal_001.bvh")], window=20, step=10,
                        batch_size=64, fps=30, representation="local", labels="bandai",
                        augment=["mirror"], seed=3, label_inputs=True, verbose=False)
    x, _ = ds[0]
    content = ds.labels.decode("content", x["labels"][:, 0])
    assert set(content) == {"walk-left", "walk-right"}     # about half the windows are mirrored
    plain = MotionSequence([str(folder / "dataset-1_walk-left_normal_001.bvh")], window=20, step=10,
                           batch_size=64, fps=30, representation="local", labels="bandai",
                           seed=3, label_inputs=True, verbose=False)
    assert set(plain.labels.decode("content", plain[0][0]["labels"][:, 0])) == {"walk-left"}


def test_transition_windows_go_over_into_another_window_with_the_labels(walk_bow_files):
    from motionzoo.data.sequence import TRANSITION_FRAMES

    kw = dict(window=40, step=20, batch_size=16, fps=30, representation="local", labels="bandai",
              targets="sequence", seed=0, label_inputs=True, verbose=False)
    spliced = MotionSequence(walk_bow_files, augment=["transition"], **kw)
    plain = MotionSequence(walk_bow_files, **kw)
    (x, y), (x0, _) = spliced[0], plain[0]
    assert x["labels"].shape == (16, 40, 2)
    np.testing.assert_array_equal(x["frames"][:, 1:], y[:, :-1])      # targets: the next frames
    changed = [i for i in range(16) if not np.allclose(x["frames"][i], x0["frames"][i])]
    assert 3 <= len(changed) <= 13
    for i in changed:
        diff = np.abs(x["frames"][i] - x0["frames"][i]).max(axis=-1)
        cut = int(np.flatnonzero(diff > 1e-6)[0])
        assert 10 <= cut < 30                                         # in the middle half
        after = x["frames"][i, cut + TRANSITION_FRAMES - 1:]
        partner = [j for j in range(16) if np.allclose(after, x0["frames"][j, cut + TRANSITION_FRAMES - 1:])]
        assert partner, i                                             # the end is another window's
        assert x0["labels"].shape == (16, 2)                           # one row per window
        assert (x["labels"][i, cut:] == x0["labels"][partner[0]]).all()
        assert (x["labels"][i, :cut] == x0["labels"][i]).all()


def test_fit_learns_the_labels_and_their_neutral_poses_and_reloads(labelled, tmp_path):
    keras.utils.set_random_seed(0)
    model = motionzoo.build("lstm3_long_small_cond", dataset=labelled, units=16)
    history = model.fit(labelled, epochs=1, verbose=0)
    assert np.isfinite(history.history["loss"][0])
    poses = model.conditioning.poses["features"]
    assert sorted(poses["content"]) == ["bow", "walk"]
    assert sorted(poses["style"]) == ["active", "angry", "childish"]
    # the neutral pose of walk is the mean local frame of the walk takes
    feats, ids = labelled.take_features(), labelled.take_label_ids()
    walk = labelled.labels.encode("content", "walk")
    walks = [f for f, i in zip(feats, ids["content"]) if i == walk]
    mean = np.concatenate(walks).astype(np.float64).mean(axis=0)
    np.testing.assert_allclose(poses["content"]["walk"], mean, rtol=1e-9, atol=1e-9)
    path = tmp_path / "cond.keras"
    model.save(path)
    again = keras.saving.load_model(path)
    assert again.conditioning.get_config() == model.conditioning.get_config()
    a = motionzoo.generate(model, str(labelled.files[0]), 12, labels=WALK_OLD)
    b = motionzoo.generate(again, str(labelled.files[0]), 12, labels=WALK_OLD)
    np.testing.assert_allclose(a.positions(), b.positions(), atol=1e-4)


@pytest.fixture(scope="module")
def trained(labelled):
    keras.utils.set_random_seed(2)
    model = motionzoo.build("lstm3_long_small_cond", dataset=labelled, units=16)
    model.fit(labelled, epochs=1, verbose=0)
    return model


def test_generate_follows_the_schedule_and_carries_the_state(trained, labelled):
    seed = prepare_seed(trained, str(labelled.files[0])).frames[None]
    walk = motionzoo.generate(trained, seed, 30, labels=WALK_OLD)
    bow = {"content": "bow", "style": "old"}
    switch = motionzoo.generate(trained, seed, 30, labels=[(0, WALK_OLD), (10, bow)])
    np.testing.assert_allclose(switch[:, :10], walk[:, :10], atol=1e-5)   # the same up to the switch
    assert np.abs(switch[:, 11:] - walk[:, 11:]).max() > 1e-3
    # the window scheme and the stateful one agree on the first frame
    window = motionzoo.generate(trained, seed, 3, labels=WALK_OLD, mode="window")
    np.testing.assert_allclose(window[:, 0], walk[:, 0], atol=1e-4)
    assert label_schedule(trained, [(0, WALK_OLD), (5, WALK_OLD)], 1)[1][0] == 5


def test_generate_without_a_seed_starts_from_the_labels_neutral_pose(trained):
    motion = motionzoo.generate(trained, None, 20, labels={"content": "bow", "style": "angry"})
    assert motion.n_frames == 20 and motion.skeleton.n_joints == trained.conventions.skeleton.n_joints
    assert np.isfinite(motion.positions()).all()
    several = motionzoo.generate(trained, None, 5, labels={"content": ["bow", "walk"], "style": "angry"})
    assert len(several) == 2
    seed = neutral_seed(trained, {"content": "bow", "style": "angry"})
    assert seed.shape == (1, trained.conventions.window, 3 * trained.conventions.skeleton.n_joints)
    # every frame of the neutral seed holds the same local pose
    local, _ = trained.conventions.representation.encode(seed[0])
    np.testing.assert_allclose(local[1:, :-3], local[:1, :-3].repeat(len(local) - 1, 0), atol=1e-4)


def test_sampling_a_conditioned_model_is_reproducible(trained, labelled):
    seed = prepare_seed(trained, str(labelled.files[0])).frames[None]
    a = motionzoo.generate(trained, seed, 15, labels=WALK_OLD, sample=True, random_state=4)
    b = motionzoo.generate(trained, seed, 15, labels=WALK_OLD, sample=True, random_state=4)
    c = motionzoo.generate(trained, seed, 15, labels=WALK_OLD, sample=True, random_state=5)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1e-3


def test_the_recipe_samples_at_its_own_temperature_unless_told(trained, labelled):
    seed = prepare_seed(trained, str(labelled.files[0])).frames[None]
    assert trained.zoo_config["generation"]["temperature"] == 0.5
    default = motionzoo.generate(trained, seed, 10, labels=WALK_OLD, sample=True, random_state=1)
    at_05 = motionzoo.generate(trained, seed, 10, labels=WALK_OLD, sample=True, random_state=1,
                               temperature=0.5)
    at_1 = motionzoo.generate(trained, seed, 10, labels=WALK_OLD, sample=True, random_state=1,
                              temperature=1.0)
    np.testing.assert_array_equal(default, at_05)
    assert np.abs(at_1 - at_05).max() > 1e-3


def test_labels_for_a_plain_model_and_none_for_a_conditioned_one_are_refused(trained, labelled):
    seed = prepare_seed(trained, str(labelled.files[0])).frames[None]
    with pytest.raises(LabelError, match="pass labels="):
        motionzoo.generate(trained, seed, 5)
    plain = motionzoo.build("lstm3_long_small", dataset=labelled, units=16)
    with pytest.raises(LabelError, match="is not conditioned on labels"):
        motionzoo.generate(plain, seed, 5, labels=WALK_OLD)
    with pytest.raises(LabelError, match="not conditioned"):
        motionzoo.generate(plain, None, 5, labels=WALK_OLD)


# ---------------------------------------------------------------------- path control
def test_a_path_behind_the_character_turns_it_around(trained, labelled):
    from motionzoo.control import PathError, RootPath, path_error, seed_start

    seed = prepare_seed(trained, str(labelled.files[0])).frames[None]
    rep = trained.conventions.representation
    pos, yaw = seed_start(rep, seed)
    back = -np.array([np.sin(yaw[0]), np.cos(yaw[0])])      # facing yaw 0 is +b
    path = RootPath.from_waypoints(np.array([[0.0, 0.0], 400 * back]))
    free = motionzoo.generate(trained, seed, 120, labels=WALK_OLD)
    steered = motionzoo.generate(trained, seed, 120, labels=WALK_OLD, path=path)
    free_err = path_error(free, path, rep, 1.0, pos)
    steered_err = path_error(steered, path, rep, 1.0, pos)
    assert steered_err < 0.5 * free_err, (steered_err, free_err)
    with pytest.raises(PathError, match="waypoints are in cm"):
        motionzoo.generate(trained, seed, 5, labels=WALK_OLD, path="0,0 0.3,0")
    glob = motionzoo.build("lstm3_small", input_dim=seed.shape[-1], units=8)
    with pytest.raises(PathError, match="'local' representation"):
        motionzoo.generate(glob, seed, 5, path="0,0 300,0")


# ---------------------------------------------------------------------- command line
def test_generate_on_the_command_line_asks_for_labels_and_a_path(trained, labelled, tmp_path, capsys):
    from motionzoo.cli import main

    path = tmp_path / "cond.keras"
    trained.save(path)
    seed = str(labelled.files[0])

    def positions(name, *flags):
        out = tmp_path / name
        assert main(["generate", str(path), "--seed", seed, "--frames", "12", "--no-seed",
                     "--out", str(out), *flags]) == 0
        return np.load(out)["positions"]

    walk = positions("walk.npz", "--label", "content=walk", "--label", "style=old")
    bow = positions("bow.npz", "--label", "content=bow", "--label", "style=old")
    want = motionzoo.generate(trained, seed, 12, labels=WALK_OLD).positions()
    np.testing.assert_allclose(walk.reshape(want.shape), want, atol=1e-3)
    assert np.abs(walk - bow).max() > 1e-3
    steered = positions("path.npz", "--label", "content=walk", "--label", "style=old",
                        "--path", "0,0 0,-300")
    assert np.abs(steered - walk).max() > 1e-3
    capsys.readouterr()
    for flags, message in ((["--label", "content=jump", "--label", "style=old"],
                            "unknown content label 'jump'"),
                           (["--label", "content=walk"], "labels miss field(s) ['style']"),
                           ([], "--label FIELD=LABEL for each of"),
                           (["--label", "content"], "expected FIELD=LABEL"),
                           (["--label", "content=walk", "--label", "style=old", "--path", "0,0 0.2,0"],
                            "waypoints are in cm")):
        assert main(["generate", str(path), "--seed", seed, "--frames", "5",
                     "--out", str(tmp_path / "x.npz"), *flags]) != 0
        assert message in capsys.readouterr().err, flags


def test_evaluate_models_asks_a_conditioned_model_for_the_given_labels(trained, labelled):
    from motionzoo.evaluation import evaluate_models

    test = MotionSequence(labelled.files, window=20, step=20, normalize=False, shuffle=False, fps=30,
                          labels="bandai", verbose=False)
    kw = dict(n_frames=10, n_seeds=4, truth_frames=10, verbose=0)
    own = evaluate_models({"m": trained}, test, **kw)
    ids = test.seed_labels(4, 10)
    theirs = {f: test.labels.decode(f, v) for f, v in ids.items()}
    same = evaluate_models({"m": trained}, test, labels=theirs, **kw)
    other = evaluate_models({"m": trained}, test, labels={f: ["bow" if f == "content" else "old"] * 4
                                                          for f in ids}, **kw)
    assert same.table["m"]["MID_avg"] == own.table["m"]["MID_avg"]   # the seeds' labels by default
    assert other.table["m"]["MID_avg"] != own.table["m"]["MID_avg"]


def test_segment_accuracy_classifies_each_segment_after_its_transition(walk_bow_files):
    from motionzoo.evaluation.recognition import segment_accuracy

    clf = motionzoo.load("classifier_gru")
    ds = MotionSequence(walk_bow_files, window=60, step=30, normalize=False, shuffle=False, fps=30,
                        verbose=False)
    takes = ds.take_positions()                          # walk x 3 styles, then bow x 3
    walk, bow = takes[0], takes[3]
    n = min(len(walk), len(bow), 150)
    both = np.concatenate([walk[:n], bow[:n]])[None]     # one take: a walk, then a bow
    schedule = [(0, {"content": "walk"}), (n, {"content": "bow"})]
    got = segment_accuracy(clf, both, schedule, transition=20)
    want = [float(motionzoo.classify(clf, part)["content"]["label"] == label)
            for part, label in ((walk[20:n], "walk"), (bow[20:n], "bow"))]
    assert got == {"content": want}
    with pytest.raises(ValueError, match="needs the classifier's window of 60"):
        segment_accuracy(clf, both, schedule, transition=n - 30)
