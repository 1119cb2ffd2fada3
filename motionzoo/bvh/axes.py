"""Up axes: tell which way a take stands from its own skeleton, and turn it into another frame.

BVH is Y-up by convention, but not every tool writes it so: Blender exports Z-up (it maps a
BVH's ``(x, y, z)`` to its own ``(x, -z, y)`` on import and writes its own axes back on
export, with no axis option). A model trained on Y-up data that is seeded with such a file
sees a figure lying down. This module

- detects a take's up axis from its skeleton (:func:`detect_up_axis`): the direction from the
  pelvis (the first joint below the root with two or more children) up the spine (to ``Head``,
  or to the chest, the first joint of the largest branch that has three children), plus twice
  the direction from the feet (the ends of the other branches, the legs) up to the pelvis,
  averaged over the frames. The legs weigh double so a bow or a lean still reads upright;
- builds the rotation between two up axes (:func:`up_rotation`): the quarter or half turn
  about a coordinate axis that takes one to the other, so values are only permuted and
  negated (exact). Z-up to Y-up is ``(x, y, z) -> (x, z, -y)``, which undoes Blender's
  mapping exactly;
- rotates positions and skeletons (:func:`rotate_positions`, :func:`rotate_skeleton`).

Example:
    >>> import numpy as np
    >>> R = up_rotation("z", "y")
    >>> (R @ np.array([0.0, 0.0, 1.0])).tolist()
    [0.0, 1.0, 0.0]
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from motionzoo.layout import descendants

__all__ = ["UP_AXES", "UpAxisError", "check_up_axis", "common_up_axis", "detect_up_axis", "resolve_up_axis",
           "rotate_positions", "rotate_skeleton", "up_rotation"]

#: The values ``up_axis=`` / ``--up`` take: detect from the skeleton, or say it.
UP_AXES = ("auto", "y", "z", "x")
_AXIS = {"x": 0, "y": 1, "z": 2}
# the detected direction must lie within this angle of a coordinate axis
_MAX_TILT_DEG = 40.0
# ... and within this one for a file of a training corpus to count (others are left as they are)
_CORPUS_TILT_DEG = 30.0


class UpAxisError(ValueError):
    """A take's up axis cannot be told, or is not one the caller accepts."""


def _parse(axis: str) -> tuple[int, float]:
    """'y' / '+y' / '-z' -> (index, sign)."""
    a = str(axis).strip().lower()
    sign = -1.0 if a.startswith("-") else 1.0
    a = a.lstrip("+-")
    if a not in _AXIS:
        raise ValueError(f"up axis must be one of x, y, z (optionally signed, e.g. '-z'); got {axis!r}")
    return _AXIS[a], sign


def check_up_axis(up_axis: str) -> str:
    """``up_axis`` lower-cased if it is one of :data:`UP_AXES` (or a signed axis), else ValueError."""
    a = str(up_axis).strip().lower()
    if a == "auto":
        return a
    _parse(a)
    return a


def up_rotation(src: str, dst: str = "y") -> np.ndarray:
    """The (3, 3) rotation taking up axis ``src`` onto ``dst`` (a signed permutation matrix).

    Equal axes give the identity; perpendicular axes a quarter turn about the third axis;
    opposite ones a half turn about the next axis in x, y, z order.

    Args:
        src: the axis the data stands along (``"z"``, ``"-y"``, ...).
        dst: the axis it should stand along (default ``"y"``).

    Example:
        >>> up_rotation("z", "y").astype(int).tolist()
        [[1, 0, 0], [0, 0, 1], [0, -1, 0]]
    """
    i, si = _parse(src)
    k, sk = _parse(dst)
    a = np.zeros(3)
    a[i] = si
    b = np.zeros(3)
    b[k] = sk
    c = float(a @ b)
    if c > 0.5:
        return np.eye(3)
    if c < -0.5:
        n = np.zeros(3)
        n[(i + 1) % 3] = 1.0
        return 2.0 * np.outer(n, n) - np.eye(3)
    v = np.cross(a, b)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx      # Rodrigues for a quarter turn (sin 1, cos 0)


def rotate_positions(positions: Any, rotation: np.ndarray) -> np.ndarray:
    """Positions (..., 3) or joint-major frames (..., 3J) turned by ``rotation`` (3, 3)."""
    arr = np.asarray(positions)
    flat = arr.shape[-1] != 3
    x = arr.reshape(arr.shape[:-1] + (-1, 3)) if flat else arr
    out = np.einsum("ij,...j->...i", np.asarray(rotation, dtype=np.float64), x)
    out = out.astype(arr.dtype if np.issubdtype(arr.dtype, np.floating) else np.float64)
    return out.reshape(arr.shape) if flat else out


