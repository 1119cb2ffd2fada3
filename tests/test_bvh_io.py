"""Reading every real file, agreement with pybvh / a scipy reference, round trips, Skeleton."""
from __future__ import annotations

import os
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import motionzoo
from motionzoo.bvh import BVHError, Motion, Skeleton, read_bvh, write_bvh

# one file per skeleton family in ../shared/data/bvh: (path, joints, channels, fps)
FAMILIES = {
    "cmu31": ("cmu_fairmotion/01_01.bvh", 31, 96, 120),
    "cmu31_3dsmax_names": ("cmu_bvh11/131_01.bvh", 31, 96, 120),
    "xia_cmu31": ("xia_deep_motion_editing/neutral_16_000.bvh", 31, 96, 120),
    "mixamo55": ("pypi_bvhtoolbox/test_freebvh.bvh", 55, 168, 30),
    "lafan1_layout22": ("pypi_bvhtools/test2.bvh", 22, 69, 30),
    "mocapbank19": ("pypi_bvhtoolbox/test_mocapbank.bvh", 19, 60, 30),
    "bandai22x6": ("bandai_namco_dataset1/dataset-1_walk_normal_001.bvh", 22, 132, 30),
}


def test_public_names_are_reexported():
    assert motionzoo.read_bvh is read_bvh and motionzoo.write_bvh is write_bvh
    assert motionzoo.BVHError is BVHError and issubclass(BVHError, ValueError)
    assert motionzoo.Motion is Motion and motionzoo.Skeleton is Skeleton


@pytest.mark.slow
def test_every_real_file_reads(bvh_files):
    assert len(bvh_files) >= 40
    for path in bvh_files:
        m = read_bvh(path)
        assert m.channels.shape == (m.n_frames, m.skeleton.n_channels)
        assert m.channels.dtype == np.float64 and np.all(np.isfinite(m.channels))
        assert m.n_frames > 0 and m.fps > 0
        pos = m.positions()
        assert pos.shape == (m.n_frames, m.skeleton.n_joints, 3) and np.all(np.isfinite(pos))


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_family_layout(bvh_dir, family):
    rel, joints, channels, fps = FAMILIES[family]
    m = read_bvh(bvh_dir / rel)
    assert m.skeleton.n_joints == joints and m.skeleton.n_channels == channels
    assert m.fps == pytest.approx(fps, rel=1e-3)
    assert m.skeleton.parents[0] == -1 and np.all(m.skeleton.parents[1:] >= 0)


def _pybvh_positions(path):
    import pybvh
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        b = pybvh.read_bvh_file(path)
    nodes = b.node_positions()
    is_end = np.array([n.is_end_site() for n in b.nodes])
    return nodes[:, ~is_end], nodes[:, is_end]


def _pybvh_supported(path) -> bool:
    # pybvh models 6 channels on the root and 3 rotations elsewhere only
    sk = read_bvh(path).skeleton
    return len(sk.channels[0]) == 6 and all(len(c) == 3 for c in sk.channels[1:])


@pytest.mark.slow
def test_positions_agree_with_pybvh_on_every_supported_file(bvh_files):
    pytest.importorskip("pybvh")
    checked = set()
    for path in bvh_files:
        if not _pybvh_supported(path):
            continue
        m = read_bvh(path)
        ref_joints, ref_sites = _pybvh_positions(path)
        ours = m.positions(include_end_sites=True)
        extent = np.ptp(ref_joints.reshape(-1, 3), axis=0).max()
        J = m.skeleton.n_joints
        np.testing.assert_allclose(ours[:, :J], ref_joints, rtol=0, atol=1e-6 * extent,
                                   err_msg=str(path))
        # pybvh lists end sites in file order too, i.e. in order of their parent joints
        np.testing.assert_allclose(ours[:, J:], ref_sites, rtol=0, atol=1e-6 * extent,
                                   err_msg=str(path))
        checked.add(path.parent.name)
    assert {"cmu_fairmotion", "cmu_bvh11", "xia_deep_motion_editing", "pypi_bvhtoolbox",
            "pypi_bvhtools"} <= checked


def _reference_positions(m: Motion, frames) -> np.ndarray:
    """Independent per-frame FK with scipy rotations (replace semantics)."""
    sk = m.skeleton
    out = np.zeros((len(frames), sk.n_joints, 3))
    for fi, f in enumerate(frames):
        row = m.channels[f]
        col = 0
        Rw, pw = [], []
        for j, chans in enumerate(sk.channels):
            t = sk.offsets[j].copy()
            order, angles = "", []
            for c in chans:
                if c.endswith("position"):
                    t["XYZ".index(c[0])] = row[col]
                else:
                    order += c[0]
                    angles.append(row[col])
                col += 1
            R = Rotation.from_euler(order, angles, degrees=True).as_matrix()
            p = sk.parents[j]
            pw.append(t if p < 0 else pw[p] + Rw[p] @ t)
            Rw.append(R if p < 0 else Rw[p] @ R)
        out[fi] = pw
    return out


