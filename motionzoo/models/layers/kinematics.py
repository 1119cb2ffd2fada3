"""Differentiable forward kinematics: 6D joint rotations + root translation -> joint positions.

Used by the ``lstm3_fk`` zoo entry. The network predicts, for each joint, a rotation in the
continuous 6D representation of Zhou et al. (2019, "On the Continuity of Rotation
Representations in Neural Networks") and the root's position; this layer turns them into
joint positions with the skeleton's fixed bone offsets, so every bone has exactly the
skeleton's length (IJV is zero by construction, up to float precision).

Written with ``keras.ops`` only, so it runs (and differentiates) on the torch backend, on CPU
or GPU. The loop is over the skeleton's depth levels (about 10-20), never over frames or
joints one by one.
"""
from __future__ import annotations

from typing import Any, Sequence

import keras
import numpy as np
from keras import ops

# 6D representation of the identity rotation: the first two columns of I.
_IDENTITY_6D = np.array([1.0, 0.0, 0.0, 0.0, 1.0, 0.0], dtype="float32")


def rotation_6d_to_matrix(x, epsilon: float = 1e-8):
    """Map 6D rotation vectors to rotation matrices by Gram-Schmidt (Zhou et al. 2019).

    The 6 values are the first two columns ``a1, a2`` of the matrix; the result's columns are
    ``b1 = a1/|a1|``, ``b2 = normalise(a2 - (b1.a2) b1)``, ``b3 = b1 x b2``.

    Args:
        x: tensor of shape (..., 6).
        epsilon: added under the square roots so zero vectors give finite gradients.

    Returns:
        Tensor of shape (..., 3, 3) whose columns are ``b1, b2, b3``.

    Example:
        >>> import numpy as np
        >>> m = rotation_6d_to_matrix(keras.ops.convert_to_tensor([[2.0, 0, 0, 0, 3.0, 0]]))
        >>> np.allclose(keras.ops.convert_to_numpy(m)[0], np.eye(3))
        True
    """
    a1, a2 = x[..., 0:3], x[..., 3:6]
    b1 = a1 / ops.sqrt(ops.sum(a1 * a1, axis=-1, keepdims=True) + epsilon)
    b2 = a2 - ops.sum(b1 * a2, axis=-1, keepdims=True) * b1
    b2 = b2 / ops.sqrt(ops.sum(b2 * b2, axis=-1, keepdims=True) + epsilon)
    b3 = ops.cross(b1, b2)
    return ops.stack([b1, b2, b3], axis=-1)


def _as_list(values, name: str) -> list:
    if hasattr(values, "tolist"):
        values = values.tolist()
    try:
        return list(values)
    except TypeError as error:
        raise ValueError(
            f"ForwardKinematics: `{name}` must be a sequence, got {values!r}") from error


