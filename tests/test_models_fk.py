"""The forward-kinematics layer and the lstm3_fk entry: exact bones, skeleton in the config."""
from __future__ import annotations

import keras
import numpy as np
import pytest
import torch

from motionzoo.models import ConfigError, ForwardKinematics, build
from motionzoo.models.layers import rotation_6d_to_matrix

NAMES = ["hips", "spine", "neck", "head", "l_arm", "r_arm", "l_leg", "l_foot"]
PARENTS = [-1, 0, 1, 2, 2, 2, 0, 6]
OFFSETS = np.array([[5, 5, 5], [0, 10, 0], [0, 12, 0], [0, 6, 1], [8, 0, 0], [-8, 0, 0],
                    [4, -20, 0], [0, -18, 3]], dtype=float)
J = len(NAMES)


class StandInSkeleton:
    names, parents, offsets = NAMES, np.array(PARENTS), OFFSETS


def bone_lengths(positions):
    """(..., 3J) -> (..., J-1) distances from each non-root joint to its parent."""
    p = positions.reshape(positions.shape[:-1] + (J, 3))
    return np.linalg.norm(p[..., 1:, :] - p[..., np.array(PARENTS[1:]), :], axis=-1)


def numpy_fk(x):
    """Reference FK, one joint at a time: x (N, 6J+3) -> (N, 3J)."""
    out = np.zeros((x.shape[0], J, 3))
    rots = keras.ops.convert_to_numpy(rotation_6d_to_matrix(
        keras.ops.convert_to_tensor(x[:, :6 * J].reshape(-1, J, 6) + [1, 0, 0, 0, 1, 0])))
    glob = np.zeros_like(rots)
    for j, p in enumerate(PARENTS):
        if p < 0:
            glob[:, j], out[:, j] = rots[:, j], x[:, 6 * J:]
        else:
            glob[:, j] = glob[:, p] @ rots[:, j]
            out[:, j] = out[:, p] + glob[:, p] @ OFFSETS[j]
    return out.reshape(-1, 3 * J)


def test_6d_to_matrix_gives_rotations():
    x = np.random.default_rng(0).normal(size=(50, 6)).astype("float32")
    r = keras.ops.convert_to_numpy(rotation_6d_to_matrix(keras.ops.convert_to_tensor(x)))
    np.testing.assert_allclose(r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3), r.shape),
                               atol=1e-5)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-5)
    # first column is the normalised first 3-vector (Zhou et al.'s Gram-Schmidt)
    np.testing.assert_allclose(r[:, :, 0], x[:, :3] / np.linalg.norm(x[:, :3], axis=1,
                                                                    keepdims=True), atol=1e-5)


def test_fk_rest_pose_and_reference():
    fk = ForwardKinematics(NAMES, PARENTS, OFFSETS)
    rest = keras.ops.convert_to_numpy(fk(keras.ops.zeros((1, 6 * J + 3))))[0].reshape(J, 3)
    expected = np.zeros((J, 3))
    for j, p in enumerate(PARENTS):
        if p >= 0:
            expected[j] = expected[p] + OFFSETS[j]  # root at the root input (0), offset unused
    np.testing.assert_allclose(rest, expected, atol=1e-5)
    x = np.random.default_rng(1).normal(size=(6, 6 * J + 3)).astype("float32")
    np.testing.assert_allclose(keras.ops.convert_to_numpy(fk(x)), numpy_fk(x), atol=1e-4)


def test_fk_bone_lengths_are_exact_for_any_input_and_leading_shape():
    fk = ForwardKinematics(NAMES, PARENTS, OFFSETS)
    x = np.random.default_rng(2).normal(0, 3, size=(4, 5, 6 * J + 3)).astype("float32")
    out = keras.ops.convert_to_numpy(fk(x))
    assert out.shape == (4, 5, 3 * J)
    np.testing.assert_allclose(bone_lengths(out),
                               np.broadcast_to(np.linalg.norm(OFFSETS[1:], axis=1), (4, 5, J - 1)),
                               rtol=1e-5)


def test_fk_is_differentiable_with_finite_gradients():
    fk = ForwardKinematics(NAMES, PARENTS, OFFSETS)
    x = torch.zeros((3, 6 * J + 3), requires_grad=True)  # zeros: the rest pose, a hard case
    fk(x).square().sum().backward()
    assert torch.isfinite(x.grad).all() and x.grad.abs().sum() > 0