def test_bandai_six_channel_joints_match_a_scipy_reference(bvh_dir):
    # pybvh cannot read these (translation on every joint), so check against scipy
    m = read_bvh(bvh_dir / FAMILIES["bandai22x6"][0])
    frames = [0, 7, m.n_frames // 2, m.n_frames - 1]
    ref = _reference_positions(m, frames)
    extent = np.ptp(ref.reshape(-1, 3), axis=0).max()
    np.testing.assert_allclose(m.positions()[frames], ref, rtol=0, atol=1e-6 * extent)
    # 'add' treats position channels as displacements from the OFFSET
    added = read_bvh(bvh_dir / FAMILIES["bandai22x6"][0], position_channels="add")
    hips = m.skeleton.index("Hips")
    d = added.positions()[:, hips] - m.positions()[:, hips]
    np.testing.assert_allclose(d, np.broadcast_to(m.skeleton.offsets[hips], d.shape), atol=1e-9)


@pytest.mark.parametrize("family", ["cmu31", "mixamo55", "bandai22x6"])
def test_write_read_round_trip(bvh_dir, tmp_path, family):
    m = read_bvh(bvh_dir / FAMILIES[family][0])
    for precision in (6, 3):
        out = tmp_path / f"{family}_{precision}.bvh"
        write_bvh(out, m, precision=precision)
        back = read_bvh(out)
        tol = 0.5 * 10.0 ** -precision + 1e-12 * np.abs(m.channels).max()
        assert back.skeleton.names == m.skeleton.names
        assert back.skeleton.channels == m.skeleton.channels
        assert np.array_equal(back.skeleton.parents, m.skeleton.parents)
        assert back.skeleton.isclose(m.skeleton, atol=tol)
        assert back.frame_time == m.frame_time
        np.testing.assert_allclose(back.channels, m.channels, rtol=0, atol=tol)
    # at full precision the trip is exact, so the skeletons compare equal
    exact = tmp_path / "exact.bvh"
    write_bvh(exact, m, precision=6)
    assert read_bvh(exact).skeleton == read_bvh(exact).skeleton
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]


def test_write_is_atomic(tmp_path):
    sk = Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [1, 0, 0]],
                  [("Xposition", "Yposition", "Zposition"), ("Zrotation",)])
    good = Motion(sk, np.zeros((3, 4)), 0.1)
    target = tmp_path / "m.bvh"
    write_bvh(target, good)
    before = target.read_bytes()
    bad = Motion(sk, np.zeros((3, 4)), 0.1)
    bad.channels[1, 2] = np.nan  # fails while formatting: the old file must survive intact
    with pytest.raises(ValueError, match="non-finite"):
        write_bvh(target, bad)
    assert target.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["m.bvh"]
    with pytest.raises(FileNotFoundError):
        write_bvh(tmp_path / "missing_dir" / "x.bvh", good)


def test_skeleton_api(bvh_dir):
    sk = read_bvh(bvh_dir / FAMILIES["cmu31"][0]).skeleton
    assert sk.names[0] == "Hips" and sk.index("Hips") == 0
    with pytest.raises(KeyError, match="no joint named 'Tail'"):
        sk.index("Tail")
    assert [sk.names[c] for c in sk.children(0)] == ["LHipJoint", "RHipJoint", "LowerBack"]
    lengths = sk.bone_lengths()
    assert lengths[0] == 0 and lengths.shape == (31,)
    np.testing.assert_allclose(lengths[1:], np.linalg.norm(sk.offsets[1:], axis=1))
    assert Skeleton.from_config(sk.get_config()) == sk
    assert sk.rotation_orders[0] == "ZYX" and sk.channels[0][:3] == (
        "Xposition", "Yposition", "Zposition")
    # drop the hand branches (fingers and thumbs): parents stay valid, positions unchanged
    drop = {n for n in sk.names if "Hand" in n or "Thumb" in n or "Finger" in n}
    keep = [n for n in sk.names if n not in drop]
    sub = sk.subset(keep)
    assert sub.names == keep and sub.n_joints == len(keep)
    assert all(-1 <= p < j for j, p in enumerate(sub.parents))
    m = read_bvh(bvh_dir / FAMILIES["cmu31"][0])
    ms = m.subset(keep)
    idx = [sk.index(n) for n in keep]
    np.testing.assert_allclose(ms.positions(), m.positions()[:, idx], atol=1e-9)
    # dropping a middle joint reattaches its child with the summed offset
    mid = sk.subset(["Hips", "LeftLeg"])
    assert mid.parents.tolist() == [-1, 0]
    np.testing.assert_allclose(mid.offsets[1], sk.offsets[sk.index("LHipJoint")]
                               + sk.offsets[sk.index("LeftUpLeg")]
                               + sk.offsets[sk.index("LeftLeg")])
    assert sk != mid


