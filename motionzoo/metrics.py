"""Motion-quality metrics: IJV, MID and energy of Khan et al. (2017), plus drift and freezing.

All are plain numpy and vectorised over samples, frames and joints.
Positions may come in any of the layouts the package uses:

- ``(F, J, 3)`` or ``(N, F, J, 3)``: joint positions;
- ``(F, 3J)`` or ``(N, F, 3J)``: frames as joint-major vectors
  (x_hips, y_hips, z_hips, x_spine, ...), the layout models read and write.

A 3-D array is ambiguous between ``(F, J, 3)`` and ``(N, F, 3J)``. :func:`ijv`
resolves it with ``len(parents)``; :func:`mid`, :func:`energy`, :func:`mean_step`,
:func:`retention` and :func:`position_error` read a trailing axis of size 3 as
``(F, J, 3)`` unless ``n_joints`` says otherwise.

Definitions (paper Eqs. 2-4), for one sample of ``n`` frames, ``m = 3J``
degrees of freedom, positions ``s``, reference positions ``v``, parents ``p``:

    IJV(frame) = 1/D * sum_{i in B} | ||s_i - s_p(i)|| - ||v_i - v_p(i)|| |
    E(F)       = 1/(m*n) * sum_i sum_{j>=2} (F_ij - F_i,j-1)^2
    MID(F)     = 1/n * sum_{j>=2} || f_j - f_{j-1} ||_2

IJV: which links, and divided by what. ``B`` is the set of links counted (``bones``;
default every joint with a parent). The divisor ``D`` is chosen by ``normalize``:

- ``normalize="bones"`` (default): ``D = |B|``, the mean error per counted bone. This is
  the figure to compare across skeletons and across choices of ``bones``.
- ``normalize="paper"``: ``D = K = J``, the total number of joints, as the paper's Eq. 2
  says ("K ... the total number of joints (64 in our case)"), although its sum runs over the
  joints that have a parent; this is the Table 1 figure (``IJV_avg`` of
  :mod:`motionzoo.evaluation`). It equals the ``"bones"`` value times ``|B| / J``.

Rigid bones only. Some exporters put a static root joint above the hips and carry the
world translation in the hips' position channels (Bandai-Namco: every joint has 6
channels). That link changes length by metres as the character walks: it is not a bone,
and counting it gives the ground truth itself an IJV of ~9 cm. :func:`rigid_links` finds
the links whose length is constant in real data; :func:`rigid_links_from_skeleton` reads
it from the channels (a child without position channels is rigidly attached). Pass the
mask as ``bones=``.

Drift and freezing (what IJV and MID alone do not show):

- :func:`position_error`: mean joint position error against the true continuation at
  horizons in milliseconds (80, 160, 320, 400, 1000 ms as in Martinez et al. 2017).
- :func:`retention`: per block of generated frames, the mean per-step displacement divided
  by a reference speed (:func:`mean_step` of real frames): 1 moves like the data, ~0 has
  frozen, >> 1 explodes. :func:`worst_retention` picks the block furthest from 1.

Units: ``scale`` multiplies lengths (e.g. centimetres per skeleton unit), so
IJV, MID, position errors and steps come out in ``scale`` units (cm) and energy in
``scale**2`` units (cm^2). With the default ``scale=1.0`` everything is in the data's
own units; the paper prints energy without a unit. Retention is a ratio.

Example:
    >>> import numpy as np
    >>> from motionzoo.metrics import ijv, mid, energy
    >>> parents = np.array([-1, 0])
    >>> pos = np.array([[[0., 0, 0], [1, 0, 0]], [[0., 0, 0], [2, 0, 0]]])   # (F=2, J=2, 3)
    >>> ijv(pos, parents).tolist()          # bone of length 1, then 2 (reference: frame 0)
    [0.0, 1.0]
    >>> ijv(pos, parents, normalize="paper").tolist()   # the same error over K = J = 2 joints
    [0.0, 0.5]
    >>> float(mid(pos))                     # one step of length 1 over n=2 frames
    0.5
    >>> float(energy(pos))                  # 1^2 / (m=6 * n=2)
    0.08333333333333333
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike

from motionzoo.layout import check_parents, to_features, to_joints

__all__ = ["ijv", "mid", "energy", "bone_joints", "bone_lengths", "rigid_links",
           "rigid_links_from_skeleton", "position_error", "retention", "mean_step",
           "worst_retention", "horizon_frame", "MARTINEZ_HORIZONS_MS", "foot_skate", "ground_penetration",
           "recognition_accuracy", "frechet_distance", "diversity", "multimodality"]


def check_scale(scale: Any, where: str, name: str = "scale") -> float:
    """``scale`` (centimetres per unit) as a float, refusing NaN, infinity, zero and negatives:
    a figure multiplied by them is meaningless and would be stored as if it were real."""
    try:
        value = float(scale)
    except (TypeError, ValueError):
        value = float("nan")
    if isinstance(scale, bool) or not (np.isfinite(value) and value > 0):
        raise ValueError(f"{where}: {name} must be a finite number > 0 (centimetres per unit of the "
                         f"positions, 1.0 for the data's own units), found {scale!r}")
    return value


_parents_array = check_parents   # the checks every metric runs on ``parents``


def _bones_mask(parents: np.ndarray, bones, name: str = "bones") -> np.ndarray:
    """(J,) bool mask of the links counted: ``bones`` as a mask or indices, default all links."""
    J = parents.size
    has_parent = parents >= 0
    if bones is None:
        return has_parent
    b = np.asarray(bones)
    if b.dtype == bool:
        if b.shape != (J,):
            raise ValueError(f"{name}: expected a bool mask of shape ({J},) (one entry per joint), "
                             f"found shape {b.shape}")
        mask = b.copy()
    elif b.size == 0 or np.issubdtype(b.dtype, np.integer):
        b = b.astype(np.intp).reshape(-1)
        if b.ndim != 1 or ((b < 0) | (b >= J)).any():
            bad = b[(b < 0) | (b >= J)]
            raise ValueError(f"{name}: expected joint indices in [0, {J}), found {bad.tolist()}")
        mask = np.zeros(J, dtype=bool)
        mask[b] = True
    else:
        raise ValueError(f"{name}: expected a bool (J,) mask or an integer index array, "
                         f"found dtype {b.dtype}")
    roots = np.flatnonzero(mask & ~has_parent)
    if roots.size:
        raise ValueError(f"{name}: joint {int(roots[0])} is a root (parent -1) and has no link to count; "
                         f"expected joints with a parent, found roots {roots.tolist()}")
    if not mask.any():
        raise ValueError(f"{name}: expected at least one link to count, found none")
    return mask


def bone_joints(parents: ArrayLike, bones: ArrayLike | None = None) -> np.ndarray:
    """Indices of the joints whose link to the parent IJV counts.

    ``ijv(..., bones=bones, per_joint=True)`` returns one column per entry of this array,
    so ``[joint_names[i] for i in bone_joints(parents, bones)]`` labels its last axis.

    Args:
        parents: (J,) parent index per joint, -1 for a root.
        bones: which links to count: a bool (J,) mask (e.g. from :func:`rigid_links`) or an
            index array; default every joint with a parent.

    Returns:
        (K,) int array, increasing.

    Example:
        >>> bone_joints([-1, 0, 1, 0]).tolist()
        [1, 2, 3]
        >>> bone_joints([-1, 0, 1, 0], bones=[3, 1]).tolist()
        [1, 3]
    """
    parents = _parents_array(parents)
    return np.flatnonzero(_bones_mask(parents, bones))


def _as_joints(positions, n_joints: int, name: str = "positions") -> np.ndarray:
    """(…, F, J, 3) view of positions given in any supported layout (J known)."""
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim in (3, 4) and x.shape[-2:] == (n_joints, 3):
        return x
    if x.ndim in (2, 3) and x.shape[-1] == 3 * n_joints:
        return to_joints(x, n_joints, name=name)
    raise ValueError(
        f"{name}: expected (F, {n_joints}, 3), (N, F, {n_joints}, 3), (F, {3 * n_joints}) or "
        f"(N, F, {3 * n_joints}) for {n_joints} joints, found shape {x.shape}")


def _as_frames(frames, n_joints: int | None, name: str = "frames") -> np.ndarray:
    """(…, F, 3J) view of frames given in any supported layout."""
    x = np.asarray(frames, dtype=np.float64)
    if n_joints is not None:
        return to_features(_as_joints(x, n_joints, name), name=name)
    if x.ndim in (3, 4) and x.shape[-1] == 3:  # (F, J, 3); pass n_joints for (N, F, 3) with J=1
        return to_features(x, name=name)
    if x.ndim in (2, 3):
        return x
    raise ValueError(
        f"{name}: expected (F, 3J), (N, F, 3J), (F, J, 3) or (N, F, J, 3), found shape {x.shape}")


def bone_lengths(positions: ArrayLike, parents: ArrayLike) -> np.ndarray:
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
        x = to_joints(x, J)
    child = np.flatnonzero(parents >= 0)
    return np.linalg.norm(x[..., child, :] - x[..., parents[child], :], axis=-1)


def ijv(positions: ArrayLike, parents: ArrayLike, reference: ArrayLike | None = None, *,
        reference_lengths: ArrayLike | None = None, per_joint: bool = False, scale: float = 1.0,
        bones: ArrayLike | None = None, normalize: str = "bones") -> np.ndarray:
    """Inter-Joint Variation: how far bone lengths drift from a reference pose.

    For each frame, the absolute difference between every counted bone's length and the
    same bone in the reference, summed over the counted links and divided by their number
    (``normalize="bones"``) or by the total number of joints J (``normalize="paper"``, the
    paper's Eq. 2 with K = J). Roots have no link and are never counted.

    Args:
        positions: (F, J, 3), (N, F, J, 3), (F, 3J) or (N, F, 3J), F >= 1.
        parents: (J,) parent index per joint, -1 for a root; fixes J.
        reference: positions of a reference pose, (J, 3) / (3J,) for all samples
            or (N, J, 3) / (N, 3J) per sample. Only its bone lengths matter.
            Default: the first frame of each sample (the paper's choice).
        reference_lengths: bone lengths instead of a pose: (J,) per joint as
            ``Skeleton.bone_lengths()`` gives them (root entries ignored), (K_all,) in
            ``bone_joints(parents)`` order, or (K,) in ``bone_joints(parents, bones)`` order;
            or (N, ...) of those per sample. Same units as ``positions``. Give ``reference``
            or this, not both.
        per_joint: return each counted bone's error instead of the per-frame figure.
        scale: multiplies lengths, e.g. centimetres per unit of ``positions``.
        bones: the links to count: a bool (J,) mask (e.g. :func:`rigid_links`) or joint
            indices; default every joint with a parent (the behaviour before ``bones``).
        normalize: ``"bones"`` (default; mean per counted bone) or ``"paper"`` (sum over the
            counted bones divided by J, the total number of joints).

    Returns:
        (F,) or (N, F) per-frame IJV; with ``per_joint=True``, (F, K) or (N, F, K), one
        column per counted bone in ``bone_joints(parents, bones)`` order (``normalize`` does
        not apply: their mean is the ``"bones"`` figure). In units of ``positions`` times
        ``scale``.

    Raises:
        ValueError: bad shapes, no frames, no link to count, or an unknown ``normalize``.

    Example:
        >>> import numpy as np
        >>> pos = np.zeros((1, 3, 3)); pos[0, 1] = [1, 0, 0]; pos[0, 2] = [1, 3, 0]
        >>> ijv(pos, [-1, 0, 1], reference_lengths=[0, 1, 2]).tolist()   # |1-1|, |3-2|
        [0.5]
        >>> ijv(pos, [-1, 0, 1], reference_lengths=[1, 2], per_joint=True).tolist()
        [[0.0, 1.0]]
        >>> ijv(pos, [-1, 0, 1], reference_lengths=[1, 2], normalize="paper").tolist()  # 1 / J=3
        [0.3333333333333333]
        >>> ijv(pos, [-1, 0, 1], reference_lengths=[1, 2], bones=[2]).tolist()   # bone 2 only
        [1.0]
    """
    if normalize not in ("bones", "paper"):
        raise ValueError(f"normalize: expected 'bones' or 'paper', found {normalize!r}")
    parents = _parents_array(parents)
    J = parents.size
    x = _as_joints(positions, J)
    child_all = np.flatnonzero(parents >= 0)
    if child_all.size == 0:
        raise ValueError(f"parents: expected at least one joint with a parent, "
                         f"found only roots {parents.tolist()}")
    if x.shape[-3] == 0:
        raise ValueError(f"positions: expected at least one frame, found shape {np.shape(positions)}")
    mask = _bones_mask(parents, bones)
    child = np.flatnonzero(mask)
    K_all, K = child_all.size, child.size
    batched = x.ndim == 4
    lengths = np.linalg.norm(x[..., child, :] - x[..., parents[child], :], axis=-1)   # (..., F, K)

    if reference is not None and reference_lengths is not None:
        raise ValueError("ijv: give reference or reference_lengths, not both")
    if reference_lengths is not None:
        ref = np.asarray(reference_lengths, dtype=np.float64)
        if ref.ndim == 0:
            raise ValueError(f"reference_lengths: expected last axis {J} (per joint), {K_all} (per bone) "
                             f"or {K} (per counted bone), found a scalar")
        if ref.shape[-1] == J:
            ref = ref[..., child]
        elif ref.shape[-1] == K_all:
            ref = ref[..., np.searchsorted(child_all, child)]
        elif ref.shape[-1] != K:
            raise ValueError(
                f"reference_lengths: expected last axis {J} (per joint), {K_all} (per bone) or {K} "
                f"(per counted bone), found shape {ref.shape}")
    elif reference is not None:
        r = np.asarray(reference, dtype=np.float64)
        if r.shape[-2:] != (J, 3):
            if r.shape[-1] != 3 * J:
                raise ValueError(
                    f"reference: expected ({J}, 3), ({3 * J},), (N, {J}, 3) or (N, {3 * J}), "
                    f"found shape {r.shape}")
            r = to_joints(r, J)
        ref = np.linalg.norm(r[..., child, :] - r[..., parents[child], :], axis=-1)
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
        raise ValueError(f"reference: expected one pose or one pose per sample, "
                         f"found bone lengths {ref.shape}")

    err = np.abs(lengths - ref) * check_scale(scale, "ijv")
    if per_joint:
        return err
    return err.mean(axis=-1) if normalize == "bones" else err.sum(axis=-1) / J


def rigid_links(positions: ArrayLike, parents: ArrayLike, *, rtol: float = 1e-3,
                atol: float | None = None) -> np.ndarray:
    """Which links are bones: those whose length is constant in the given (real) positions.

    Link ``j -> parents[j]`` is rigid when, over every sample and frame given,
    ``max(length) - min(length) <= rtol * mean(length) + atol``. Zero-length links (a joint
    at its parent, common in CMU files) are rigid through ``atol``. Use it on real motion,
    e.g. the seeds and true continuations an evaluation scores, and pass the result to
    :func:`ijv` as ``bones=``. Bandai-Namco files (6 channels on every joint) give False for
    ``Hips`` (its link to the static ``joint_Root`` carries the world translation).

    Args:
        positions: any layout of this module with at least one frame: (F, J, 3),
            (N, F, J, 3), (F, 3J), (N, F, 3J), or any leading axes before (J, 3) / (3J,).
        parents: (J,) parent index per joint, -1 for a root.
        rtol: tolerance relative to the link's mean length.
        atol: absolute tolerance in the units of ``positions``; default 1e-6 times the
            positions' extent (the largest coordinate range over all joints and frames).

    Returns:
        (J,) bool: True where joint j has a parent and its link has a constant length;
        False for roots.

    Example:
        >>> import numpy as np
        >>> pos = np.zeros((2, 3, 3))
        >>> pos[:, 1] = [[0, 1, 0], [5, 1, 0]]           # joint 1 moves away from the root
        >>> pos[:, 2] = pos[:, 1] + [1, 0, 0]            # joint 2 stays 1 from joint 1
        >>> rigid_links(pos, [-1, 0, 1]).tolist()
        [False, False, True]
    """
    if not rtol >= 0 or (atol is not None and not atol >= 0):
        raise ValueError(f"rtol, atol: expected non-negative numbers, found rtol={rtol!r}, atol={atol!r}")
    return _rigid_links_of([positions], parents, rtol=rtol, atol=atol)


# frames whose bone lengths are computed at once by rigid_links (bounds its temporaries)
_RIGID_CHUNK = 8192


def _rigid_links_of(arrays, parents, *, rtol: float = 1e-3, atol: float | None = None,
                    name: str = "positions") -> np.ndarray:
    """:func:`rigid_links` over several arrays at once (e.g. seeds and truths), without joining them."""
    parents = _parents_array(parents)
    J = parents.size
    child = np.flatnonzero(parents >= 0)
    K = child.size
    lo_len, hi_len = np.full(K, np.inf), np.full(K, -np.inf)
    total, count = np.zeros(K), 0
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for positions in arrays:
        x = np.asarray(positions)
        if x.shape[-2:] != (J, 3):
            if x.ndim < 1 or x.shape[-1] != 3 * J:
                raise ValueError(f"{name}: expected (..., {J}, 3) or (..., {3 * J}) for {J} joints, "
                                 f"found shape {x.shape}")
            x = to_joints(x, J)
        x = x.reshape(-1, J, 3)
        for start in range(0, x.shape[0], _RIGID_CHUNK):       # chunks of frames, not one by one
            c = x[start:start + _RIGID_CHUNK].astype(np.float64)
            length = np.linalg.norm(c[:, child] - c[:, parents[child]], axis=-1)    # (chunk, K)
            lo_len = np.minimum(lo_len, length.min(axis=0))
            hi_len = np.maximum(hi_len, length.max(axis=0))
            total += length.sum(axis=0)
            count += length.shape[0]
            flat = c.reshape(-1, 3)
            lo, hi = np.minimum(lo, flat.min(axis=0)), np.maximum(hi, flat.max(axis=0))
    if count == 0:
        shapes = [np.shape(a) for a in arrays]
        raise ValueError(f"{name}: expected at least one frame, found shape{'s' if len(shapes) > 1 else ''} "
                         f"{', '.join(map(str, shapes))}")
    if atol is None:
        atol = 1e-6 * float((hi - lo).max())
    out = np.zeros(J, dtype=bool)
    out[child] = hi_len - lo_len <= rtol * (total / count) + atol
    return out


def rigid_links_from_skeleton(skeleton: Any) -> np.ndarray:
    """Which links are bones, read from the channels: the child has no animated position.

    A joint without ``*position`` channels sits at a fixed offset from its parent, so its
    link has a constant length. A joint with position channels may still be rigid (many
    exporters write constant translations), but the channels cannot tell: for rigs like
    Bandai-Namco, where **every** joint has 6 channels, this gives False for every link and
    the data test :func:`rigid_links` is needed.

    Args:
        skeleton: a :class:`motionzoo.bvh.Skeleton` (anything with ``parents`` and
            ``channels``, the per-joint tuples of channel names).

    Returns:
        (J,) bool: True where joint j has a parent and no position channel.

    Example:
        >>> from types import SimpleNamespace
        >>> sk = SimpleNamespace(parents=[-1, 0, 1],
        ...     channels=[("Xposition", "Yposition", "Zposition", "Zrotation"), ("Zrotation",),
        ...               ("Xposition", "Zrotation")])
        >>> rigid_links_from_skeleton(sk).tolist()
        [False, True, False]
    """
    parents = _parents_array(np.asarray(skeleton.parents))
    channels = list(skeleton.channels)
    if len(channels) != parents.size:
        raise ValueError(f"skeleton: expected one channel list per joint ({parents.size}), "
                         f"found {len(channels)}")
    animated = np.array([any(str(c).lower().endswith("position") for c in ch) for ch in channels], dtype=bool)
    return (parents >= 0) & ~animated


def _frame_steps(frames, n_joints):
    x = _as_frames(frames, n_joints)
    if x.shape[-2] < 1:
        raise ValueError(f"frames: expected at least one frame, found shape {np.shape(frames)}")
    return x, np.diff(x, axis=-2)


def energy(frames: ArrayLike, *, scale: float = 1.0, n_joints: int | None = None):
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
    scale = check_scale(scale, "energy")
    x, d = _frame_steps(frames, n_joints)
    m, n = x.shape[-1], x.shape[-2]
    e = (d * d).sum(axis=(-2, -1)) * (scale * scale) / (m * n)
    return float(e) if e.ndim == 0 else e


def mid(frames: ArrayLike, *, scale: float = 1.0, n_joints: int | None = None):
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
    scale = check_scale(scale, "mid")
    x, d = _frame_steps(frames, n_joints)
    v = np.linalg.norm(d, axis=-1).sum(axis=-1) * scale / x.shape[-2]
    return float(v) if v.ndim == 0 else v


# --- drift and freezing --------------------------------------------------------------------
MARTINEZ_HORIZONS_MS = (80, 160, 320, 400, 1000)


def horizon_frame(ms: float, fps: float) -> int:
    """Index of the generated frame at ``ms`` milliseconds after the seed's last frame.

    Frame 0 is the first generated frame, ``1/fps`` after the seed's last frame, so the
    horizon is frame ``round(ms * fps / 1000) - 1`` (halves rounded up).

    Args:
        ms: horizon in milliseconds, > 0.
        fps: frame rate, > 0.

    Returns:
        The 0-based frame index (>= 0).

    Raises:
        ValueError: a non-positive argument, or a horizon shorter than half a frame.

    Example:
        >>> [horizon_frame(h, 30) for h in (80, 160, 320, 400, 1000)]
        [1, 4, 9, 11, 29]
        >>> horizon_frame(400, 120)
        47
    """
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: expected a positive frame rate, found {fps!r}")
    if not (np.isfinite(ms) and ms > 0):
        raise ValueError(f"horizons_ms: expected positive milliseconds, found {ms!r}")
    k = int(np.floor(ms * fps / 1000.0 + 0.5)) - 1
    if k < 0:
        raise ValueError(f"horizons_ms: {ms!r} ms is shorter than half a frame at {fps:g} fps "
                         f"(expected at least {500.0 / fps:g} ms)")
    return k


def _joint_frames(x, n_joints, name):
    """(N, F, J, 3) float view of frames in any layout (a single sample gets N = 1)."""
    f = to_joints(_as_frames(x, n_joints, name), name=name)
    return f if f.ndim == 4 else f[None]


def position_error(generated: ArrayLike, truth: ArrayLike, fps: float,
                   horizons_ms: Sequence[float] = MARTINEZ_HORIZONS_MS, *, scale: float = 1.0,
                   n_joints: int | None = None) -> dict[int, float]:
    """Mean joint position error against the true continuation at horizons in milliseconds.

    At horizon ``h`` ms the generated frame ``k = round(h * fps / 1000) - 1`` (see
    :func:`horizon_frame`; frame 0 is the first generated frame, ``1/fps`` after the seed's
    last frame) is compared with true frame ``k``: the Euclidean distance of every joint,
    averaged over joints and samples. The horizons default to Martinez et al. (2017)'s
    80, 160, 320, 400 and 1000 ms. A horizon beyond the frames of either array gives NaN.

    Args:
        generated: (F, J, 3), (N, F, J, 3), (F, 3J) or (N, F, 3J) generated frames.
        truth: the true continuation in the same layout, same N and J; any number of frames.
        fps: frame rate of both.
        horizons_ms: horizons in (integer) milliseconds.
        scale: multiplies lengths (cm per unit).
        n_joints: J, only to read (N, F, 3) as one joint (see :func:`energy`).

    Returns:
        ``{ms: error}`` in ``scale`` units, one entry per horizon, in the order given.

    Example:
        >>> import numpy as np
        >>> truth = np.zeros((3, 2, 3))                       # 3 frames, 2 joints at the origin
        >>> gen = truth.copy(); gen[1, 0] = [3, 4, 0]         # frame 1: joint 0 is 5 away
        >>> position_error(gen, truth, fps=25, horizons_ms=(40, 80, 160))   # frames 0, 1, 3
        {40: 0.0, 80: 2.5, 160: nan}
    """
    scale = check_scale(scale, "position_error")
    g = _joint_frames(generated, n_joints, "generated")
    t = _joint_frames(truth, n_joints, "truth")
    if g.shape[0] != t.shape[0] or g.shape[2] != t.shape[2]:
        raise ValueError(f"truth: expected {g.shape[0]} samples of {g.shape[2]} joints like generated "
                         f"(shape {np.shape(generated)}), found shape {np.shape(truth)}")
    hs = [h for h in np.asarray(horizons_ms).reshape(-1).tolist()]
    for h in hs:
        if float(h) != int(h):
            raise ValueError(f"horizons_ms: expected whole milliseconds, found {h!r}")
    ks = np.array([horizon_frame(h, fps) for h in hs], dtype=np.intp)
    n = min(g.shape[1], t.shape[1])
    ok = ks < n
    out = np.full(len(hs), np.nan)
    if ok.any():
        d = np.linalg.norm(g[:, ks[ok]] - t[:, ks[ok]], axis=-1)           # (N, H_ok, J)
        out[ok] = d.mean(axis=(0, 2)) * scale
    return {int(h): float(v) for h, v in zip(hs, out)}


def _step_lengths(frames, n_joints, name="frames") -> np.ndarray:
    """(N, F-1) lengths of the frame-to-frame steps of 3J vectors; F >= 2."""
    x = _as_frames(frames, n_joints, name)
    x = x if x.ndim == 3 else x[None]
    if x.shape[1] < 2 or x.shape[0] == 0:
        raise ValueError(f"{name}: expected at least one sample of at least two frames (one step), "
                         f"found shape {np.shape(frames)}")
    return np.linalg.norm(np.diff(x, axis=1), axis=-1)


def mean_step(frames: ArrayLike, scale: float = 1.0, *, n_joints: int | None = None) -> float:
    """Mean per-step displacement ``||f_j - f_{j-1}||`` over all steps and samples.

    The reference speed of :func:`retention`, computed from real frames (e.g. the true
    continuations of the seeds). Unlike MID (Eq. 4, divided by n frames) it divides by
    the number of steps, so it does not depend on the sequence length.

    Args:
        frames: (F, 3J), (N, F, 3J), (F, J, 3) or (N, F, J, 3), F >= 2.
        scale: multiplies positions (cm per unit).
        n_joints: as in :func:`energy`.

    Returns:
        A float in ``scale`` units per frame.

    Example:
        >>> mean_step([[0.0, 0.0], [3.0, 4.0], [3.0, 3.0]])   # steps 5 and 1
        3.0
    """
    scale = check_scale(scale, "mean_step")
    return float(_step_lengths(frames, n_joints).mean() * scale)


def retention(generated: ArrayLike, reference_speed: float, *, block: int = 100, scale: float = 1.0,
              n_joints: int | None = None) -> np.ndarray:
    """Motion kept per block of generated frames, relative to real motion: 1 moves like the data.

    For each block of ``block`` generated frames, the mean per-step displacement
    ``||f_j - f_{j-1}||`` (3J vectors; averaged over the block's steps and the samples)
    divided by ``reference_speed`` (:func:`mean_step` of real frames, in the same units).
    Block b holds frames ``[b*block, (b+1)*block)`` and the steps that end in them: the first
    block's first step is frame 0 -> 1, later blocks include the step from the previous
    block's last frame. A trailing partial block counts if it has at least ``block / 2``
    frames. Per-step means (not MID's 1/n) keep the block length from biasing the ratio.

    ~1: moves like the data; ~0: frozen; >> 1: exploding or jittering.

    Args:
        generated: (F, 3J), (N, F, 3J), (F, J, 3) or (N, F, J, 3), F >= 2.
        reference_speed: mean step of real motion, > 0, in units of ``generated`` times ``scale``.
        block: frames per block, >= 2.
        scale: multiplies positions (cm per unit), as it did for ``reference_speed``.
        n_joints: as in :func:`energy`.

    Returns:
        (n_blocks,) ratios; empty when fewer than ``block / 2`` frames are given.

    Example:
        >>> import numpy as np
        >>> f = np.concatenate([np.arange(4.0), np.full(4, 3.0)])[:, None]   # moves 3 steps, stops
        >>> retention(f, 1.0, block=4).tolist()     # block 0: steps 1,1,1; block 1: 0,0,0,0
        [1.0, 0.0]
        >>> float(worst_retention([1.0, 0.0]))
        0.0
    """
    if isinstance(block, bool) or int(block) != block or block < 2:
        raise ValueError(f"block: expected an integer >= 2 (frames per block), found {block!r}")
    block = int(block)
    scale = check_scale(scale, "retention")
    ref = float(reference_speed)
    if not (np.isfinite(ref) and ref > 0):
        raise ValueError(f"reference_speed: expected a positive finite mean step, found {reference_speed!r}")
    d = _step_lengths(generated, n_joints, "generated")          # (N, F-1)
    n, f = d.shape[0], d.shape[1] + 1
    owner = np.arange(1, f) // block                              # block of each step's end frame
    n_blocks = -(-f // block)
    if 2 * (f - (n_blocks - 1) * block) < block:                  # trailing block under half full
        n_blocks -= 1
    if n_blocks == 0:
        return np.zeros(0)
    sums = np.bincount(owner, weights=d.sum(axis=0), minlength=n_blocks)[:n_blocks]
    steps = np.bincount(owner, minlength=n_blocks)[:n_blocks] * n
    return sums * scale / steps / ref


def worst_retention(r: ArrayLike) -> float:
    """The block ratio furthest from 1 in the log sense: largest ``|log r|`` (0 counts as worst).

    Args:
        r: (n_blocks,) ratios from :func:`retention` (NaN entries are ignored).

    Returns:
        That entry (a float), or NaN when there is none.

    Example:
        >>> worst_retention([0.9, 1.5, 0.5])          # |log 0.5| > |log 1.5| > |log 0.9|
        0.5
        >>> worst_retention([])
        nan
    """
    a = np.asarray(r, dtype=np.float64).reshape(-1)
    if (a < 0).any():
        raise ValueError(f"r: expected non-negative ratios, found {a[a < 0][:3].tolist()}")
    a = a[~np.isnan(a)]
    if a.size == 0:
        return float("nan")
    with np.errstate(divide="ignore"):
        dist = np.abs(np.log(a))
    return float(a[int(np.argmax(dist))])


# Foot contact metrics (foot skate, ground penetration) live in motionzoo.feet with the contact
# detection and foot locking they share; re-exported here beside IJV.
from motionzoo.feet import foot_skate, ground_penetration  # noqa: E402

# the Action2Motion / ACTOR protocol over a classifier's features (motionzoo.recognition)
from motionzoo.recognition import diversity, frechet_distance, multimodality, recognition_accuracy  # noqa: E402,F401