@keras.saving.register_keras_serializable(package="motionzoo")
class ForwardKinematics(keras.layers.Layer):
    """Joint positions from per-joint 6D rotations and the root position.

    Input: (..., 6 * J + 3) = J local rotations in 6D (joint order of ``names``, each added to the
    identity, so a zero input is the skeleton's rest pose) followed by the root position.
    Output: (..., 3 * J) joint-major positions ``x_0, y_0, z_0, x_1, ...``, the layout of the data.

    The root's position is the root input itself (the BVH position channels replace the root
    offset); every other joint sits at ``parent_position + parent_global_rotation @ offset``.

    When the data are normalised, ``output_scale`` / ``output_shift`` (per feature, length 3J)
    map raw positions into normalised units, ``out = raw * scale + shift``; the root input is then
    read in normalised units too, so the network never has to emit raw coordinates.

    Args:
        names: joint names, file order (length J).
        parents: parent index per joint, -1 for the single root; parents precede children.
        offsets: (J, 3) bone offsets in the data's units (the root's is unused).
        output_scale: optional per-feature scale (3J,), default 1.
        output_shift: optional per-feature shift (3J,), default 0.

    Example:
        >>> fk = ForwardKinematics(["hips", "spine"], [-1, 0], [[0, 0, 0], [0, 10.0, 0]])
        >>> keras.ops.convert_to_numpy(fk(keras.ops.zeros((1, 15))))[0].tolist()
        [0.0, 0.0, 0.0, 0.0, 10.0, 0.0]
    """

    def __init__(
        self,
        names: Sequence[str],
        parents: Sequence[int],
        offsets: Sequence[Sequence[float]],
        output_scale: Sequence[float] | None = None,
        output_shift: Sequence[float] | None = None,
        **kwargs,
    ):
        super().__init__(**kwargs)
        self.names = [str(n) for n in _as_list(names, "names")]
        self.parents = [int(p) for p in _as_list(parents, "parents")]
        self.offsets = np.asarray(offsets, dtype="float64").reshape(-1, 3).tolist()
        n = len(self.names)
        if len(self.parents) != n or len(self.offsets) != n:
            raise ValueError(
                f"ForwardKinematics: names, parents and offsets must have one entry per joint; "
                f"got {n} names, {len(self.parents)} parents, {len(self.offsets)} offsets")
        roots = [j for j, p in enumerate(self.parents) if p < 0]
        if len(roots) != 1:
            raise ValueError(f"ForwardKinematics: expected exactly one root (parent -1), "
                             f"found {len(roots)} at joints {roots}")
        for j, p in enumerate(self.parents):
            if p >= j:
                raise ValueError(f"ForwardKinematics: parents must precede children; joint {j} "
                                 f"({self.names[j]!r}) has parent {p}")
        self.root = roots[0]
        self.output_scale = None if output_scale is None else [float(v) for v in output_scale]
        self.output_shift = None if output_shift is None else [float(v) for v in output_shift]
        for field, value in (("output_scale", self.output_scale),
                             ("output_shift", self.output_shift)):
            if value is not None and len(value) != 3 * n:
                raise ValueError(f"ForwardKinematics: `{field}` must have 3 * J = {3 * n} values, "
                                 f"got {len(value)}")
        self._plan()

    @property
    def n_joints(self) -> int:
        return len(self.names)

    def _plan(self) -> None:
        """Group joints by depth so each level is one batched matmul."""
        parents = np.asarray(self.parents)
        depth = np.zeros(len(parents), dtype=int)
        for j in range(1, len(parents)):  # parents precede children; J is small
            depth[j] = depth[parents[j]] + 1 if parents[j] >= 0 else 0
        self._levels = []  # (joint indices, parent position in previous level's list)
        position_in_level = np.zeros(len(parents), dtype=int)
        for d in range(int(depth.max()) + 1):
            joints = np.flatnonzero(depth == d)
            position_in_level[joints] = np.arange(len(joints))
            parent_pos = position_in_level[parents[joints]] if d > 0 else None
            self._levels.append((joints, parent_pos))
        order = np.concatenate([joints for joints, _ in self._levels])
        self._inverse_order = np.argsort(order)

    def build(self, input_shape):
        n = self.n_joints
        if input_shape[-1] is not None and input_shape[-1] != 6 * n + 3:
            raise ValueError(f"ForwardKinematics for {n} joints expects 6 * J + 3 = {6 * n + 3} "
                             f"input features, got {input_shape[-1]}")
        # Constants, not weights: fixed by the skeleton and the normaliser.
        self._offsets = ops.convert_to_tensor(np.asarray(self.offsets, dtype="float32"))
        scale = np.ones(3 * n, "float32") if self.output_scale is None else np.asarray(
            self.output_scale, "float32")
        shift = np.zeros(3 * n, "float32") if self.output_shift is None else np.asarray(
            self.output_shift, "float32")
        root_scale = scale[3 * self.root: 3 * self.root + 3]
        self._scale = ops.convert_to_tensor(scale)
        self._shift = ops.convert_to_tensor(shift)
        self._root_scale = ops.convert_to_tensor(np.where(root_scale == 0, 1.0, root_scale))
        self._root_shift = ops.convert_to_tensor(shift[3 * self.root: 3 * self.root + 3])
        self._identity = ops.convert_to_tensor(_IDENTITY_6D)
        self._level_tensors = [
            (ops.convert_to_tensor(joints.astype("int32")),
             None if parent_pos is None else ops.convert_to_tensor(parent_pos.astype("int32")))
            for joints, parent_pos in self._levels]
        self._inverse_tensor = ops.convert_to_tensor(self._inverse_order.astype("int32"))

    def call(self, inputs):
        n = self.n_joints
        lead = ops.shape(inputs)[:-1]
        x = ops.reshape(inputs, (-1, 6 * n + 3))
        local = rotation_6d_to_matrix(ops.reshape(x[:, : 6 * n], (-1, n, 6)) + self._identity)
        root = (x[:, 6 * n:] - self._root_shift) / self._root_scale  # normalised -> raw units
        level_rot, level_pos = [], []
        for d, (joints, parent_pos) in enumerate(self._level_tensors):
            rot = ops.take(local, joints, axis=1)  # (N, n_d, 3, 3)
            if parent_pos is None:
                level_rot.append(rot)
                level_pos.append(ops.expand_dims(root, 1))
                continue
            parent_rot = ops.take(level_rot[d - 1], parent_pos, axis=1)
            parent_xyz = ops.take(level_pos[d - 1], parent_pos, axis=1)
            offsets = ops.take(self._offsets, joints, axis=0)  # (n_d, 3)
            level_pos.append(parent_xyz + ops.einsum("nkij,kj->nki", parent_rot, offsets))
            level_rot.append(ops.matmul(parent_rot, rot))
        positions = ops.take(ops.concatenate(level_pos, axis=1), self._inverse_tensor, axis=1)
        out = ops.reshape(positions, (-1, 3 * n)) * self._scale + self._shift
        return ops.reshape(out, tuple(lead) + (3 * n,))

    def compute_output_shape(self, input_shape):
        return tuple(input_shape[:-1]) + (3 * self.n_joints,)

    def get_config(self) -> dict[str, Any]:
        config = super().get_config()
        config.update(names=self.names, parents=self.parents, offsets=self.offsets,
                      output_scale=self.output_scale, output_shift=self.output_shift)
        return config
