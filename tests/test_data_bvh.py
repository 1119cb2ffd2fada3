"""MotionSequence on real BVH files: exact windows, skeleton checks, short files, zero variance, cache."""
from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

from _bvh_text import TWO_JOINTS
from motionzoo.bvh import read_bvh
from motionzoo.data import MotionSequence, split
from motionzoo.data.cache import PositionCache


@pytest.fixture(scope="module")
def cmu131(bvh_dir):
    # named explicitly: the shared directory may gain files at any time
    return [bvh_dir / "cmu_bvh11" / f"131_0{i}.bvh" for i in (1, 2, 3)]


def test_windows_equal_read_bvh_position_slices(cmu131, tmp_path):
    ds = MotionSequence(cmu131, window=200, step=100, batch_size=5, shuffle=False, normalize=False,
                        cache_dir=tmp_path)
    pos = [read_bvh(p).positions().astype(np.float32).reshape(-1, 93) for p in cmu131]
    starts = [list(range(0, len(p) - 200, 100)) for p in pos]
    assert [len(s) for s in starts] == [8, 11, 10]  # 994, 1247, 1102 frames
    assert ds.n_windows == 29 and len(ds) == 6 and ds.n_features == 93
    assert ds.fps == pytest.approx(120.0, rel=1e-4) and ds.joint_names[0] == "Hips" and ds.parents[0] == -1
    expected = [(f, s) for f, ss in enumerate(starts) for s in ss]
    X = np.concatenate([ds[i][0] for i in range(len(ds))])
    y = np.concatenate([ds[i][1] for i in range(len(ds))])
    for k, (f, s) in enumerate(expected):
        np.testing.assert_array_equal(X[k], pos[f][s:s + 200])
        np.testing.assert_array_equal(y[k], pos[f][s + 200])
    # the same from the cache, and from a directory source
    folder = tmp_path / "takes"
    folder.mkdir()
    for path in cmu131:
        shutil.copy(path, folder)
    again = MotionSequence(folder, window=200, step=100, batch_size=5, shuffle=False,
                           normalize=False, cache_dir=tmp_path)
    np.testing.assert_array_equal(again[3][0], ds[3][0])


def test_mixed_skeletons_raise_naming_files_and_first_difference(bvh_dir, cmu131, tmp_path):
    other = bvh_dir / "cmu_fairmotion" / "01_01.bvh"
    with pytest.raises(ValueError) as err:
        MotionSequence([cmu131[0], other], window=100, cache_dir=tmp_path)
    msg = str(err.value)
    assert "01_01.bvh" in msg and "131_01.bvh" in msg
    assert "joint 2 is 'LeftUpLeg' where the first file has 'LeftHip'" in msg
    assert "joint_map='auto'" in msg   # the hint names the way to merge the naming variants
    # the 11 joints the two CMU naming variants share by name (no arms) are below the floor
    with pytest.raises(ValueError, match=r"would keep only 11 of the 31 joints .* min_shared=0.5") as err:
        MotionSequence([cmu131[0], other], window=100, joints="shared", cache_dir=tmp_path)
    assert "LeftShoulder" in str(err.value) and "--min-shared 0" in str(err.value)
    # asked for, they make one dataset, with a warning naming the joints dropped per file
    with pytest.warns(UserWarning, match="keeps the 11 joints all 2 files share") as rec:
        ds = MotionSequence([cmu131[0], other], window=100, step=100, shuffle=False, normalize=False,
                            joints="shared", min_shared=0, cache_dir=tmp_path)
    drops = str(rec[0].message)
    assert f"{cmu131[0]}: LHipJoint" not in drops and "LeftHip, LeftKnee" in drops
    assert "(20 of 31)" in drops and "LeftUpLeg, LeftLeg" in drops
    shared = [n for n in read_bvh(cmu131[0]).skeleton.names if n in set(read_bvh(other).skeleton.names)]
    assert ds.joint_names == shared and len(shared) == 11
    full = read_bvh(other)
    idx = [full.skeleton.names.index(n) for n in shared]
    f, s = ds.index
    k = int(np.flatnonzero(f == 1)[0])
    batch = np.concatenate([ds[i][0] for i in range(len(ds))])
    expected = full.positions()[s[k]:s[k] + 100, idx].astype(np.float32).reshape(100, -1)
    np.testing.assert_array_equal(batch[k], expected)
    with pytest.raises(ValueError, match=r"131_01.bvh: 1 of the 2 joints asked for are not in it "
                                         r"\(NoSuchJoint\); it has 31 joints \(Hips, LHipJoint, "
                                         r"LeftHip, LeftKnee, LeftAnkle, ... \(26 more\)\)$"):
        MotionSequence([cmu131[0]], window=100, joints=["Hips", "NoSuchJoint"], cache_dir=tmp_path)
    with pytest.raises(ValueError, match=r"3 of the 4 joints asked for are not in it .*: another "
                                         r"skeleton. Ask for joints it has, or rename the file's joints"):
        MotionSequence([cmu131[0]], window=100, joints=["Hips", "Spine", "Hand_L", "Hand_R"],
                       cache_dir=tmp_path)


