"""IJV / MID / energy against hand-computed values, in every layout, and on real mocap."""
from __future__ import annotations

import numpy as np
import pytest

from motionzoo.metrics import bone_joints, bone_lengths, energy, ijv, mid

# A 3-joint chain root -> a -> b over 3 frames. Bones: a-root, b-a.
PARENTS = np.array([-1, 0, 1])
POS = np.array([
    [[0, 0, 0], [1, 0, 0], [1, 2, 0]],     # lengths 1, 2   (the reference frame)
    [[0, 0, 0], [0, 3, 0], [0, 3, 2]],     # lengths 3, 2   -> errors 2, 0
    [[1, 1, 1], [1, 1, 2], [1, 1, 6]],     # lengths 1, 4   -> errors 0, 2
], dtype=float)


def test_ijv_hand_computed_default_reference_is_first_frame():
    np.testing.assert_allclose(ijv(POS, PARENTS), [0.0, 1.0, 1.0])
    np.testing.assert_allclose(ijv(POS, PARENTS, per_joint=True), [[0, 0], [2, 0], [0, 2]])
    np.testing.assert_allclose(ijv(POS, PARENTS, scale=2.54), [0.0, 2.54, 2.54])


def test_ijv_explicit_reference_pose_and_lengths():
    ref = np.array([[5, 5, 5], [5, 5, 8], [5, 5, 9]], float)   # lengths 3, 1
    expected = [(2 + 1) / 2, (0 + 1) / 2, (2 + 3) / 2]
    np.testing.assert_allclose(ijv(POS, PARENTS, ref), expected)
    np.testing.assert_allclose(ijv(POS, PARENTS, ref.reshape(-1)), expected)
    # per-joint lengths as Skeleton.bone_lengths() gives them (root entry ignored) or per bone
    np.testing.assert_allclose(ijv(POS, PARENTS, reference_lengths=[99.0, 3, 1]), expected)
    np.testing.assert_allclose(ijv(POS, PARENTS, reference_lengths=[3.0, 1]), expected)


def test_ijv_layouts_and_per_sample_reference():
    batch = np.stack([POS, POS * 2])                            # sample 2: everything doubled
    flat = batch.reshape(2, 3, 9)
    expected = np.array([[0, 1, 1], [0, 2, 2]], float)          # own first frame as reference
    for arr in (batch, flat):
        np.testing.assert_allclose(ijv(arr, PARENTS), expected)
    np.testing.assert_allclose(ijv(POS.reshape(3, 9), PARENTS), [0, 1, 1])
    # one shared reference (lengths 1, 2) for both: sample 2 has lengths (2,4), (6,4), (2,8)
    np.testing.assert_allclose(ijv(batch, PARENTS, POS[0])[1], [1.5, 3.5, 3.5])
    # per-sample references
    refs = np.stack([POS[0], POS[0] * 2])
    np.testing.assert_allclose(ijv(flat, PARENTS, refs.reshape(2, 9)), expected)
    assert ijv(batch, PARENTS, per_joint=True).shape == (2, 3, 2)


def test_ijv_excludes_every_root_and_branches():
    # two roots (0, 3); joint 2 branches from 0 like 1 does
    parents = [-1, 0, 0, -1, 3]
    assert bone_joints(parents).tolist() == [1, 2, 4]
    pos = np.zeros((2, 5, 3))
    pos[:, 1] = [1, 0, 0]
    pos[:, 2] = [0, 1, 0]
    pos[:, 4] = [0, 0, 1]
    pos[1, 4] = [0, 0, 4]          # bone 4 grows by 3 in frame 1
    pos[1, 3] = [0, 0, 0.5]        # moving a root alone changes bone 4 only: |3.5 - 1|
    np.testing.assert_allclose(ijv(pos, parents), [0.0, 2.5 / 3])
    np.testing.assert_allclose(bone_lengths(pos[1], parents), [1, 1, 3.5])


