"""The motion classifier (classifier_gru, issue 19 section 3): the zoo entry's network, training on
labelled real windows (walk against bow), save/load, classify() on a path, a Motion and an array,
and its errors."""
from __future__ import annotations

import keras
import numpy as np
import pytest

import motionzoo
from motionzoo.conventions import ConventionsError
from motionzoo.data import LabelError, MotionSequence
from motionzoo.models import build, model_config
from motionzoo.models.classifier import (
    LabelledWindows,
    MotionClassifier,
    classify,
    fit_classifier,
    take_windows,
)

DATA = dict(window=60, step=10, fps=30, representation="local", verbose=0)


@pytest.fixture(scope="module")
def files(walk_bow_files):
    return walk_bow_files


@pytest.fixture(scope="module")
def train(files):
    return MotionSequence(files, labels="bandai", seed=0, batch_size=32, **DATA)


@pytest.fixture(scope="module")
def clf(train):
    # small and a high rate: a few seconds on one core
    return fit_classifier(train, epochs=25, seed=0, units=32, layers=1, learning_rate=0.01)


def _all_windows(ds):
    return np.concatenate([ds[i][0] for i in range(len(ds))])


def test_the_zoo_entry_is_a_gru_classifier_with_one_head_per_bandai_field():
    cfg = model_config("classifier_gru")
    assert cfg["builder"] == "classifier_gru" and cfg["data"]["labels"] == "bandai"
    assert cfg["data"]["representation"] == "local" and "augment" not in cfg["data"]
    model = build("classifier_gru", input_dim=66)
    assert isinstance(model, MotionClassifier) and model.name == "classifier_gru"
    assert model.fields == ("content", "style") and model.window == 60
    assert [type(layer).__name__ for layer in model.recurrent_layers] == ["MotionGRU"] * 2
    # GRU (reset_after): 3 (F U + U U + 2 U); features 128 x 30 + 30; heads 30 x K + K
    assert model.count_params() == 3 * (66 * 128 + 128 * 128 + 256) + 3 * (2 * 128 * 128 + 256) \
        + (128 * 30 + 30) + (30 * 16 + 16) + (30 * 15 + 15)
    x = np.random.default_rng(0).normal(size=(3, 60, 66)).astype("float32")
    out = {f: keras.ops.convert_to_numpy(p) for f, p in model(x).items()}
    assert {f: p.shape for f, p in out.items()} == {"content": (3, 16), "style": (3, 15)}
    np.testing.assert_allclose(out["content"].sum(axis=1), 1.0, rtol=1e-5)
    feats = model.features(x)
    assert feats.shape == (3, 30) and np.all(np.abs(feats) <= 1.0)   # tanh features


def test_training_separates_walk_from_bow_on_its_windows(train, clf):
    assert train.n_windows == 50 and train.label_vocabularies == clf.vocabularies
    assert clf.conventions.representation_name == "local" and clf.conventions.fps == 30
    assert clf.conventions.window == 60 and clf.conventions.normalizer is train.normalizer
    ev = MotionSequence(train.files, labels=train.labels, normalizer=train.normalizer,
                        shuffle=False, **DATA)
    truth = ev.window_labels["content"]
    assert set(truth.tolist()) == {0, 12}                      # bow, walk: chance is 0.5
    predicted = clf.probabilities(_all_windows(ev))["content"].argmax(axis=1)
    accuracy = float((predicted == truth).mean())
    assert accuracy >= 0.9, accuracy
    history = clf.history.history
    assert history["content_loss"][-1] < 0.5 * history["content_loss"][0]


def test_save_and_load_give_identical_probabilities_and_keep_labels_and_conventions(clf, files, tmp_path):
    path = tmp_path / "clf.keras"
    clf.save(path)
    loaded = keras.saving.load_model(path)   # no custom_objects
    assert type(loaded) is MotionClassifier
    assert loaded.vocabularies == clf.vocabularies and loaded.labels.preset == "bandai"
    assert loaded.conventions.get_config() == clf.conventions.get_config()
    assert loaded.zoo_config == clf.zoo_config and loaded.get_config()["units"] == 32
    windows = take_windows(clf, files[0], None)
    for field, p in clf.probabilities(windows).items():
        np.testing.assert_array_equal(loaded.probabilities(windows)[field], p)
    assert classify(loaded, files[0]) == classify(clf, files[0])
    np.testing.assert_array_equal(loaded.features(windows), clf.features(windows))


def test_classify_reads_a_path_a_motion_and_an_array_alike(clf, files):
    motion = motionzoo.read_bvh(files[3])           # a bow at 30 fps, the classifier's rate
    assert abs(motion.fps - 30) < 1e-3        # frame time 0.0333333: not resampled
    by_path = classify(clf, files[3])
    by_motion = classify(clf, motion)
    by_array = classify(clf, motion.positions())    # (T, J, 3), the skeleton's joint order
    flat = classify(clf, motion.positions().reshape(motion.n_frames, -1))
    assert by_path["content"]["label"] == "bow"
    assert list(by_path) == ["content", "style"]
    assert list(by_path["style"]["probabilities"]) == clf.vocabularies["style"]
    for other in (by_motion, by_array, flat):
        for field in by_path:
            assert other[field]["label"] == by_path[field]["label"]
            np.testing.assert_allclose(list(other[field]["probabilities"].values()),
                                       list(by_path[field]["probabilities"].values()), atol=1e-6)
    assert sum(by_path["content"]["probabilities"].values()) == pytest.approx(1.0, abs=1e-5)