def rotate_skeleton(skeleton: Any, rotation: np.ndarray) -> Any:
    """A copy of ``skeleton`` whose OFFSETs and End Sites are turned by ``rotation`` (3, 3)."""
    from motionzoo.bvh.skeleton import Skeleton

    R = np.asarray(rotation, dtype=np.float64)
    if np.array_equal(R, np.eye(3)):
        return skeleton
    return Skeleton(skeleton.names, skeleton.parents, skeleton.offsets @ R.T, skeleton.channels,
                    {j: R @ v for j, v in skeleton.end_sites.items()})


def _subtree_sizes(parents: np.ndarray) -> np.ndarray:
    size = np.ones(len(parents), dtype=np.int64)
    for j in range(len(parents) - 1, 0, -1):
        if parents[j] >= 0:
            size[parents[j]] += size[j]
    return size


def _deepest(j: int, children: list[list[int]]) -> int:
    """The joint at the end of the longest chain below ``j``."""
    best, depth, stack = j, 0, [(j, 0)]
    while stack:
        k, d = stack.pop()
        if d > depth:
            best, depth = k, d
        stack.extend((c, d + 1) for c in children[k])
    return best


_FOOT_WORDS = ("foot", "toe", "ankle")


def _landmarks(parents: np.ndarray, names: Sequence[str] | None) -> tuple[int, int, list[int]]:
    """(pelvis, top of the spine, feet) joint indices from the hierarchy (and names, if given).

    With names, the pelvis is the first joint named ``Hips`` or ``pelvis`` (any case, after a
    ``prefix:``), the top the first joint named ``*head*`` (not ``*end*``) and the feet the joints
    below the pelvis named ``*foot*``, ``*toe*`` or ``*ankle*`` (none named: no feet); without
    names (or none of the pelvis's), the pelvis is the first joint that branches, and the top is
    the chest (the first joint with three children along the largest branch of the pelvis) and
    the feet the ends of the pelvis's other branches."""
    parents = np.asarray(parents, dtype=np.int64)
    n = len(parents)
    children: list[list[int]] = [[] for _ in range(n)]
    for j, p in enumerate(parents):
        if p >= 0:
            children[int(p)].append(j)
    lower = [str(x).lower() for x in names] if names is not None else None
    # the pelvis by name where there is one (Unreal's root branches into the pelvis and IK bones,
    # so the first branching joint is not always it), else the first joint that branches
    named = [j for j in range(n) if lower is not None and children[j]
             and lower[j].rsplit(":", 1)[-1] in ("hips", "pelvis")]
    pelvis = named[0] if named else 0
    while not named and len(children[pelvis]) == 1:
        pelvis = children[pelvis][0]
    if not children[pelvis]:
        raise UpAxisError("the skeleton is a single chain; its up axis cannot be told from it")
    size = _subtree_sizes(parents)
    upper = max(children[pelvis], key=lambda c: size[c])
    below = descendants(parents, pelvis)
    top = None
    if lower is not None:
        heads = [j for j in range(n) if "head" in lower[j] and "end" not in lower[j]]
        top = heads[0] if heads else None
    if top is None:
        top = upper
        while 0 < len(children[top]) < 3:
            top = max(children[top], key=lambda c: size[c])
    if lower is not None:
        feet = [j for j in range(n) if below[j] and j != pelvis and any(w in lower[j] for w in _FOOT_WORDS)]
    else:
        feet = [_deepest(c, children) for c in children[pelvis] if c != upper]
    if top == pelvis:
        raise UpAxisError("the skeleton has no spine above its pelvis; its up axis cannot be told")
    return pelvis, top, feet


