"""positions -> BVH (inverse kinematics): exact round trips on real files, sane output on noise."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import REAL_FAMILIES
from motionzoo.bvh import Motion, Skeleton, euler_to_matrix, matrix_to_euler, read_bvh
from motionzoo.bvh.ik import (
    _kabsch,
    _min_rotation,
    consensus_skeleton,
    positions_to_bvh,
    positions_to_channels,
    translation_carriers,
)

MAX_FRAMES = 240  # per file, spread over the whole take, keeps the 46-file sweep fast

ROOT6 = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
ROT3 = ("Zrotation", "Xrotation", "Yrotation")


def _subsample(motion: Motion) -> Motion:
    step = max(1, -(-motion.n_frames // MAX_FRAMES))
    return Motion(motion.skeleton, motion.channels[::step], motion.frame_time * step)


def _extent(pos: np.ndarray) -> float:
    return float(np.ptp(pos.reshape(-1, 3), axis=0).max())


@pytest.mark.slow
def test_round_trip_every_real_file(bvh_files, tmp_path):
    assert len(bvh_files) >= 40
    families = set()
    worst = 0.0
    for path in bvh_files:
        motion = _subsample(read_bvh(path))
        pos = motion.positions()
        out = tmp_path / "rt.bvh"
        written = positions_to_bvh(pos, motion, out)
        back = read_bvh(out)
        assert back.skeleton.isclose(motion.skeleton), path
        assert back.n_frames == motion.n_frames and back.frame_time == pytest.approx(motion.frame_time)
        err = np.abs(back.positions() - pos).max() / _extent(pos)
        assert err < 1e-4, f"{path.name}: round-trip error {err:.2e} of the extent"
        # what was returned is what was written
        np.testing.assert_allclose(written.channels, back.channels, atol=1e-6, rtol=0)
        worst = max(worst, err)
        families.add((motion.skeleton.n_joints, len(motion.skeleton.channels[1])))
    # CMU 31, Bandai 22x6, Mixamo 55, LAFAN1 22x3, 19-joint
    assert {(31, 3), (22, 6), (55, 3), (22, 3), (19, 3)} <= families
    assert worst < 1e-6  # in fact ~2e-8 at 6 decimals


def test_flat_input_and_frame_time(bvh_dir, tmp_path):
    motion = _subsample(read_bvh(bvh_dir / "pypi_bvhtoolbox" / "test_mocapbank.bvh"))
    pos = motion.positions()
    a = positions_to_bvh(pos, motion.skeleton, None)
    b = positions_to_bvh(pos.reshape(len(pos), -1), motion.skeleton, tmp_path / "b.bvh",
                         frame_time=1 / 30)
    np.testing.assert_array_equal(a.channels, b.channels)
    assert a.frame_time == pytest.approx(1 / 120) and read_bvh(tmp_path / "b.bvh").fps == pytest.approx(30)
    assert positions_to_bvh(pos, motion, None).frame_time == motion.frame_time


def test_noisy_positions_write_a_valid_file(bvh_dir, tmp_path):
    motion = _subsample(read_bvh(bvh_dir / "cmu_bvh11" / "131_01.bvh"))
    sk = motion.skeleton
    rng = np.random.default_rng(0)
    pos = motion.positions() + rng.normal(0, 0.3, (motion.n_frames, sk.n_joints, 3))
    positions_to_bvh(pos, sk, tmp_path / "noisy.bvh")
    back = read_bvh(tmp_path / "noisy.bvh")
    assert back.skeleton.isclose(sk) and back.n_frames == motion.n_frames
    got = back.positions()
    assert np.all(np.isfinite(got))
    # the root follows the positions exactly; bones keep the skeleton's lengths
    np.testing.assert_allclose(got[:, 0], pos[:, 0], atol=1e-5)
    par = sk.parents
    lengths = np.linalg.norm(got[:, 1:] - got[:, par[1:]], axis=-1)
    np.testing.assert_allclose(lengths, np.broadcast_to(sk.bone_lengths()[1:], lengths.shape), atol=1e-4)
    # a joint with a single child points its bone exactly where the noisy child is
    for j in range(sk.n_joints):
        kids = sk.children(j)
        if len(kids) == 1 and np.linalg.norm(sk.offsets[kids[0]]) > 0:
            c = kids[0]
            want = pos[:, c] - pos[:, j]
            have = got[:, c] - got[:, j]
            cos = np.sum(want * have, -1) / np.linalg.norm(want, axis=-1) / np.linalg.norm(have, axis=-1)
            assert cos.min() > 1 - 1e-9, sk.names[j]


def _toy(children_offsets, zero_link=False):
    """Root (6 channels) with children; optionally through a zero-offset joint (CMU's LHipJoint)."""
    names, parents, offsets, channels = ["root"], [-1], [[0, 0, 0]], [ROOT6]
    hub = 0
    if zero_link:
        names.append("link")
        parents.append(0)
        offsets.append([0, 0, 0])
        channels.append(ROT3)
        hub = 1
    for k, off in enumerate(children_offsets):
        names.append(f"c{k}")
        parents.append(hub)
        offsets.append(off)
        channels.append(ROT3)
    return Skeleton(names, parents, offsets, channels)


@pytest.mark.parametrize("zero_link", [False, True])
def test_root_rotation_recovered_by_procrustes(zero_link):
    sk = _toy([[10, 0, 0], [0, 5, 0], [-3, 0, 4]], zero_link=zero_link)
    rng = np.random.default_rng(1)
    angles = rng.uniform(-80, 80, (50, 3))
    R = euler_to_matrix(angles, "ZXY")
    root = rng.normal(0, 20, (50, 3))
    children = [root[:, None] + np.einsum("fij,j->fi", R, o)[:, None]
                for o in sk.offsets[1 + zero_link:]]
    pos = np.concatenate([root[:, None]] * (1 + zero_link) + children, axis=1)
    ch = positions_to_channels(pos, sk)
    np.testing.assert_allclose(ch[:, :3], root, atol=1e-12)
    np.testing.assert_allclose(ch[:, 3:6], angles, atol=1e-8)  # through the link too
    np.testing.assert_allclose(ch[:, 6:], 0.0, atol=1e-8)      # children need no rotation


def test_single_child_is_a_pure_swing():
    sk = Skeleton(["root", "a", "b"], [-1, 0, 1], [[0, 0, 0], [0, 10, 0], [0, 10, 0]],
                  [ROOT6, ROT3, ROT3])
    # bend b's bone by 90 degrees about z at "a": the local rotation of a is Rz(90)
    pos = np.array([[[0, 0, 0], [0, 10, 0], [-10, 10, 0]]], dtype=float)
    ch = positions_to_channels(pos, sk)
    np.testing.assert_allclose(ch[0, 6:9], [90, 0, 0], atol=1e-9)  # Z X Y
    # folding back on itself (180 degrees) still gives a rotation that reproduces it
    pos = np.array([[[0, 0, 0], [0, 10, 0], [0, 0, 0]]], dtype=float)
    R = euler_to_matrix(positions_to_channels(pos, sk)[0, 6:9], "ZXY")
    np.testing.assert_allclose(R @ [0, 10, 0], [0, -10, 0], atol=1e-9)


def test_rotation_helpers():
    rng = np.random.default_rng(2)
    R = euler_to_matrix(rng.uniform(-180, 180, (20, 3)), "XYZ")
    rest = rng.normal(size=(4, 3))
    np.testing.assert_allclose(_kabsch(rest, np.einsum("fij,kj->fki", R, rest)), R, atol=1e-12)
    a = np.array([0.0, 0.0, 1.0])
    b = rng.normal(size=(20, 3))
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    b[0] = -a
    M = _min_rotation(a, b)
    np.testing.assert_allclose(M @ a, b, atol=1e-12)
    np.testing.assert_allclose(M @ M.transpose(0, 2, 1), np.broadcast_to(np.eye(3), M.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(M), 1.0, atol=1e-12)
    # minimal: nothing turns about the axis a x b, so a vector along it stays put
    axis = np.cross(a, b[1:])
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    np.testing.assert_allclose(np.einsum("fij,fj->fi", M[1:], axis), axis, atol=1e-12)
    assert matrix_to_euler(M, "ZXY").shape == (20, 3)


def test_bad_input(tmp_path):
    sk = _toy([[10, 0, 0], [0, 5, 0]])
    with pytest.raises(ValueError, match=r"\(F, 3, 3\)"):
        positions_to_bvh(np.zeros((4, 2, 3)), sk, tmp_path / "x.bvh")
    with pytest.raises(ValueError, match="NaN"):
        positions_to_bvh(np.full((4, 3, 3), np.nan), sk, tmp_path / "x.bvh")
    with pytest.raises(ValueError, match="frame_time"):
        positions_to_bvh(np.zeros((4, 9)), sk, tmp_path / "x.bvh", frame_time=0)
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- rotations the positions leave open

def _local_rotations(motion: Motion) -> np.ndarray:
    """(J, F, 3, 3) local rotation of every joint, from the channels."""
    sk = motion.skeleton
    lay = sk.layout()
    out = []
    for j in range(sk.n_joints):
        cols = lay["rot_index"][j]
        angles = np.where(cols >= 0, motion.channels[:, np.maximum(cols, 0)], 0.0)
        out.append(euler_to_matrix(angles, "".join("XYZ"[a] for a in lay["rot_perm"][j])))
    return np.stack(out)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    tr = np.einsum("...ik,...ik->...", a, b)
    return np.degrees(np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0)))