@pytest.mark.parametrize("asked, kept, parents", [
    # parents before children: the order asked for (a model's conventions), which the columns follow
    (["Hips", "lowerback", "LHipJoint", "LeftHip"], ["Hips", "lowerback", "LHipJoint", "LeftHip"],
     [None, "Hips", "Hips", "LHipJoint"]),
    # a child before its parent: the file's order
    (["LeftHip", "lowerback", "Hips", "LHipJoint"], ["Hips", "LHipJoint", "LeftHip", "lowerback"],
     [None, "Hips", "LHipJoint", "Hips"]),
])
def test_joints_asked_for_come_in_one_order_in_names_and_columns(cmu131, tmp_path, asked, kept, parents):
    ds = MotionSequence([cmu131[0]], window=100, step=100, shuffle=False, normalize=False,
                        joints=asked, cache_dir=tmp_path)
    assert ds.joint_names == kept and list(ds.skeleton.names) == kept
    assert [None if p < 0 else kept[p] for p in ds.parents] == parents
    full = read_bvh(cmu131[0])
    idx = [full.skeleton.index(n) for n in kept]
    _, s = ds.index
    expected = full.positions()[s[0]:s[0] + 100, idx].astype(np.float32).reshape(100, -1)
    np.testing.assert_array_equal(ds[0][0][0], expected)


def test_short_files_are_skipped_with_a_warning_naming_them(bvh_dir, tmp_path):
    d = bvh_dir / "bandai_namco_dataset1"
    files = [d / "dataset-1_walk_normal_001.bvh", d / "dataset-1_dash_normal_001.bvh",
             d / "dataset-1_run_normal_001.bvh"]
    with pytest.warns(UserWarning, match="shorter than window") as rec:
        ds = MotionSequence(files, window=50, step=25, cache_dir=tmp_path)
    msg = str(rec[0].message)
    assert "dataset-1_dash_normal_001.bvh (20 frames)" in msg
    assert "dataset-1_run_normal_001.bvh (24 frames)" in msg
    assert "walk_normal" not in msg
    assert ds.files == [str(files[0])] and ds.n_windows == (195 - 51) // 25 + 1


def test_zero_variance_features_stay_finite(bvh_dir, tmp_path):
    # Bandai-Namco: the joint_Root never moves (3 constant features); Mixamo: static fingers
    bandai = bvh_dir / "bandai_namco_dataset1" / "dataset-1_walk_normal_001.bvh"
    ds = MotionSequence([bandai], window=50, step=10, cache_dir=tmp_path)
    n = ds.normalizer
    assert np.count_nonzero(n.var_ == 0) == 3 and np.all(n.scale_[n.var_ == 0] == 1.0)
    X, y = ds[0]
    assert np.isfinite(X).all() and np.isfinite(y).all()
    assert np.all(X[..., n.var_ == 0] == 0)
    mixamo = bvh_dir / "pypi_bvhtoolbox" / "test_freebvh.bvh"
    for root in ("global", "window"):
        ds = MotionSequence([mixamo], window=30, step=5, root=root, targets="sequence", cache_dir=tmp_path)
        assert ds.n_features == 165 and ds.fps == pytest.approx(30.0, rel=1e-4)
        for i in range(len(ds)):
            X, y = ds[i]
            assert np.isfinite(X).all() and np.isfinite(y).all() and np.abs(X).max() < 1e4
        seed, truth = ds.seeds(2, 20)
        assert np.isfinite(seed).all() and seed.shape == (2, 30, 165) and truth.shape == (2, 20, 165)


def _entries(d):
    return sorted(d.glob("positions-*.npz"))