def test_classify_averages_the_windows_the_model_was_trained_on(clf, train, files):
    # the windows of a take are the training data's own (same features and normalisation)
    windows = take_windows(clf, files[0], 30)
    T = motionzoo.read_bvh(files[0]).n_frames
    assert windows.shape == ((T - 60) // 30 + 1, 60, clf.input_dim)
    ev = MotionSequence(files[:1], labels=train.labels, normalizer=train.normalizer,
                        shuffle=False, **{**DATA, "step": 30})
    X = _all_windows(ev)
    np.testing.assert_allclose(windows[:len(X)], X, atol=1e-5)
    probs = clf.probabilities(windows)
    got = classify(clf, files[0], step=30)
    for field, p in probs.items():
        np.testing.assert_allclose(list(got[field]["probabilities"].values()), p.mean(axis=0), atol=1e-6)


def test_clear_errors(clf, train, files, bvh_dir):
    unlabelled = MotionSequence(files[:2], **DATA)
    with pytest.raises(LabelError, match="has no labels; a classifier trains on labelled windows"):
        fit_classifier(unlabelled, epochs=1)
    other = MotionSequence([files[0], files[3]], labels={"pattern": r"dataset-1_(?P<content>[a-z]+)_"},
                           **DATA)
    with pytest.raises(LabelError, match=r"vocabularies \{content: 2 labels\} are not the "
                                         r"classifier's \{content: 16 labels, style: 15 labels\}"):
        LabelledWindows(other, clf)
    positions = motionzoo.read_bvh(files[0]).positions()
    with pytest.raises(ValueError, match=r"has 21 joints; the classifier's skeleton has 22"):
        classify(clf, positions[:, :21])
    with pytest.raises(ValueError, match=r"expected one take of global joint positions, \(T, 66\)"):
        classify(clf, positions.reshape(len(positions), -1)[:, :63])
    with pytest.raises(ValueError, match="the take has 59 frames at 30 fps; the classifier reads "
                                         "60-frame windows"):
        classify(clf, positions[:59])
    cmu = bvh_dir / "cmu_bvh11" / "131_01.bvh"      # another rig: it lacks the classifier's joints
    with pytest.raises(ValueError) as caught:
        classify(clf, cmu)
    text = str(caught.value)
    assert text.startswith(f"classify: take {cmu} has a different skeleton from the classifier's: it "
                           f"lacks joints ['joint_Root', 'Spine'")
    assert "(classifier: 22 joints, take: 31)" in text and "Seed the model" not in text
    assert text.endswith("or train a classifier on this skeleton "
                         "(motionzoo.models.classifier.fit_classifier)")
    with pytest.raises(ValueError, match="classify: take .*missing.bvh: the BVH file does not exist"):
        classify(clf, str(bvh_dir / "missing.bvh"))
    bare = build("classifier_gru", input_dim=66, units=4, layers=1)
    with pytest.raises(ConventionsError, match="classify: the classifier does not carry its conventions"):
        classify(bare, files[0])
    with pytest.raises(TypeError, match="expected a MotionClassifier"):
        classify(object(), files[0])


def test_motionzoo_classify_is_the_public_call():
    # the preset layer's classify: the library's, also given a preset name or a path
    from motionzoo.presets import classify as public

    assert motionzoo.classify is public and "classify" in motionzoo.__all__
    with pytest.raises(TypeError, match="motionzoo.classify loads it"):
        classify("classifier_gru", "take.bvh")


def test_label_mirror_mirrors_half_the_windows_and_swaps_walk_left_and_right(bvh_dir):
    folder = bvh_dir / "bandai_namco_dataset1"
    pair = [str(folder / f"dataset-1_{c}_active_001.bvh") for c in ("walk-left", "walk-right")]
    seq = MotionSequence(pair, labels="bandai", shuffle=False, batch_size=64, **{**DATA, "step": 2})
    X, ids = seq[0][0], seq.batch_labels(0)
    Xm, idm = LabelledWindows(seq, mirror=True, seed=0)[0]
    flipped = ~np.all(Xm == X, axis=(1, 2))
    assert len(X) >= 20 and 0.25 < flipped.mean() < 0.75, (len(X), flipped.mean())
    norm, rep = seq.normalizer, seq.representation_
    raw = X[flipped] * norm.scale_ + norm.mean_
    np.testing.assert_allclose(Xm[flipped], (rep.mirror_features(raw) - norm.mean_) / norm.scale_,
                               atol=1e-4)
    swap = seq.labels.mirror_ids("content")
    np.testing.assert_array_equal(idm["content"], np.where(flipped, swap[ids["content"]], ids["content"]))
    names = seq.labels.decode("content", idm["content"][flipped])
    was = seq.labels.decode("content", ids["content"][flipped])
    assert all({a, b} == {"walk-left", "walk-right"} and a != b for a, b in zip(names, was))
    np.testing.assert_array_equal(idm["style"], ids["style"])   # styles do not swap
    # the model trains on it when its entry says so (data.label_mirror), and records noise
    clf = fit_classifier(seq, epochs=1, seed=0, units=8, layers=1, label_mirror=True, input_noise=0.1)
    assert clf.zoo_config["data"]["label_mirror"] is True and clf.get_config()["input_noise"] == 0.1
    x = X[:4]
    np.testing.assert_array_equal(clf.probabilities(x)["content"], clf.probabilities(x)["content"])
    with pytest.raises(ValueError, match=r"augment=\['mirror'\]\) without swapping their labels"):
        LabelledWindows(MotionSequence(pair, labels="bandai", augment=["mirror"], **DATA))
    glob = MotionSequence(pair, labels="bandai", window=60, step=10, fps=30, verbose=0)
    with pytest.raises(ValueError, match=r"needs windows in the 'local' representation; the "
                                         r"dataset's is 'global'"):
        LabelledWindows(glob, mirror=True)