BANDAI = "bandai_namco_dataset1/dataset-1_walk_normal_001.bvh"


@pytest.mark.parametrize("with_reference", [True, False])
def test_bandai_root_keeps_its_rotation(bvh_dir, tmp_path, with_reference):
    # joint_Root never rotates in the data; its only child Hips carries its own translation, so
    # the positions do not determine the root's rotation (before: a median of 67 degrees)
    motion = _subsample(read_bvh(bvh_dir / BANDAI))
    pos = motion.positions()
    ref = motion if with_reference else False
    positions_to_bvh(pos, motion, tmp_path / "rt.bvh", reference=ref)
    back = read_bvh(tmp_path / "rt.bvh")
    assert np.abs(motion.channels[:, 3:6]).max() == 0.0
    assert np.abs(back.channels[:, 3:6]).max() <= 1e-6
    assert np.abs(back.positions() - pos).max() / _extent(pos) <= 1e-5
    assert translation_carriers(motion.skeleton, pos, motion if with_reference else None) == ["Hips"]


@pytest.mark.parametrize("rel", [f for f, _ in REAL_FAMILIES])
def test_round_trip_with_reference_keeps_every_rotation(bvh_dir, tmp_path, rel):
    # with the take itself as reference, rotations come back as the file has them (before: the
    # CMU hips 14.7 degrees off, through the zero-offset LHipJoint) and positions stay exact
    motion = _subsample(read_bvh(bvh_dir / rel))
    pos = motion.positions()
    positions_to_bvh(pos, motion, tmp_path / "rt.bvh")
    back = read_bvh(tmp_path / "rt.bvh")
    assert np.abs(back.positions() - pos).max() / _extent(pos) <= 1e-5
    worst = _angle_deg(_local_rotations(back), _local_rotations(motion)).max()
    assert worst < 1e-3, f"{rel}: a local rotation is {worst:.3g} degrees off the file's"
    # and on the file's own Euler branch: the channels come back as the file has them
    np.testing.assert_allclose(back.channels, motion.channels, atol=1e-4, rtol=0)