def test_ijv_errors_name_the_problem():
    with pytest.raises(ValueError, match=r"positions: expected .*3 joints, found shape \(3, 4\)"):
        ijv(np.zeros((3, 4)), PARENTS)
    with pytest.raises(ValueError, match=r"parents\[1\]"):
        ijv(POS, [-1, 5, 1])
    with pytest.raises(ValueError, match="only roots"):
        ijv(np.zeros((2, 1, 3)), [-1])
    with pytest.raises(ValueError, match="not both"):
        ijv(POS, PARENTS, POS[0], reference_lengths=[1, 2])
    with pytest.raises(ValueError, match="per-sample reference of 2 samples"):
        ijv(POS, PARENTS, np.stack([POS[0], POS[0]]))
    with pytest.raises(ValueError, match="reference_lengths: expected last axis 3"):
        ijv(POS, PARENTS, reference_lengths=[1, 2, 3, 4])


# Frames for energy / MID: 2 dofs, 3 frames; steps (3, 4) and (0, -1)
FRAMES = np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 3.0]])


def test_energy_hand_computed_divides_by_m_times_n():
    # sum of squared steps = 9 + 16 + 0 + 1 = 26; m = 2 dofs, n = 3 frames (not n - 1)
    assert energy(FRAMES) == pytest.approx(26 / 6)
    assert energy(FRAMES, scale=10.0) == pytest.approx(2600 / 6)
    still = np.repeat(FRAMES[:1], 3, axis=0)
    np.testing.assert_allclose(energy(np.stack([FRAMES, 2 * FRAMES, still])), [26 / 6, 104 / 6, 0.0])
    assert energy(FRAMES[:1]) == 0.0 and mid(FRAMES[:1]) == 0.0          # one frame: no steps


def test_mid_hand_computed():
    # step norms 5 and 1 over n = 3 frames
    assert mid(FRAMES) == pytest.approx(2.0)
    assert mid(FRAMES, scale=2.54) == pytest.approx(2 * 2.54)
    np.testing.assert_allclose(mid(np.stack([FRAMES, -3 * FRAMES])), [2.0, 6.0])


def test_energy_and_mid_layouts_agree():
    rng = np.random.default_rng(0)
    pos = rng.normal(size=(4, 7, 5, 3))                        # N, F, J, 3
    flat = pos.reshape(4, 7, 15)
    e, m = energy(flat), mid(flat)
    assert e.shape == m.shape == (4,)
    np.testing.assert_allclose(energy(pos), e)
    np.testing.assert_allclose(mid(pos), m)
    assert energy(pos[2]) == pytest.approx(e[2])               # (F, J, 3)
    assert mid(flat[2]) == pytest.approx(m[2])                 # (F, 3J)
    # the ambiguous one-joint case: (N, F, 3) when n_joints says so, else (F, J, 3)
    one = rng.normal(size=(2, 6, 3))
    np.testing.assert_allclose(energy(one, n_joints=1), [energy(one[0]), energy(one[1])])
    assert np.ndim(energy(one)) == 0
    # brute force against the formula with Python sums
    x = flat[1]
    brute = sum((x[j, i] - x[j - 1, i]) ** 2 for i in range(15) for j in range(1, 7)) / (15 * 7)
    assert e[1] == pytest.approx(brute)


def test_energy_mid_reject_bad_shapes():
    with pytest.raises(ValueError, match="frames: expected"):
        energy(np.zeros(5))
    with pytest.raises(ValueError, match=r"frames: expected .*4 joints"):
        mid(np.zeros((3, 5)), n_joints=4)


def test_real_mocap_has_ijv_near_zero(bvh_files):
    import motionzoo.bvh as bvh

    if not hasattr(bvh, "read_bvh"):
        pytest.skip("motionzoo.bvh.read_bvh (issue #2) has not landed yet")
    checked = 0
    for path in bvh_files:
        motion = bvh.read_bvh(path)
        skel = motion.skeleton
        # per-joint translation channels (Bandai-Namco) change bone lengths legitimately
        if any(any(c.endswith("position") for c in ch) for ch in skel.channels[1:]):
            continue
        pos = motion.positions()[:300]
        extent = np.ptp(pos.reshape(-1, 3), axis=0).max()
        value = ijv(pos, skel.parents)
        assert value.shape == (len(pos),)
        assert value.max() < 1e-6 * extent, path.name
        checked += 1
    assert checked >= 5
