"""split(): counts, fractions, by file, no frame shared between training and held-out windows."""
from __future__ import annotations

import numpy as np
import pytest

from motionzoo.data import MotionSequence, Normalizer, split


def _arrays(lengths=(400, 250, 333, 120, 500), seed=0):
    rng = np.random.default_rng(seed)
    return [np.cumsum(rng.standard_normal((n, 9)), axis=0).astype(np.float32) for n in lengths]


def _frames(ds, span):
    """Set of (file, frame) pairs touched by the windows of ds (inputs and target)."""
    f, s = ds.index
    return {(int(a), int(b) + k) for a, b in zip(f, s) for k in range(span)}


@pytest.mark.parametrize("targets", ["next", "sequence"])
def test_split_by_window_never_leaks_frames(targets):
    arrs = _arrays()
    train, val, test = split(arrs, val=12, test=10, window=20, step=10, seed=4, targets=targets)
    assert val.n_windows == 12 and test.n_windows == 10
    tr, va, te = _frames(train, 21), _frames(val, 21), _frames(test, 21)
    assert not tr & va and not tr & te and not va & te
    # only the straddling windows are dropped: every other window lands in training
    allds = MotionSequence(arrs, window=20, step=10, normalize=False)
    f, s = allds.index
    held = va | te
    clean = sum(1 for a, b in zip(f, s) if not {(int(a), int(b) + k) for k in range(21)} & held)
    assert train.n_windows == clean and train.n_windows + 22 < allds.n_windows
    # held-out sets come in source order and do not shuffle
    vf, vs = val.index
    assert list(zip(vf, vs)) == sorted(zip(vf, vs)) and not val.shuffle and train.shuffle


def test_split_deterministic_for_seed_and_differs_across_seeds():
    arrs = _arrays()
    a = split(arrs, val=5, test=5, window=20, step=10, seed=1)
    b = split(arrs, val=5, test=5, window=20, step=10, seed=1)
    c = split(arrs, val=5, test=5, window=20, step=10, seed=2)
    for x, y in zip(a, b):
        assert all(np.array_equal(p, q) for p, q in zip(x.index, y.index))
    assert any(not np.array_equal(p, q) for x, y in zip(a, c) for p, q in zip(x.index, y.index))