def test_single_child_keeps_the_reference_twist():
    sk = Skeleton(["root", "a", "b"], [-1, 0, 1], [[0, 0, 0], [0, 10, 0], [0, 10, 0]],
                  [ROOT6, ROT3, ROT3])
    # the reference twists "a" by 30 degrees about its bone (y) and bends it 20 degrees about z
    ref_channels = np.zeros((1, 12))
    ref_channels[0, 6:9] = [20.0, 0.0, 30.0]             # Z X Y of "a"
    ref = Motion(sk, ref_channels, 1 / 30)
    pos = ref.positions()
    # same positions: the twist comes back exactly; without the reference it is lost (0)
    np.testing.assert_allclose(positions_to_channels(pos, sk, ref)[0, 6:9], [20, 0, 30], atol=1e-9)
    free = euler_to_matrix(positions_to_channels(pos, sk)[0, 6:9], "ZXY")
    np.testing.assert_allclose(free @ [0, 10, 0], euler_to_matrix(ref_channels[0, 6:9], "ZXY") @ [0, 10, 0],
                               atol=1e-9)
    assert _angle_deg(free, euler_to_matrix(ref_channels[0, 6:9], "ZXY")) > 29
    # moved positions (b bent further): the bone points where b is, with the reference's twist kept
    bent = pos.copy()
    bent[0, 2] = bent[0, 1] + 10 * np.array([-np.sin(np.radians(60)), np.cos(np.radians(60)), 0])
    ch = positions_to_channels(np.concatenate([pos, bent]), sk, ref)   # frame 1 uses the last ref frame
    R = euler_to_matrix(ch[1, 6:9], "ZXY")
    np.testing.assert_allclose(R @ [0, 10, 0], bent[0, 2] - bent[0, 1], atol=1e-9)
    twist = euler_to_matrix(np.array([0.0, 0.0, 30.0]), "ZXY")          # 30 degrees about y
    swing = R @ twist.T
    np.testing.assert_allclose(swing @ [0, 1, 0] @ [0, 0, 1], 0.0, atol=1e-9)  # a pure swing in x-y
    np.testing.assert_allclose(ch[1, 6:9], [60, 0, 30], atol=1e-9)