def test_cache_reuse_invalidation_and_corruption_recovery(bvh_dir, tmp_path, monkeypatch):
    src = bvh_dir / "xia_deep_motion_editing" / "depressed_18_000.bvh"
    path = tmp_path / "take.bvh"
    shutil.copy(src, path)
    cache = tmp_path / "cache"
    truth = read_bvh(path).positions().astype(np.float32).reshape(-1, 93)
    kw = dict(window=50, step=50, shuffle=False, normalize=False, cache_dir=cache)

    ds = MotionSequence([path], **kw)
    assert len(_entries(cache)) == 1
    np.testing.assert_array_equal(ds[0][0][1], truth[50:100])

    # a hit does not parse the file again
    import motionzoo.bvh
    real_read = motionzoo.bvh.read_bvh
    monkeypatch.setattr(motionzoo.bvh, "read_bvh", lambda *a, **k: pytest.fail("cache was not used"))
    np.testing.assert_array_equal(MotionSequence([path], **kw)[0][0], ds[0][0])
    monkeypatch.setattr(motionzoo.bvh, "read_bvh", real_read)

    # a changed file is re-read: shift frame 0's root x by 10 units
    lines = path.read_text().splitlines()
    i = lines.index(next(ln for ln in lines if ln.startswith("Frame Time"))) + 1
    vals = lines[i].split()
    vals[0] = repr(float(vals[0]) + 10.0)
    lines[i] = " ".join(vals)
    path.write_text("\n".join(lines) + "\n")
    changed = MotionSequence([path], **kw)
    assert len(_entries(cache)) == 2
    np.testing.assert_allclose(changed[0][0][0, 0, 0::3], truth[0, 0::3] + 10.0, atol=1e-3)
    np.testing.assert_array_equal(changed[0][0][0, 1:], truth[1:50])
    fresh = read_bvh(path).positions().astype(np.float32).reshape(-1, 93)

    # corrupt entries (truncated, garbage, valid zip with wrong data) are rebuilt, never trusted
    entry = max(_entries(cache), key=os.path.getmtime)
    good = entry.read_bytes()
    for bad in (good[: len(good) // 2], b"not a zip at all", None):
        if bad is None:
            with np.load(entry) as z:
                meta = z["meta"]
                wrong = z["positions"] + 1.0
            with open(entry, "wb") as f:
                np.savez(f, positions=wrong.astype(np.float32), meta=meta)
        else:
            entry.write_bytes(bad)
        rebuilt = MotionSequence([path], **kw)
        np.testing.assert_array_equal(np.concatenate([rebuilt[0][0][0], rebuilt[0][1][:1]]), fresh[:51])
        assert PositionCache(cache).load(entry.name[len("positions-"):-4]) is not None  # rewritten, valid
    assert not list(cache.glob(".tmp-*"))  # atomic writes leave no temporaries


def test_cache_dir_from_environment_and_disabled(bvh_dir, tmp_path, monkeypatch):
    src = bvh_dir / "xia_deep_motion_editing" / "depressed_18_000.bvh"
    monkeypatch.setenv("MOTIONZOO_CACHE_DIR", str(tmp_path / "env-cache"))
    MotionSequence([src], window=50)
    assert len(_entries(tmp_path / "env-cache")) == 1
    MotionSequence([src], window=50, cache_dir=False)
    assert len(_entries(tmp_path / "env-cache")) == 1


def test_reading_progress_is_a_bar_on_a_terminal_and_a_line_elsewhere(cmu131, tmp_path, capsys,
                                                                      monkeypatch):
    MotionSequence(cmu131[:2], window=100, cache_dir=tmp_path / "a", verbose=True)
    out = capsys.readouterr().out   # captured: not a terminal, so Keras' 2 (one line), no bar
    assert out.startswith("motionzoo: read 2 BVH file(s), ") and out.count("\n") == 1
    assert not any(c in out for c in "\r\b\x1b")
    import motionzoo._progress

    monkeypatch.setattr(motionzoo._progress, "stdout_is_terminal", lambda: True)
    MotionSequence(cmu131[:2], window=100, cache_dir=tmp_path / "b", verbose=True)
    assert "2/2" in capsys.readouterr().out   # Keras' Progbar
    MotionSequence(cmu131[:2], window=100, cache_dir=tmp_path / "c", verbose=0)
    assert capsys.readouterr().out == ""


def test_split_real_files_by_window(cmu131, tmp_path):
    train, val, test = split(cmu131, val=4, test=4, window=200, step=100, cache_dir=tmp_path)
    assert (val.n_windows, test.n_windows) == (4, 4) and train.n_windows >= 29 - 8 - 4
    X, y = train[0]
    assert X.shape == (min(32, train.n_windows), 200, 93) and y.shape == (X.shape[0], 93)


_HEAD = TWO_JOINTS + """Frames: %d
Frame Time: 0.0333333
"""


def _take(path, n_frames, row=lambda f: f"{f} 90 0 0 0 0 {f % 30} 0 0"):
    path.write_text(_HEAD % n_frames + "".join(row(f) + "\n" for f in range(n_frames)))
    return path


def test_a_file_with_zero_frames_is_skipped_like_any_short_file(tmp_path):
    _take(tmp_path / "a_long.bvh", 60)
    _take(tmp_path / "b_empty.bvh", 0)
    with pytest.warns(UserWarning, match=r"skipped 1 file\(s\) shorter than window \+ 1 = 21 "
                                         r"frames: .*b_empty.bvh \(0 frames\)"):
        ds = MotionSequence(tmp_path, window=20, step=10, cache_dir=tmp_path / "cache")
    assert ds.n_windows == (60 - 21) // 10 + 1


def test_values_beyond_float32_are_refused_naming_file_and_channel(tmp_path):
    path = _take(tmp_path / "huge.bvh", 30, row=lambda f: f"{'1e39' if f == 7 else f} 90 0 0 0 0 0 0 0")
    with pytest.raises(ValueError, match=r"huge.bvh: frame 8, channel Hips Xposition: expected a "
                                         r"value within float32's range .*found 1e\+39"):
        MotionSequence(path, window=10, step=5, cache_dir=False)
    arrays = [np.zeros((30, 2, 3))]
    arrays[0][4, 1, 2] = 1e39
    with pytest.raises(ValueError, match=r"array\[0\]: frame 4, value 5 \(joint 1, z\): expected a "
                                         r"finite float32 position .*found 1e\+39"):
        MotionSequence(arrays, window=10, step=5)


@pytest.mark.parametrize("fps", [0, -30, float("nan")])
def test_array_fps_must_be_positive(fps):
    with pytest.raises(ValueError, match=r"fps must be a positive number of frames per second; "
                                         rf"got {fps!r}"):
        MotionSequence([np.zeros((30, 2, 3))], window=10, step=5, fps=fps)


@pytest.mark.parametrize("damage", ["no parents", "joint count", "frame_time 0"])
def test_cache_entries_with_wrong_metadata_are_rebuilt(tmp_path, damage):
    import json

    path = _take(tmp_path / "take.bvh", 40)
    cache = tmp_path / "cache"
    kw = dict(window=10, step=5, shuffle=False, normalize=False, cache_dir=cache)
    truth = MotionSequence(path, **kw)[0][0]
    (entry,) = _entries(cache)
    with np.load(entry) as z:
        meta = json.loads(bytes(z["meta"]).decode())
        positions = z["positions"]
    if damage == "no parents":
        del meta["skeleton"]["parents"]
    elif damage == "joint count":
        meta["skeleton"]["names"].append("Extra")
    else:
        meta["frame_time"] = 0
    with open(entry, "wb") as f:  # the checksum of the positions is still right
        np.savez(f, positions=positions, meta=np.frombuffer(json.dumps(meta).encode(), np.uint8))
    key = entry.name[len("positions-"):-len(".npz")]
    assert PositionCache(cache).load(key) is None and not entry.exists()
    np.testing.assert_array_equal(MotionSequence(path, **kw)[0][0], truth)
    assert PositionCache(cache).load(key) is not None  # rebuilt, valid


def test_many_short_files_are_summarised_not_listed(tmp_path):
    # issue 21 #23: 220 short takes gave a 20 KB warning line
    _take(tmp_path / "a_long.bvh", 60)
    for i in range(30):
        _take(tmp_path / f"short_{i:02d}.bvh", 5 + i % 7)
    with pytest.warns(UserWarning) as rec:
        ds = MotionSequence(tmp_path, window=20, step=10, cache_dir=tmp_path / "cache")
    msg = next(str(r.message) for r in rec if "skipped" in str(r.message))
    assert msg.startswith("skipped 30 file(s) shorter than window + 1 = 21 frames: 5-11 frames long: "
                          "short_00.bvh (5 frames), short_01.bvh (6 frames), short_02.bvh (7 frames) "
                          "and 27 more (the full list: the dataset's .skipped")
    assert len(msg) < 300 and "short_29" not in msg
    assert len(ds.skipped) == 30 and ds.skipped[-1].endswith("short_29.bvh (6 frames)")


def test_no_long_enough_file_is_one_short_error(tmp_path):
    for i in range(12):
        _take(tmp_path / f"short_{i:02d}.bvh", 8)
    with pytest.raises(ValueError, match=r"no file has the window \+ 1 = 21 frames one sample needs; all "
                                         r"12 are 8 frames long: short_00.bvh \(8 frames\), .* and 9 more"):
        MotionSequence(tmp_path, window=20, step=10, cache_dir=tmp_path / "cache")
