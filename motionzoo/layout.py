"""The frame layout every module shares: ``3 * J`` joint-major values per frame.

A frame is ``(x_hips, y_hips, z_hips, x_spine, ...)``: Keras sees ``(..., 3J)`` features, the
metrics, plots and kinematics see ``(..., J, 3)`` joint positions. These two functions are
the only conversion between them; both return views where NumPy (or torch) can, and keep the
leading axes, including a zero-length frame axis (no ``-1`` in the shapes).

Example:
    >>> import numpy as np
    >>> frames = np.arange(12.0).reshape(2, 6)        # 2 frames of 2 joints
    >>> to_joints(frames)[1, 0].tolist()              # frame 1, joint 0
    [6.0, 7.0, 8.0]
    >>> to_features(to_joints(frames)).shape
    (2, 6)
"""
from __future__ import annotations

from typing import Any

__all__ = ["check_parents", "to_features", "to_joints"]


def to_joints(frames: Any, n_joints: int | None = None, *, name: str = "frames") -> Any:
    """``(..., 3J)`` features -> ``(..., J, 3)`` joint positions (a view where possible).

    Args:
        frames: a NumPy array or torch tensor whose last axis holds 3J values.
        n_joints: the expected J; None takes ``last axis // 3``.
        name: what the error calls ``frames``.

    Raises:
        ValueError: the last axis is not a multiple of 3, or not 3 * ``n_joints``.

    Example:
        >>> import numpy as np
        >>> to_joints(np.zeros((0, 9))).shape
        (0, 3, 3)
    """
    shape = tuple(frames.shape)
    width = shape[-1] if shape else 0
    joints = width // 3 if n_joints is None else int(n_joints)
    if not shape or width != 3 * joints or (n_joints is None and width % 3):
        want = f"3 * {n_joints} = {3 * joints}" if n_joints is not None else "a multiple of 3"
        raise ValueError(f"{name}: expected (..., 3J) joint-major values per frame, the last axis "
                         f"{want}, found shape {shape}")
    return frames.reshape(shape[:-1] + (joints, 3))


def to_features(positions: Any, *, name: str = "positions") -> Any:
    """``(..., J, 3)`` joint positions -> ``(..., 3J)`` features (a view where possible).

    Args:
        positions: a NumPy array or torch tensor with ``(J, 3)`` as its last two axes.
        name: what the error calls ``positions``.

    Raises:
        ValueError: the last axis is not 3.

    Example:
        >>> import numpy as np
        >>> to_features(np.zeros((5, 4, 3))).shape
        (5, 12)
    """
    shape = tuple(positions.shape)
    if len(shape) < 2 or shape[-1] != 3:
        raise ValueError(f"{name}: expected (..., J, 3) joint positions, found shape {shape}")
    return positions.reshape(shape[:-2] + (shape[-2] * 3,))


def check_parents(parents: Any) -> Any:
    """``parents`` as a 1-D ``intp`` array, checked: -1 for a root, else an index of another joint.

    Raises:
        ValueError: naming the first bad entry, what was expected and what was found.

    Example:
        >>> check_parents([-1, 0, 1]).tolist()
        [-1, 0, 1]
    """
    import numpy as np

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


def descendants(parents: Any, j: int) -> Any:
    """(J,) bool mask: joint ``j`` and every joint below it (propagated down the tree,
    vectorised over joints).

    Example:
        >>> descendants([-1, 0, 1, 0], 1).tolist()
        [False, True, True, False]
    """
    import numpy as np

    parents = np.asarray(parents)
    out = np.zeros(parents.size, dtype=bool)
    out[j] = True
    has_parent = parents >= 0
    for _ in range(parents.size):
        new = out | (has_parent & out[np.maximum(parents, 0)])
        if (new == out).all():
            break
        out = new
    return out
