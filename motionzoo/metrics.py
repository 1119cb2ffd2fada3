"""Motion-quality metrics of Khan et al. (2017): IJV, MID and motion energy.

All three are plain numpy and vectorised over samples, frames and joints.
Positions may come in any of the layouts the package uses:

- ``(F, J, 3)`` or ``(N, F, J, 3)``: joint positions;
- ``(F, 3J)`` or ``(N, F, 3J)``: frames as joint-major vectors
  (x_hips, y_hips, z_hips, x_spine, ...), the layout models read and write.

A 3-D array is ambiguous between ``(F, J, 3)`` and ``(N, F, 3J)``. :func:`ijv`
resolves it with ``len(parents)``; :func:`mid` and :func:`energy` read a
trailing axis of size 3 as ``(F, J, 3)`` unless ``n_joints`` says otherwise.

Definitions (paper Eqs. 2-4), for one sample of ``n`` frames, ``m = 3J``
degrees of freedom, positions ``s``, reference positions ``v``, parents ``p``:

    IJV(frame) = 1/K * sum_i | ||s_i - s_p(i)|| - ||v_i - v_p(i)|| |   (K joints with a parent)
    E(F)       = 1/(m*n) * sum_i sum_{j>=2} (F_ij - F_i,j-1)^2
    MID(F)     = 1/n * sum_{j>=2} || f_j - f_{j-1} ||_2

Units: ``scale`` multiplies lengths (e.g. centimetres per skeleton unit), so
IJV and MID come out in ``scale`` units (cm) and energy in ``scale**2`` units
(cm^2). With the default ``scale=1.0`` everything is in the data's own units;
the paper prints energy without a unit.

Example:
    >>> import numpy as np
    >>> from motionzoo.metrics import ijv, mid, energy
    >>> parents = np.array([-1, 0])
    >>> pos = np.array([[[0., 0, 0], [1, 0, 0]], [[0., 0, 0], [2, 0, 0]]])   # (F=2, J=2, 3)
    >>> ijv(pos, parents).tolist()          # bone of length 1, then 2 (reference: frame 0)
    [0.0, 1.0]
    >>> float(mid(pos))                     # one step of length 1 over n=2 frames
    0.5
    >>> float(energy(pos))                  # 1^2 / (m=6 * n=2)
    0.08333333333333333
"""
from __future__ import annotations

import numpy as np

__all__ = ["ijv", "mid", "energy", "bone_joints", "bone_lengths"]


def _parents_array(parents) -> np.ndarray:
    parents = np.asarray(parents)
    if parents.ndim != 1 or parents.size == 0 or not np.issubdtype(parents.dtype, np.integer):
        raise ValueError(
            f"parents: expected a non-empty 1-D integer array (-1 for a root), found "
            f"shape {parents.shape} dtype {parents.dtype}")
    n = parents.size
    bad = (parents < -1) | (parents >= n) | (parents == np.arange(n))
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"parents[{j}]: expected -1 or a joint index in [0, {n}) other than {j}, "
            f"found {int(parents[j])}")
    return parents.astype(np.intp)


def bone_joints(parents) -> np.ndarray:
    """Indices of the joints that have a parent: the K joints IJV averages over.

    ``ijv(..., per_joint=True)`` returns one column per entry of this array, so
    ``[joint_names[i] for i in bone_joints(parents)]`` labels its last axis.

    Args:
        parents: (J,) parent index per joint, -1 for a root.

    Returns:
        (K,) int array, increasing.

    Example:
        >>> bone_joints([-1, 0, 1, 0]).tolist()
        [1, 2, 3]
    """
    return np.flatnonzero(_parents_array(parents) >= 0)


def _as_joints(positions, n_joints: int, name: str = "positions") -> np.ndarray:
    """(…, F, J, 3) view of positions given in any supported layout (J known)."""
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim in (3, 4) and x.shape[-2:] == (n_joints, 3):
        return x
    if x.ndim in (2, 3) and x.shape[-1] == 3 * n_joints:
        return x.reshape(x.shape[:-1] + (n_joints, 3))
    raise ValueError(
        f"{name}: expected (F, {n_joints}, 3), (N, F, {n_joints}, 3), (F, {3 * n_joints}) or "
        f"(N, F, {3 * n_joints}) for {n_joints} joints, found shape {x.shape}")