def test_normalizer_fitted_on_train_only_and_shared():
    arrs = _arrays()
    train, val, test = split(arrs, val=0.1, test=0.1, window=20, step=10)
    assert val.normalizer is train.normalizer is test.normalizer
    raw = split(arrs, val=0.1, test=0.1, window=20, step=10, normalize=False)[0]
    assert raw.normalizer is None
    frames = np.concatenate([raw[i][0].reshape(-1, 9) for i in range(len(raw))])
    np.testing.assert_allclose(train.normalizer.mean_, frames.mean(0), rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(train.normalizer.scale_, frames.std(0), rtol=1e-6)
    # a given fitted normaliser is used as is
    n = Normalizer().fit(np.zeros((2, 9)) + [[0.0], [1.0]])
    t2, v2, _ = split(arrs, val=0.1, test=0.1, window=20, step=10, normalizer=n)
    assert t2.normalizer is n and v2.normalizer is n


def test_fractions_counts_and_by_file():
    arrs = _arrays()
    n_all = MotionSequence(arrs, window=20, step=10, normalize=False).n_windows
    train, val, test = split(arrs, val=0.1, test=0.2, window=20, step=10)
    assert val.n_windows == round(0.1 * n_all) and test.n_windows == round(0.2 * n_all)
    train, val, test = split(arrs, val=10, test=10, window=20, step=10, by="file", seed=0)
    ftr, fva, fte = (set(np.asarray(d.files)[np.unique(d.index[0])]) for d in (train, val, test))
    assert not ftr & fva and not ftr & fte and not fva & fte
    assert val.n_windows >= 10 and test.n_windows >= 10
    assert train.n_windows + val.n_windows + test.n_windows == n_all  # nothing dropped by file
    assert split(arrs, val=0, test=5, window=20, step=10)[1] is None
    with pytest.raises(ValueError, match=r"nothing is left for training \(use fractions such as "
                                         r"val=0.1"):
        split(arrs, val=500, test=500, window=20, step=10)
    # fractions already: the hint is the data's size, not fractions
    short = [a[:25] for a in arrs[:1]]
    with pytest.raises(ValueError, match=r"of the 3 windows; nothing is left for training \(1 "
                                         r"file\(s\) of 25 frames make only 3 windows of 20 frames "
                                         r"\(step 2\): give more or longer takes, or a shorter window\)"):
        split(short, val=0.5, test=0.5, window=20, step=2)
    with pytest.raises(ValueError, match=r"only 0 windows are free of test frames; cannot hold out 1 for "
                                         r"validation \(25 frames in all make 3 overlapping windows"):
        split(short, val=0.3, test=0.3, window=20, step=2)
    with pytest.raises(ValueError, match="by must be"):
        split(arrs, by="frame", window=20)


def test_split_of_an_existing_sequence_reuses_its_positions():
    arrs = _arrays()
    ds = MotionSequence(arrs, window=20, step=10, batch_size=7, root="window")
    train, val, test = split(ds, val=0.1, test=0.1)
    assert train._store is ds._store and train.root == "window" and train.batch_size == 7
    X, y = val[0]
    assert X.shape[1:] == (20, 9) and np.isfinite(X).all()


def test_file_split_holds_out_whole_takes_reproducibly(bvh_dir):
    from motionzoo.data.splits import file_split

    d = bvh_dir / "bandai_namco_dataset1"
    train, test = file_split(d, 0.15, seed=0)
    assert set(train).isdisjoint(test) and len(train) + len(test) == len(list(d.glob("*.bvh")))
    assert len(test) == max(1, round(0.15 * (len(train) + len(test))))
    assert file_split(d, 0.15, seed=0) == (train, test) and file_split(d, 0.15, seed=1) != (train, test)
    with pytest.raises(ValueError, match="test_share must be in"):
        file_split(d, 1.5)


# ------------------------------------------------------------------ issue 18 section 4
def test_by_file_never_holds_out_the_file_with_most_windows_when_others_can():
    arrs = _arrays((300, 300, 2000, 300, 300))
    for seed in range(8):
        train, val, test = split(arrs, val=0.1, test=0.1, by="file", seed=seed, window=30, step=15)
        assert set(train.index[0].tolist()) >= {2}, seed   # before: some seeds held it out
        assert val.n_windows >= 17 and test.n_windows >= 17
        assert 2 * train.n_windows >= train.n_windows + val.n_windows + test.n_windows


def test_default_parts_leave_training_data_or_name_what_to_pass():
    from motionzoo.data.splits import default_parts

    assert default_parts([400] * 5, 30, 15, by="file") == (0.1, 0.1)
    assert default_parts([400] * 500, 30, 15, by="window") == (500, 500)
    # three equal files: 10 % of the windows is one file each, which leaves a third: one file each
    assert default_parts([100] * 3, 30, 15, by="file") == (5, 5)
    with pytest.raises(ValueError, match=r"a split by file needs 3 files long enough for a window "
                                         r"\(31 frames: .*; 2 are: split by window \(by='window', "
                                         r"--split-by window\), or train without validation"):
        default_parts([400, 400, 20, 10], 30, 15, by="file")


def test_split_record_names_each_parts_files_and_frames():
    from motionzoo.data.splits import split_record

    arr = np.arange(300, dtype=np.float32).reshape(100, 3)
    train, val, test = split([arr, arr[:50] + 1], val=2, test=2, window=10, step=10, seed=0)
    record = split_record({"train": train, "val": val, "test": test},
                          labels={"array[1]": "b.bvh"}, digests={"array[0]": "d0"})
    # seed 0 puts file 1 (4 windows: starts 0..30) last: test its last two windows (frames 20:41),
    # val the last two before them that share no frame (file 0's start 80, file 1's start 0),
    # training the windows of file 0 that share no frame with val (starts 0..60: frames 0:71)
    assert record["test"] == {"windows": 2, "batches": 1, "files": [
        {"file": "b.bvh", "windows": 2, "frames": [[20, 41]]}]}
    assert record["val"]["files"] == [
        {"file": "array[0]", "digest": "d0", "windows": 1, "frames": [[80, 91]]},
        {"file": "b.bvh", "windows": 1, "frames": [[0, 11]]}]
    assert record["train"]["files"] == [{"file": "array[0]", "digest": "d0", "windows": 7,
                                         "frames": [[0, 71]]}]
    assert split_record({"test": None}) == {"test": {"windows": 0, "batches": 0, "files": []}}


def test_split_overlap_matches_copies_by_digest_and_presets_by_name():
    from motionzoo.data.splits import split_overlap

    trained = {"files": [{"file": "/a/x.bvh", "digest": "d1", "frames": [[0, 50], [80, 120]]},
                         {"file": "/a/y.bvh", "digest": "d2", "frames": [[0, 100]]}]}
    held = {"files": [{"file": "/copy/x.bvh", "digest": "d1", "frames": [[40, 90]]},
                      {"file": "/a/y.bvh", "digest": "other", "frames": [[0, 100]]},
                      {"file": "/b/z.bvh", "frames": [[0, 10]]}]}
    assert split_overlap(trained, held) == [{"file": "/copy/x.bvh", "frames": [[40, 50], [80, 90]]}]
    assert split_overlap({"files": [{"file": "z.bvh", "frames": [[0, 2**62]], "match": "name"}]},
                         held) == [{"file": "/b/z.bvh", "frames": [[0, 10]]}]


def test_split_warnings_name_small_and_one_file_parts():
    from motionzoo.data.splits import split_warnings

    train, val, test = split(_arrays((400, 250, 333)), val=3, test=0, window=20, step=10,
                             batch_size=4, seed=0)
    lines = split_warnings({"train": train, "val": val, "test": test})
    assert lines == ["the validation split has 1 batch (3 windows, batch_size 4) from 1 file, "
                     "fewer than 4: its figures are noisy",
                     f"the validation split comes from one file (array[{val.index[0][0]}]): its "
                     f"figures describe that take alone"]


def test_file_split_reproduces_the_presets_held_out_takes(bvh_dir):
    import json
    from pathlib import Path

    from motionzoo.data.splits import file_split
    from motionzoo.presets import PRESETS_DIR

    train, test = file_split(bvh_dir / "bandai_namco_dataset1", 0.15, seed=0)
    for name in ("lstm3_long_small", "lstm3_small"):
        card = json.loads((Path(PRESETS_DIR) / name / "card.json").read_text())
        assert card["training"]["held_out"] == [Path(f).name for f in test]
        assert card["training"]["held_out"] == card["quality"]["test_files"]
        assert card["training"]["train_files"] == [Path(f).name for f in train]
        assert len(card["training"]["train_files"]) == card["training"]["fingerprint"]["files"]