def test_fk_rejects_bad_skeletons():
    with pytest.raises(ValueError, match="exactly one root"):
        ForwardKinematics(["a", "b"], [-1, -1], np.zeros((2, 3)))
    with pytest.raises(ValueError, match="parents must precede children"):
        ForwardKinematics(["a", "b"], [1, -1], np.zeros((2, 3)))
    with pytest.raises(ValueError, match="one entry per joint"):
        ForwardKinematics(["a", "b"], [-1, 0], np.zeros((3, 3)))
    fk = ForwardKinematics(["a", "b"], [-1, 0], np.zeros((2, 3)))
    with pytest.raises(ValueError, match="15 input features, got 12"):
        fk.build((None, 12))


def test_lstm3_fk_keeps_bones_exact_and_the_skeleton_survives_saving(tmp_path):
    model = build("lstm3_fk", skeleton=StandInSkeleton(), units=8)
    assert model.input_dim == 3 * J
    x = np.random.default_rng(3).normal(size=(2, 6, 3 * J)).astype("float32")
    y = keras.ops.convert_to_numpy(model(x))
    np.testing.assert_allclose(bone_lengths(y), np.broadcast_to(
        np.linalg.norm(OFFSETS[1:], axis=1), (2, J - 1)), rtol=1e-5)
    model.save(tmp_path / "fk.keras")
    loaded = keras.saving.load_model(tmp_path / "fk.keras")
    fk = loaded.head_layers[-1]
    assert isinstance(fk, ForwardKinematics)
    assert fk.names == NAMES and fk.parents == PARENTS
    np.testing.assert_array_equal(np.asarray(fk.offsets), OFFSETS)
    np.testing.assert_array_equal(keras.ops.convert_to_numpy(loaded(x)), y)


def test_lstm3_fk_outputs_in_the_normalisers_units():
    from motionzoo.data import Normalizer

    rng = np.random.default_rng(4)
    data = rng.normal(3.0, 2.0, size=(500, 3 * J))
    normalizer = Normalizer().fit(data)

    class StandInDataset:
        skeleton = StandInSkeleton()
        n_features = 3 * J

    StandInDataset.normalizer = normalizer
    model = build("lstm3_fk", dataset=StandInDataset(), units=8)
    x = rng.normal(size=(3, 5, 3 * J)).astype("float32")
    raw = normalizer.inverse_transform(keras.ops.convert_to_numpy(model(x)).astype("float64"))
    np.testing.assert_allclose(bone_lengths(raw), np.broadcast_to(
        np.linalg.norm(OFFSETS[1:], axis=1), (3, J - 1)), rtol=1e-4)


def test_lstm3_fk_needs_a_matching_skeleton():
    with pytest.raises(ConfigError, match="needs the skeleton"):
        build("lstm3_fk", input_dim=3 * J, units=4)
    with pytest.raises(ConfigError, match="does not match the skeleton's 8 joints"):
        build("lstm3_fk", input_dim=12, skeleton=StandInSkeleton(), units=4)


def test_lstm3_fk_on_real_cmu_data_matches_the_skeletons_bones(bvh_dir, tmp_path):
    """Real Skeleton + MotionSequence: offsets and data are in the same units and layout."""
    from motionzoo.data import MotionSequence

    files = sorted((bvh_dir / "cmu_bvh11").glob("*.bvh"))
    assert files, f"no CMU files under {bvh_dir / 'cmu_bvh11'}"
    ds = MotionSequence(str(files[0]), window=20, step=200, batch_size=4, cache_dir=False,
                        shuffle=False)
    keras.utils.set_random_seed(5)
    model = build("lstm3_fk", dataset=ds, units=8)
    assert model.input_dim == ds.n_features == 3 * ds.skeleton.n_joints
    X, y = ds[0]
    history = model.fit(X, y, epochs=2, verbose=0)
    assert np.isfinite(history.history["loss"]).all()
    pred = keras.ops.convert_to_numpy(model(X)).astype("float64")
    raw = ds.normalizer.inverse_transform(pred).reshape(len(X), -1, 3)
    parents = np.asarray(ds.skeleton.parents)
    bones = np.linalg.norm(raw[:, 1:] - raw[:, parents[1:]], axis=-1)
    np.testing.assert_allclose(bones, np.broadcast_to(ds.skeleton.bone_lengths()[1:], bones.shape),
                               atol=1e-3)
    model.save(tmp_path / "fk_cmu.keras")
    loaded = keras.saving.load_model(tmp_path / "fk_cmu.keras")
    assert loaded.head_layers[-1].names == list(ds.skeleton.names)
    np.testing.assert_array_equal(keras.ops.convert_to_numpy(loaded(X)), pred.astype("float32"))