def _as_frames(frames, n_joints: int | None, name: str = "frames") -> np.ndarray:
    """(…, F, 3J) view of frames given in any supported layout."""
    x = np.asarray(frames, dtype=np.float64)
    if n_joints is not None:
        x = _as_joints(x, n_joints, name)
        return x.reshape(x.shape[:-2] + (3 * n_joints,))
    if x.ndim == 4 and x.shape[-1] == 3:
        return x.reshape(x.shape[:2] + (-1,))
    if x.ndim == 3 and x.shape[-1] == 3:      # (F, J, 3); pass n_joints for (N, F, 3) with J=1
        return x.reshape(x.shape[0], -1)
    if x.ndim in (2, 3):
        return x
    raise ValueError(
        f"{name}: expected (F, 3J), (N, F, 3J), (F, J, 3) or (N, F, J, 3), found shape {x.shape}")


def bone_lengths(positions, parents) -> np.ndarray:
    """Length of every bone (joint to parent) in each frame.

    Args:
        positions: (…, J, 3) or (…, 3J) positions; any leading axes.
        parents: (J,) parent index per joint, -1 for a root.

    Returns:
        (…, K) lengths, one per joint in :func:`bone_joints` order.

    Example:
        >>> bone_lengths([[0., 0, 0], [3, 4, 0]], [-1, 0]).tolist()
        [5.0]
    """
    parents = _parents_array(parents)
    x = np.asarray(positions, dtype=np.float64)
    J = parents.size
    if x.shape[-2:] != (J, 3):
        if x.shape[-1] != 3 * J:
            raise ValueError(
                f"positions: expected (..., {J}, 3) or (..., {3 * J}) for {J} joints, found shape {x.shape}")
        x = x.reshape(x.shape[:-1] + (J, 3))
    child = np.flatnonzero(parents >= 0)
    return np.linalg.norm(x[..., child, :] - x[..., parents[child], :], axis=-1)


def ijv(positions, parents, reference=None, *, reference_lengths=None, per_joint: bool = False,
        scale: float = 1.0) -> np.ndarray:
    """Inter-Joint Variation: how far bone lengths drift from a reference pose.

    For each frame, the absolute difference between every bone's length and the
    same bone in the reference, averaged over the K joints that have a parent
    (roots have no bone and are excluded; K = ``len(bone_joints(parents))``).

    Args:
        positions: (F, J, 3), (N, F, J, 3), (F, 3J) or (N, F, 3J).
        parents: (J,) parent index per joint, -1 for a root; fixes J.
        reference: positions of a reference pose, (J, 3) / (3J,) for all samples
            or (N, J, 3) / (N, 3J) per sample. Only its bone lengths matter.
            Default: the first frame of each sample (the paper's choice).
        reference_lengths: bone lengths instead of a pose: (J,) per joint as
            ``Skeleton.bone_lengths()`` gives them (root entries ignored), or (K,)
            in :func:`bone_joints` order; or (N, J) / (N, K) per sample. Same units as
            ``positions``. Give ``reference`` or this, not both.
        per_joint: return each bone's error instead of the mean over bones.
        scale: multiplies lengths, e.g. centimetres per unit of ``positions``.

    Returns:
        (F,) or (N, F) per-frame IJV; with ``per_joint=True``, (F, K) or (N, F, K),
        columns in :func:`bone_joints` order (the mean over the last axis is the
        per-frame IJV). In units of ``positions`` times ``scale``.

    Example:
        >>> import numpy as np
        >>> pos = np.zeros((1, 3, 3)); pos[0, 1] = [1, 0, 0]; pos[0, 2] = [1, 3, 0]
        >>> ijv(pos, [-1, 0, 1], reference_lengths=[0, 1, 2]).tolist()   # |1-1|, |3-2|
        [0.5]
        >>> ijv(pos, [-1, 0, 1], reference_lengths=[1, 2], per_joint=True).tolist()
        [[0.0, 1.0]]
    """
    parents = _parents_array(parents)
    J = parents.size
    x = _as_joints(positions, J)
    child = np.flatnonzero(parents >= 0)
    K = child.size
    if K == 0:
        raise ValueError(f"parents: expected at least one joint with a parent, found only roots {parents.tolist()}")
    batched = x.ndim == 4
    lengths = bone_lengths(x, parents)                         # (..., F, K)

    if reference is not None and reference_lengths is not None:
        raise ValueError("ijv: give reference or reference_lengths, not both")
    if reference_lengths is not None:
        ref = np.asarray(reference_lengths, dtype=np.float64)
        if ref.shape[-1] == J:
            ref = ref[..., child]
        elif ref.shape[-1] != K:
            raise ValueError(
                f"reference_lengths: expected last axis {J} (per joint) or {K} (per bone), found shape {ref.shape}")
    elif reference is not None:
        r = np.asarray(reference, dtype=np.float64)
        if r.shape[-2:] != (J, 3):
            if r.shape[-1] != 3 * J:
                raise ValueError(
                    f"reference: expected ({J}, 3), ({3 * J},), (N, {J}, 3) or (N, {3 * J}), found shape {r.shape}")
            r = r.reshape(r.shape[:-1] + (J, 3))
        ref = bone_lengths(r, parents)
    else:
        ref = lengths[..., 0, :]                               # each sample's first frame
    if ref.ndim == 2:
        n = x.shape[0] if batched else None
        if not batched or ref.shape[0] != n:
            raise ValueError(
                f"reference: per-sample reference of {ref.shape[0]} samples needs positions of "
                f"{ref.shape[0]} samples (N, F, ...), found positions of shape {np.shape(positions)}")
        ref = ref[:, None, :]
    elif ref.ndim != 1:
        raise ValueError(f"reference: expected one pose or one pose per sample, found bone lengths {ref.shape}")

    err = np.abs(lengths - ref) * scale
    return err if per_joint else err.mean(axis=-1)