def detect_up_axis(positions: Any, parents: Any, names: Sequence[str] | None = None) -> tuple[str, float]:
    """Which coordinate axis a take stands along, from its skeleton over its frames.

    Args:
        positions: (F, J, 3) or (F, 3J) world positions.
        parents: (J,) parent per joint (-1 for the root).
        names: optional joint names (a joint named ``*Head*`` marks the top of the spine).

    Returns:
        ``(axis, tilt)``: a signed axis such as ``"y"``, ``"z"`` or ``"-y"``, and the angle in
        degrees between the measured up direction and that axis.

    Raises:
        UpAxisError: the measured direction is more than 40 degrees from every axis, or the
            skeleton has no branches to measure.

    Example:
        >>> motion = read_bvh("blender_export.bvh")                              # doctest: +SKIP
        >>> detect_up_axis(motion.positions(), motion.skeleton.parents)[0]    # doctest: +SKIP
        'z'
    """
    pos = np.asarray(positions, dtype=np.float64)
    parents = np.asarray(parents, dtype=np.int64)
    if pos.ndim == 2:
        pos = pos.reshape(len(pos), -1, 3)
    if pos.ndim != 3 or pos.shape[1] != len(parents) or len(pos) == 0:
        raise ValueError(f"detect_up_axis: positions must be (F, {len(parents)}, 3) with F >= 1; "
                         f"found shape {np.shape(positions)}")
    pelvis, top, feet = _landmarks(parents, names)

    def unit(v: np.ndarray) -> np.ndarray:
        n = np.linalg.norm(v, axis=-1, keepdims=True)
        return np.where(n > 0, v / np.where(n > 0, n, 1.0), 0.0)

    up = unit(pos[:, top] - pos[:, pelvis])
    if feet:
        up = up + 2.0 * unit(pos[:, pelvis] - pos[:, feet].mean(axis=1))
    mean = up.mean(axis=0)
    norm = float(np.linalg.norm(mean))
    if norm == 0.0:
        raise UpAxisError("the skeleton's spine and legs give no direction; its up axis cannot be told")
    k = int(np.argmax(np.abs(mean)))
    tilt = float(np.degrees(np.arccos(min(1.0, abs(mean[k]) / norm))))
    axis = ("-" if mean[k] < 0 else "") + "xyz"[k]
    if tilt > _MAX_TILT_DEG:
        raise UpAxisError(f"the figure's up direction ({', '.join(f'{v:.2f}' for v in mean / norm)}) "
                          f"is {tilt:.0f} degrees from the nearest axis ({axis}); its up axis cannot be "
                          f"told")
    return axis, tilt


def resolve_up_axis(up_axis: str, positions: Any, parents: Any, names: Sequence[str] | None = None,
                    *, target: str = "y", label: str = "the take", option: str = "up_axis") -> str:
    """The up axis of ``positions``: detected for ``"auto"``, else ``up_axis`` as given.

    Args:
        up_axis: ``"auto"`` or an axis (``"y"``, ``"z"``, ``"x"``, signed allowed).
        positions, parents, names: the take (see :func:`detect_up_axis`).
        target: the axis the caller works in (the model's), named in the error.
        label: what the take is, for the error (e.g. ``"seed walk.bvh"``).
        option: the option to name in the error (``"up_axis"`` or ``"--up"``).

    Raises:
        UpAxisError: ``"auto"`` and the axis cannot be told (one line naming the option).

    Example:
        >>> resolve_up_axis("z", None, None)
        'z'
    """
    up_axis = check_up_axis(up_axis)
    if up_axis != "auto":
        return up_axis
    try:
        return detect_up_axis(positions, parents, names)[0]
    except UpAxisError as error:
        raise UpAxisError(f"{label}: {error}; pass {option}=y, z or x to say which axis is up "
                          f"(the model's is {target})") from None


def common_up_axis(takes: Sequence[np.ndarray], parents: Any, names: Sequence[str] | None = None,
                   *, max_frames: int = 240) -> tuple[str, list[str | None]]:
    """The up axis most takes of a corpus stand along, and each take's own.

    Args:
        takes: per take, (F, J, 3) or joint-major (F, 3J) positions of one skeleton.
        parents, names: the skeleton (see :func:`detect_up_axis`).
        max_frames: frames per take looked at (spread over the take).

    Returns:
        ``(axis, per_take)``: the most common detected axis (``"y"`` when none can be told, ties
        to ``"y"`` first) and each take's detected axis (None where it cannot be told within 30
        degrees).

    Example:
        >>> common_up_axis(store.arrays, store.parents, store.joint_names)    # doctest: +SKIP
        ('y', ['y', 'y', 'z'])
    """
    found: list[str | None] = []
    for take in takes:
        arr = np.asarray(take)
        if len(arr) == 0:
            found.append(None)
            continue
        step = max(1, -(-len(arr) // max_frames))
        try:
            axis, tilt = detect_up_axis(arr[::step], parents, names)
        except (UpAxisError, ValueError):
            axis, tilt = None, None
        # a corpus is only turned on clear evidence
        found.append(axis if tilt is not None and tilt <= _CORPUS_TILT_DEG else None)
    known = [a for a in found if a is not None]
    if not known:
        return "y", found
    counts = {a: known.count(a) for a in dict.fromkeys(["y"] + known)}
    return max(counts, key=lambda a: counts[a]), found