def test_written_rest_is_the_reference_not_a_frame(bvh_dir):
    # 77 of Bandai's files hold a frame's position as the Hips OFFSET; the rig's rest is 0 93.92 -3
    good = read_bvh(bvh_dir / BANDAI)
    bad = read_bvh(bvh_dir / "bandai_namco_dataset1" / "dataset-1_bow_active_001.bvh")
    hips = good.skeleton.index("Hips")
    assert np.allclose(bad.skeleton.offsets[hips], [0.847027, 93.984, -452.225])
    pos = good.positions()[:50]
    ref = Motion(good.skeleton, good.channels[:50], 1 / 30)
    written = positions_to_bvh(pos, bad.skeleton, None, reference=ref)
    np.testing.assert_array_equal(written.skeleton.offsets[hips], good.skeleton.offsets[hips])
    np.testing.assert_allclose(written.positions(), pos, atol=1e-6 * _extent(pos))
    # other offsets stay the skeleton's; without a reference nothing changes
    np.testing.assert_array_equal(np.delete(written.skeleton.offsets, hips, 0),
                                  np.delete(bad.skeleton.offsets, hips, 0))
    assert positions_to_bvh(pos, bad.skeleton, None).skeleton is bad.skeleton
    # over several files the rest (the offset nearest the parent) wins, whichever file comes
    # first and however few files give it: a majority vote kept the frame's position here
    for files in ([bad, good, good], [bad, bad, good], [bad, good]):
        np.testing.assert_array_equal(consensus_skeleton([f.skeleton for f in files]).offsets[hips],
                                      good.skeleton.offsets[hips])
    assert consensus_skeleton([good.skeleton, bad.skeleton]) is good.skeleton
    assert consensus_skeleton([bad.skeleton, bad.skeleton]) is bad.skeleton      # nothing better


def test_training_skeleton_has_the_rigs_rest(bvh_dir, tmp_path):
    from motionzoo.data.sources import load_source

    files = [bvh_dir / "bandai_namco_dataset1" / f for f in
             ("dataset-1_bow_active_001.bvh", "dataset-1_walk_normal_001.bvh",
              "dataset-1_run_musical_001.bvh")]
    store = load_source([str(f) for f in files], window=10, cache_dir=False, verbose=0)
    np.testing.assert_array_equal(store.skeleton.offsets[1], [0, 93.9241, -3])


def test_generated_take_keeps_the_seeds_root_and_rest(tmp_path):
    import motionzoo
    from motionzoo.presets import preset_seed

    model = motionzoo.load("lstm3_long_small")
    seed = read_bvh(preset_seed("lstm3_long_small"))
    # the preset's card holds the rig's rest (it held a frame's position, 0.85 93.98 -452.2) ...
    np.testing.assert_array_equal(model.conventions.skeleton.offsets[1], [0, 93.9241, -3])
    # ... and a training skeleton that holds a frame's position still writes the seed's rest
    sk = model.conventions.skeleton
    offsets = sk.offsets.copy()
    offsets[1] = [0.847027, 93.984, -452.225]
    model.conventions.skeleton = Skeleton(sk.names, sk.parents, offsets, sk.channels, sk.end_sites)
    out = motionzoo.generate(model, seed, 60, include_seed=True)
    assert np.abs(out.channels[:, 3:6]).max() <= 1e-6          # joint_Root does not turn
    np.testing.assert_array_equal(out.skeleton.offsets[1], seed.skeleton.offsets[1])  # 0 93.92 -3
    tail = motionzoo.generate(model, seed, 30)                  # without the seed frames too
    assert np.abs(tail.channels[:, 3:6]).max() <= 1e-6