def _frame_steps(frames, n_joints):
    x = _as_frames(frames, n_joints)
    if x.shape[-2] < 1:
        raise ValueError(f"frames: expected at least one frame, found shape {np.shape(frames)}")
    return x, np.diff(x, axis=-2)


def energy(frames, *, scale: float = 1.0, n_joints: int | None = None):
    """Motion energy of each sample (paper Eq. 3): mean squared frame-to-frame change.

    ``E = 1/(m*n) * sum_i sum_{j>=2} (F_ij - F_i,j-1)^2`` with m = 3J degrees of
    freedom and n the number of frames (the paper divides by n, not n - 1).

    Args:
        frames: (F, 3J), (N, F, 3J), (F, J, 3) or (N, F, J, 3).
        scale: multiplies positions before squaring, so the result is in
            ``scale**2`` units (cm^2 for centimetres per unit).
        n_joints: J, only needed to read a 3-D array with a trailing axis of
            3 as (N, F, 3) frames of one joint rather than (F, J, 3).

    Returns:
        A float for one sample, (N,) for N samples.

    Example:
        >>> float(energy([[0.0, 0.0], [1.0, 2.0]]))    # (1 + 4) / (m=2 * n=2)
        1.25
    """
    x, d = _frame_steps(frames, n_joints)
    m, n = x.shape[-1], x.shape[-2]
    e = (d * d).sum(axis=(-2, -1)) * (scale * scale) / (m * n)
    return float(e) if e.ndim == 0 else e


def mid(frames, *, scale: float = 1.0, n_joints: int | None = None):
    """Mean Inter-frame Distance of each sample (paper Eq. 4).

    ``MID = 1/n * sum_{j>=2} ||f_j - f_{j-1}||_2`` with f_j frame j as a 3J
    vector and n the number of frames.

    Args:
        frames: (F, 3J), (N, F, 3J), (F, J, 3) or (N, F, J, 3).
        scale: multiplies positions, so the result is in ``scale`` units (cm).
        n_joints: as in :func:`energy`.

    Returns:
        A float for one sample, (N,) for N samples.

    Example:
        >>> float(mid([[0.0, 0.0], [3.0, 4.0]]))        # 5 / n=2
        2.5
    """
    x, d = _frame_steps(frames, n_joints)
    v = np.linalg.norm(d, axis=-1).sum(axis=-1) * scale / x.shape[-2]
    return float(v) if v.ndim == 0 else v