def test_motion_validates_its_arguments():
    sk = Skeleton(["a"], [-1], [[0, 0, 0]], [("Zrotation",)])
    with pytest.raises(ValueError, match=r"shape \(frames, 1\)"):
        Motion(sk, np.zeros((2, 3)), 0.1)
    with pytest.raises(ValueError, match="frame_time"):
        Motion(sk, np.zeros((2, 1)), 0.0)
    with pytest.raises(ValueError, match="position_channels"):
        Motion(sk, np.zeros((2, 1)), 0.1, position_channels="sum")
    with pytest.raises(ValueError, match="duplicate joint name"):
        Skeleton(["a", "a"], [-1, 0], np.zeros((2, 3)), [(), ()])
    with pytest.raises(ValueError, match="parents must precede"):
        Skeleton(["a", "b"], [1, -1], np.zeros((2, 3)), [(), ()])


def test_reading_works_without_the_ik_module(monkeypatch, tmp_path):
    import sys

    import motionzoo.bvh as bvh
    # simulate a missing/broken ik.py: positions_to_bvh must be resolved lazily
    monkeypatch.delattr(bvh, "positions_to_bvh", raising=False)
    monkeypatch.setitem(sys.modules, "motionzoo.bvh.ik", None)
    with pytest.raises(ImportError):
        bvh.positions_to_bvh
    sk = Skeleton(["a"], [-1], [[0, 0, 0]], [("Xposition", "Yposition", "Zposition")])
    write_bvh(tmp_path / "a.bvh", Motion(sk, np.ones((2, 3)), 0.5))
    np.testing.assert_array_equal(bvh.read_bvh(tmp_path / "a.bvh").positions()[:, 0],
                                  np.ones((2, 3)))


@pytest.mark.slow
def test_very_deep_hierarchies_are_written_without_recursion(tmp_path):
    from motionzoo.bvh import Motion, Skeleton, positions_to_bvh

    n = 3000  # well past Python's recursion limit
    rot = ("Zrotation", "Xrotation", "Yrotation")
    sk = Skeleton([f"j{i}" for i in range(n)], np.arange(n) - 1, np.tile([0.0, 1.0, 0.0], (n, 1)),
                  [("Xposition", "Yposition", "Zposition") + rot] + [rot] * (n - 1),
                  end_sites={n - 1: [0.0, 1.0, 0.0]})
    channels = np.zeros((2, sk.n_channels))
    channels[1, 3::3] = 0.01
    motion = Motion(sk, channels, 0.1)
    write_bvh(tmp_path / "deep.bvh", motion)
    back = read_bvh(tmp_path / "deep.bvh")
    assert back.skeleton.isclose(sk) and back.n_frames == 2
    text = (tmp_path / "deep.bvh").read_text()
    # indentation capped at 32 tabs (+2 for the End Site OFFSET line): linear file size
    assert max(len(line) - len(line.lstrip("\t")) for line in text.splitlines()) == 34
    out = positions_to_bvh(motion.positions(), sk, tmp_path / "deep_ik.bvh")
    np.testing.assert_allclose(read_bvh(tmp_path / "deep_ik.bvh").positions(), motion.positions(),
                               atol=1e-3)
    assert out.n_frames == 2


def test_a_slice_of_a_motion_is_those_frames_and_seeds_generation_from_there(bvh_dir):
    from motionzoo.synthesis import prepare_seed

    take = bvh_dir / "bandai_namco_dataset1" / "dataset-1_walk_normal_001.bvh"
    motion = read_bvh(take)
    clip = motion[30:120]
    assert len(clip) == 90 and clip.skeleton is motion.skeleton
    np.testing.assert_array_equal(clip.positions(), motion.positions()[30:120])
    cmu = read_bvh(bvh_dir / "cmu_fairmotion" / "01_01.bvh")
    assert cmu[::4].fps == pytest.approx(cmu.fps / 4) and len(cmu[::4]) == -(-len(cmu) // 4)
    np.testing.assert_array_equal(cmu[::4].positions(), cmu.positions()[::4])
    with pytest.raises(TypeError, match=r"takes a slice of frames \(motion\[120:360\]\), found int"):
        motion[3]
    with pytest.raises(ValueError, match="the step must be a positive whole number of frames, found -1"):
        motion[::-1]
    # a clip as the seed: the window the file gives from frame 30
    model = motionzoo.load("lstm3_long_small")
    np.testing.assert_array_equal(prepare_seed(model, clip).frames,
                                  prepare_seed(model, take, start=30).frames)
