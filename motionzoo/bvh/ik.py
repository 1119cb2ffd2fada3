"""Positions -> joint rotations (inverse kinematics), so generated motion can be saved as BVH.

A model generates world joint positions; tools such as Blender want a BVH file of
joint rotations on a skeleton. For each joint, in file order (parents first):

- its **global rotation** is solved from the directions to its children against
  the rest offsets: with two or more non-collinear children the best-fitting
  rotation (orthogonal Procrustes / Kabsch, one batched SVD over all frames);
  with one child (or collinear children) the minimal rotation that takes the rest
  direction to the observed one, measured in the parent's frame so the joint adds
  no twist of its own (with a ``reference`` motion: the minimal swing away from the
  reference's own local rotation, so the reference's twist about the bone is kept).
  A child at zero offset (CMU's ``LHipJoint``) sits on the joint, so the joint looks
  through it to the grandchildren instead.
- **Rotations the positions do not determine keep the rig's.** A child whose position
  channels carry its own translation (Bandai-Namco's ``Hips`` under the static
  ``joint_Root``) says nothing about its parent's rotation, whatever its OFFSET says.
  A joint left with no such child (a leaf, or ``joint_Root``) keeps the local rotation
  of the ``reference`` motion (frame by frame; frames past the reference's end keep its
  last frame), or the rest pose (0) without one. A child *carries translation* when it is
  the only child of a root, or when, in the reference, its local translation differs from
  its OFFSET; without a reference, when its distance to the parent departs from its rest
  length by more than 5% of the figure's extent.
- its **local rotation** ``parent_global^T @ global`` is written as Euler angles in
  the joint's own channel order (unwrapped over frames, so no 360-degree jumps);
- joints with position channels (the root; every joint of the Bandai-Namco files)
  get their local translation ``parent_global^T (p_j - p_parent)``, so the round
  trip is exact even when bones stretch.

On positions computed from a real BVH file the round trip positions -> BVH ->
positions reproduces every joint (measured on all 46 files in ../shared/data/bvh:
within 2e-8 of the skeleton's extent when written with 6 decimals), and with the file
itself as the reference (``positions_to_bvh(motion.positions(), motion, path)``) the
rotations of joints the positions do not fix come back as the file has them (Bandai's
``joint_Root`` stays at 0 degrees). Bone lengths come from the skeleton for joints without
position channels, so a generated motion whose bones stretch is written with the
skeleton's bone lengths (directions are kept).

A joint with fewer than three rotation channels cannot hold every rotation: it gets
the Euler angles of its axes (the missing ones dropped) and the joints below are
solved relative to what was written, so they stay consistent; such skeletons do not
round-trip exactly. Position channels on only some axes are written for those axes.

Rest offsets written are the skeleton's, except that a joint whose translation is carried
by its position channels takes the reference's OFFSET (its value changes no position; the
reference's is the rig's own rest, where a training file may hold some frame's position).
:func:`consensus_skeleton` picks that rest over several files of one rig.

Everything is vectorised over frames; the only Python loop is over joints.

Example:
    >>> motion = read_bvh("01_01.bvh")                                # doctest: +SKIP
    >>> out = positions_to_bvh(motion.positions(), motion, "copy.bvh")  # doctest: +SKIP
"""
from __future__ import annotations

import os
from typing import Any, Sequence

import numpy as np

from motionzoo.bvh.kinematics import euler_to_matrix, matrix_to_euler
from motionzoo.bvh.motion import Motion
from motionzoo.bvh.skeleton import Skeleton
from motionzoo.bvh.writer import write_bvh
from motionzoo.layout import to_joints

__all__ = ["consensus_skeleton", "positions_to_bvh", "positions_to_channels", "translation_carriers"]

_EPS = 1e-9


# --- rotation helpers (3x3 matrices act on column vectors)

def _normalize(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, _EPS), n[..., 0]


def _min_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation taking unit vector(s) a (3,) or (F, 3) to unit vectors b (F, 3) -> (F, 3, 3)."""
    b = np.asarray(b)
    if b.ndim == 1:
        return _min_rotation_pairs(np.asarray(a).reshape(1, 3), b[None])[0]
    return _min_rotation_pairs(np.broadcast_to(a, b.shape), b)


def _min_rotation_pairs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation taking a[f] to b[f] (unit vectors, (F, 3) each) -> (F, 3, 3)."""
    v = np.cross(a, b)
    c = np.einsum("fi,fi->f", a, b)
    vx = np.zeros(b.shape[:-1] + (3, 3))
    vx[..., 0, 1], vx[..., 0, 2] = -v[..., 2], v[..., 1]
    vx[..., 1, 0], vx[..., 1, 2] = v[..., 2], -v[..., 0]
    vx[..., 2, 0], vx[..., 2, 1] = -v[..., 1], v[..., 0]
    opposite = c < -1.0 + 1e-10
    denom = np.where(opposite, 1.0, 1.0 + c)[..., None, None]
    rot = np.eye(3) + vx + vx @ vx / denom
    if np.any(opposite):
        ao = a[opposite]
        n = np.cross(ao, np.eye(3)[np.argmin(np.abs(ao), axis=1)])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        rot[opposite] = 2.0 * np.einsum("fi,fj->fij", n, n) - np.eye(3)
    return rot


def _kabsch(rest: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """Rotation R (F, 3, 3) minimising sum_c ||R rest_c - observed_fc||^2; rest (K, 3) or (F, K, 3),
    observed (F, K, 3)."""
    h = np.einsum("ki,fkj->fij" if rest.ndim == 2 else "fki,fkj->fij", rest, observed)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.transpose(0, 2, 1) @ u.transpose(0, 2, 1)))
    d = np.where(d == 0, 1.0, d)
    vt[:, 2, :] *= d[:, None]
    return vt.transpose(0, 2, 1) @ u.transpose(0, 2, 1)


# --- skeleton plumbing

def _targets(j: int, children: list[list[int]], offsets: np.ndarray,
             carriers: frozenset[int] = frozenset()) -> tuple[list[int], np.ndarray]:
    """Descendants whose direction fixes joint j's rotation, and their rest vectors from j.

    Children at (near) zero offset sit on j and say nothing about its rotation; we
    look through them to their own children (assuming their rest pose). Children that
    carry their own translation (``carriers``) say nothing either, and are skipped."""
    idx, vec = [], []
    stack = [(c, np.zeros(3)) for c in children[j] if c not in carriers]
    while stack:
        c, base = stack.pop(0)
        rest = base + offsets[c]
        if np.linalg.norm(rest) > 1e-8 * max(1.0, float(np.abs(offsets).max())):
            idx.append(c)
            vec.append(rest)
        else:
            stack.extend((g, rest) for g in children[c] if g not in carriers)
    return idx, np.asarray(vec, dtype=np.float64).reshape(-1, 3)


def _as_positions(positions: Any, n_joints: int) -> np.ndarray:
    pos = np.asarray(positions, dtype=np.float64)
    if pos.ndim == 2 and pos.shape[1] == 3 * n_joints:
        pos = to_joints(pos, n_joints)
    if pos.ndim != 3 or pos.shape[1:] != (n_joints, 3):
        raise ValueError(f"positions_to_bvh: positions must be (F, {n_joints}, 3) or "
                         f"(F, {3 * n_joints}) for a {n_joints}-joint skeleton; "
                         f"found shape {np.shape(positions)}")
    if not np.all(np.isfinite(pos)):
        raise ValueError("positions_to_bvh: positions contain NaN or inf values")
    return pos


def _children(parents: np.ndarray) -> list[list[int]]:
    children: list[list[int]] = [[] for _ in range(len(parents))]
    for j, p in enumerate(parents):
        if p >= 0:
            children[int(p)].append(j)
    return children


def _has_positions(skeleton: Any, j: int) -> bool:
    return bool((skeleton.layout()["pos_index"][j] >= 0).any())


class _Reference:
    """A reference motion seen on the written skeleton: local rotations, target directions.

    Joints are matched by name; a written joint the reference lacks has no reference (rest)."""

    def __init__(self, reference: Any, skeleton: Any, n_frames: int, first: int = 0) -> None:
        if not isinstance(reference, Motion):
            raise TypeError(f"positions_to_bvh: reference must be a Motion; found "
                            f"{type(reference).__name__}")
        rsk = reference.skeleton
        if reference.n_frames == 0:
            raise ValueError("positions_to_bvh: the reference motion has no frames")
        lay = rsk.layout()
        chans = reference.channels
        n_ref = rsk.n_joints
        glob = np.empty((n_ref, reference.n_frames, 3, 3))
        for j in range(n_ref):
            cols = lay["rot_index"][j]
            angles = np.where(cols >= 0, chans[:, np.maximum(cols, 0)], 0.0)
            local = euler_to_matrix(angles, "".join("XYZ"[a] for a in lay["rot_perm"][j]))
            p = int(rsk.parents[j])
            glob[j] = local if p < 0 else glob[p] @ local
        self.glob = glob
        self.channels, self.layout = chans, lay
        self.orders = ["".join("XYZ"[a] for a in lay["rot_perm"][j]) for j in range(n_ref)]
        self.pos = reference.positions()                         # (Fr, Jr, 3)
        self._parents_ref = np.asarray(rsk.parents)
        lookup = {n: i for i, n in enumerate(rsk.names)}
        self.index = [lookup.get(n, -1) for n in skeleton.names]
        self.parents = np.asarray(skeleton.parents)
        self.frames = np.minimum(first + np.arange(n_frames), reference.n_frames - 1)
        self.extent = max(float(np.ptp(self.pos.reshape(-1, 3), axis=0).max()), 1e-12)

    def has(self, j: int) -> bool:
        p = int(self.parents[j])
        return self.index[j] >= 0 and (p < 0 or self.index[p] >= 0)

    def _parent_glob(self, j: int) -> np.ndarray:
        p = int(self.parents[j])
        if p < 0:
            return np.broadcast_to(np.eye(3), self.glob.shape[1:])
        return self.glob[self.index[p]]

    def local(self, j: int) -> np.ndarray:
        """(F, 3, 3) local rotation of written joint j against its written parent, per frame."""
        r = self._parent_glob(j).transpose(0, 2, 1) @ self.glob[self.index[j]]
        return r[self.frames]

    def direction(self, j: int, target: int, fallback: np.ndarray) -> np.ndarray | None:
        """(F, 3) unit direction j -> target in j's own reference frame (None if unknown)."""
        t = self.index[target]
        if t < 0:
            return None
        g = self.glob[self.index[j]]
        d = np.einsum("fji,fj->fi", g, self.pos[:, t] - self.pos[:, self.index[j]])
        d, n = _normalize(d)
        d[n < _EPS] = fallback
        return d[self.frames]

    def angles(self, j: int, order: str) -> np.ndarray | None:
        """(Fr, 3) the reference's Euler angles of written joint j in ``order`` (None if it has
        another order or another parent)."""
        r = self.index[j]
        p = int(self.parents[j])
        rp = int(self._ref_parent(r))
        if r < 0 or self.orders[r] != order or (p >= 0 and self.index[p] != rp) or (p < 0 and rp >= 0):
            return None
        cols = self.layout["rot_index"][r]
        return np.where(cols >= 0, self.channels[:, np.maximum(cols, 0)], 0.0)

    def _ref_parent(self, r: int) -> int:
        return -1 if r < 0 else int(self._parents_ref[r])

    def translation(self, j: int) -> np.ndarray | None:
        """(Fr, 3) local translation of written joint j in the reference (None if unknown)."""
        if not self.has(j):
            return None
        p = int(self.parents[j])
        delta = self.pos[:, self.index[j]] - (self.pos[:, self.index[p]] if p >= 0 else 0.0)
        return np.einsum("fji,fj->fi", self._parent_glob(j), delta)


def translation_carriers(skeleton: Any, positions: Any = None, reference: Any = None) -> list[str]:
    """Joints whose position channels carry their own translation, so they fix no parent rotation.

    A joint with position channels is a carrier when it is the only child of a root (a static
    root frame above the hips, as Bandai-Namco's ``joint_Root``), or when, in ``reference``, its
    local translation differs from its OFFSET (by more than 1e-6 of the reference's extent, 1e-5
    units at least); without a reference, when in ``positions`` its distance to its parent
    departs from its rest length by more than 5% of the figure's extent.

    Args:
        skeleton: the ``Skeleton`` the positions are written on.
        positions: optional (F, J, 3) world positions on it.
        reference: optional ``Motion`` (joints matched by name), e.g. the seed or the source take.

    Returns:
        Names of the carrier joints, in file order.

    Example:
        >>> translation_carriers(read_bvh("dataset-1_walk_normal_001.bvh").skeleton)  # doctest: +SKIP
        ['Hips']
    """
    ref = reference if isinstance(reference, _Reference) else (
        None if reference is None else _Reference(reference, skeleton, 1))
    pos = None if positions is None else _as_positions(positions, skeleton.n_joints)
    return [skeleton.names[j] for j in sorted(_carriers(skeleton, pos, ref))]


def _carriers(skeleton: Any, pos: np.ndarray | None, ref: _Reference | None) -> frozenset[int]:
    parents = np.asarray(skeleton.parents)
    offsets = np.asarray(skeleton.offsets, dtype=np.float64)
    children = _children(parents)
    out = set()
    extent = None
    if pos is not None and len(pos):
        extent = max(float(np.ptp(pos.reshape(-1, 3), axis=0).max()), 1e-12)
    for j in range(len(parents)):
        p = int(parents[j])
        if p < 0 or not _has_positions(skeleton, j):
            continue
        if parents[p] < 0 and len(children[p]) == 1:
            out.add(j)          # a static root frame above the hips (with or without a reference)
        elif ref is not None and ref.has(j):
            t = ref.translation(j)
            tol = max(1e-6 * ref.extent, 1e-5)
            if float(np.abs(t - offsets[j]).max()) > tol:
                out.add(j)
        elif extent is not None:
            length = np.linalg.norm(pos[:, j] - pos[:, p], axis=-1)
            if float(np.abs(length - np.linalg.norm(offsets[j])).max()) > 0.05 * extent:
                out.add(j)
    return frozenset(out)


def positions_to_channels(positions: Any, skeleton: Any, reference: Any = None, *,
                          first_frame: int = 0, previous: Any = None,
                          carriers: Sequence[str] | None = None) -> np.ndarray:
    """Solve BVH channel values (F, C) for world positions on ``skeleton``.

    Args:
        positions: (F, J, 3) or (F, 3J) world joint positions, the skeleton's units.
        skeleton: a ``motionzoo.bvh.Skeleton`` (names, parents, offsets, channels).
        reference: optional ``Motion`` whose rotations are kept where the positions do not
            determine them (joints matched by name; its frame ``i`` goes with frame ``i`` of
            ``positions``, and frames past its end use its last frame): the rotation of a
            joint whose children all carry their own translation, of a leaf, and the twist
            of a joint with one child. None: the rest pose there (0 degrees, no twist).
        first_frame: for a take solved in parts, the frame of the whole take that
            ``positions[0]`` is (its reference frame is ``reference``'s frame ``first_frame``).
        previous: for a take solved in parts, the (C,) channels written for the frame before
            ``positions[0]``: frames past the reference's end are unwrapped on from it, so Euler
            angles stay continuous across the parts (None: the first part).
        carriers: for a take solved in parts, the joints whose translation is carried
            (:func:`translation_carriers` of the first part), so every part decides alike.

    Returns:
        float64 (F, C) channel values in file column order (positions in the
        skeleton's units, rotations in degrees), ready for ``Motion(skeleton, ...)``.

    Example:
        >>> channels = positions_to_channels(motion.positions(), motion.skeleton, motion)  # doctest: +SKIP
    """
    parents = np.asarray(skeleton.parents, dtype=np.int64)
    offsets = np.asarray(skeleton.offsets, dtype=np.float64)
    names = list(skeleton.names)
    n_joints = len(names)
    pos = _as_positions(positions, n_joints)
    n_frames = pos.shape[0]
    children = _children(parents)
    first_frame = int(first_frame)
    ref = None if reference is None else _Reference(reference, skeleton, n_frames, first_frame)
    carriers = _carriers(skeleton, pos, ref) if carriers is None else frozenset(
        names.index(n) for n in carriers)
    previous = None if previous is None else np.asarray(previous, dtype=np.float64).reshape(-1)

    layout = skeleton.layout()
    rot_index, rot_perm, pos_index = layout["rot_index"], layout["rot_perm"], layout["pos_index"]
    out = np.zeros((n_frames, int(skeleton.n_channels)), dtype=np.float64)
    glob = np.empty((n_joints, n_frames, 3, 3))
    eye = np.broadcast_to(np.eye(3), (n_frames, 3, 3))

    for j in range(n_joints):
        p = int(parents[j])
        rot_cols, pos_cols = rot_index[j], pos_index[j]
        n_rot = int((rot_cols >= 0).sum())
        parent_rot = glob[p] if p >= 0 else eye
        parent_t = parent_rot.transpose(0, 2, 1)
        targets, rest = _targets(j, children, offsets, carriers)
        base = ref.local(j) if ref is not None and ref.has(j) else None

        if n_rot == 0:
            glob[j] = parent_rot
        elif not targets:
            # nothing below fixes this rotation: keep the reference's (rest without one)
            glob[j] = parent_rot if base is None else parent_rot @ base
        else:
            rest_dir, _ = _normalize(rest)
            obs_dir, obs_len = _normalize(pos[:, targets] - pos[:, j:j + 1])
            # rank of the rest directions decides Procrustes vs a single direction
            sv = np.linalg.svd(rest_dir, compute_uv=False) if len(targets) > 1 else np.ones(1)
            if len(targets) > 1 and sv[1] > 1e-6 * sv[0]:
                # with a reference, the targets as it places them in j's frame (a zero-offset
                # joint looked through may be turned there), else their rest directions
                ref_dirs = None if base is None else [ref.direction(j, t, r)
                                                      for t, r in zip(targets, rest_dir)]
                if ref_dirs is None or any(d is None for d in ref_dirs):
                    glob[j] = _kabsch(rest_dir, obs_dir)
                else:
                    glob[j] = _kabsch(np.stack(ref_dirs, axis=1), obs_dir)
            else:
                # one direction, seen in the parent's frame: the local rotation is a pure swing,
                # from the rest pose or (keeping its twist) from the reference's local rotation
                local_dir = np.einsum("fij,fj->fi", parent_t, obs_dir[:, 0])
                ref_dir = None if base is None else ref.direction(j, targets[0], rest_dir[0])
                if ref_dir is None:
                    local = _min_rotation(rest_dir[0], local_dir)
                    keep = np.broadcast_to(np.eye(3), local.shape)
                else:
                    local = _min_rotation(np.einsum("fij,fj->fi", base, ref_dir), local_dir) @ base
                    keep = base
                # a collapsed bone (zero length) gives no direction: keep the rest / reference
                collapsed = obs_len[:, 0] < _EPS
                local[collapsed] = keep[collapsed]
                glob[j] = parent_rot @ local

        if n_rot:
            order = "".join("XYZ"[a] for a in rot_perm[j])
            prev = None if previous is None else np.where(rot_cols >= 0, previous[np.maximum(rot_cols, 0)],
                                                          0.0)
            angles = _continuous(matrix_to_euler(parent_t @ glob[j], order),
                                 None if ref is None else ref.angles(j, order), first_frame, prev)
            keep = rot_cols >= 0
            out[:, rot_cols[keep]] = angles[:, keep]
            if n_rot < 3:
                # fewer than 3 rotation channels cannot hold every rotation: carry on from
                # the rotation actually written so the joints below stay consistent
                angles[:, ~keep] = 0.0
                glob[j] = parent_rot @ euler_to_matrix(angles, order)
        if (pos_cols >= 0).any():
            delta = pos[:, j] - (pos[:, p] if p >= 0 else 0.0)
            t = np.einsum("fij,fj->fi", parent_t, delta) if p >= 0 else delta
            keep = pos_cols >= 0
            out[:, pos_cols[keep]] = t[:, keep]
    return out


def _continuous(angles: np.ndarray, ref_angles: np.ndarray | None, first: int = 0,
                previous: np.ndarray | None = None) -> np.ndarray:
    """Euler angles (F, 3) free of 360-degree jumps: on the reference's branch (each angle within
    180 degrees of the reference's, so a round trip writes the file's own values) for the frames
    it covers, and unwrapped from there on. ``angles[0]`` is frame ``first`` of the take, and
    ``previous`` (3,) the angles written for the frame before it (a take solved in parts)."""
    n = 0 if ref_angles is None else max(min(len(angles), len(ref_angles) - first), 0)
    if n == 0:
        if previous is None:
            return np.unwrap(angles, period=360.0, axis=0)
        return np.unwrap(np.concatenate([previous[None], angles]), period=360.0, axis=0)[1:]
    out = angles.copy()
    ref = ref_angles[first:first + n]
    near = ref + (angles[:n] - ref + 180.0) % 360.0 - 180.0
    # the same rotation as (a + 180, 180 - b, c + 180): take whichever lies nearer the reference's
    other = angles[:n] + np.array([180.0, 0.0, 180.0])
    other[:, 1] = 180.0 - angles[:n, 1]
    other = ref + (other - ref + 180.0) % 360.0 - 180.0
    pick = np.abs(other - ref).sum(axis=1) < np.abs(near - ref).sum(axis=1)
    out[:n] = np.where(pick[:, None], other, near)
    if len(out) > n:
        out[n - 1:] = np.unwrap(out[n - 1:], period=360.0, axis=0)
    return out


def _with_reference_rest(skeleton: Any, reference: Motion, carriers: Sequence[str]) -> Any:
    """``skeleton`` with the reference's OFFSET on the joints whose translation is carried."""
    rsk = reference.skeleton
    offsets = np.array(skeleton.offsets, dtype=np.float64)
    changed = False
    for name in carriers:
        if name in rsk.names:
            new = rsk.offsets[rsk.index(name)]
            j = skeleton.index(name)
            changed |= not np.array_equal(offsets[j], new)
            offsets[j] = new
    if not changed:
        return skeleton
    return Skeleton(skeleton.names, skeleton.parents, offsets, skeleton.channels, skeleton.end_sites)


def consensus_skeleton(skeletons: Sequence[Any]) -> Any:
    """One rig's skeleton from several files: the rest OFFSET most files give.

    Files of one rig can disagree on the OFFSET of a joint whose position channels replace it
    (Bandai-Namco's ``Hips``: 85 files say ``0 93.92 -3``, 77 hold a frame's position,
    ``0.85 93.98 -452.2``). Such offsets change no position. A frame's position includes where
    the actor stood, so the rig's rest is the offset nearest its parent (the shortest; ties go to
    the earliest file), whichever share of the files gives it: a majority vote picked the
    frame's position on the 148 training takes of the shipped presets. Other offsets are the
    first file's.

    Args:
        skeletons: ``Skeleton`` objects with the same joints (names, parents, channels).

    Returns:
        The first skeleton, with the majority OFFSET on joints that have three position channels.

    Example:
        >>> sk = consensus_skeleton([read_bvh(p).skeleton for p in paths])   # doctest: +SKIP
    """
    skeletons = list(skeletons)
    first = skeletons[0]
    same = [s for s in skeletons if s.names == first.names and s.channels == first.channels]
    pos_index = first.layout()["pos_index"]
    offsets = np.array(first.offsets, dtype=np.float64)
    for j in np.flatnonzero((pos_index >= 0).all(axis=1)):
        lengths = [float(np.linalg.norm(np.round(s.offsets[j], 6))) for s in same]
        offsets[j] = same[int(np.argmin(lengths))].offsets[j]   # argmin: the earliest of ties
    if np.array_equal(offsets, first.offsets):
        return first
    return Skeleton(first.names, first.parents, offsets, first.channels, first.end_sites)


def positions_to_bvh(
    positions: Any,
    skeleton: Any,
    path: str | os.PathLike | None = None,
    *,
    frame_time: float | None = None,
    precision: int = 6,
    reference: Any = None,
) -> Any:
    """Write world joint positions as a BVH file of joint rotations on ``skeleton``.

    Args:
        positions: (F, J, 3) or (F, 3J) world positions in the skeleton's units
            (e.g. ``generate(...)`` output, de-normalised), joints in file order.
        skeleton: a ``motionzoo.bvh.Skeleton``, or a ``Motion`` (its skeleton and,
            unless ``frame_time`` is given, its frame time are used; it is also the
            ``reference`` unless one is given).
        path: where to write (atomically, via ``write_bvh``); ``None`` writes nothing.
        frame_time: seconds per frame; default the Motion's, else 1/120.
        precision: decimals written per value (6 keeps the round trip within
            ~1e-6 of the skeleton's units).
        reference: a ``Motion`` (the seed, or the take the positions came from) whose
            rotations are kept where the positions do not determine them, and whose OFFSET
            is written for joints that carry their own translation (see
            :func:`positions_to_channels`). ``False``: none, even when ``skeleton`` is a Motion.

    Returns:
        The ``motionzoo.bvh.Motion`` written.

    Raises:
        ValueError: positions of the wrong shape or non-finite, or ``frame_time <= 0``.

    Example:
        >>> frames = motionzoo.generate(model, seed, 400, normalizer=ds.normalizer)  # doctest: +SKIP
        >>> positions_to_bvh(frames[0], ds.skeleton, "gen.bvh", frame_time=1 / ds.fps)  # doctest: +SKIP
    """
    if isinstance(skeleton, Motion):
        if frame_time is None:
            frame_time = skeleton.frame_time
        if reference is None:
            reference = skeleton
        skeleton = skeleton.skeleton
    if reference is False:
        reference = None
    if frame_time is None:
        frame_time = 1.0 / 120.0
    if not (float(frame_time) > 0):
        raise ValueError(f"positions_to_bvh: frame_time must be > 0 seconds; found {frame_time!r}")
    channels = positions_to_channels(positions, skeleton, reference)
    if reference is not None:
        carriers = translation_carriers(skeleton, positions, reference)
        skeleton = _with_reference_rest(skeleton, reference, carriers)
    motion = Motion(skeleton, channels, float(frame_time))
    if path is not None:
        write_bvh(path, motion, precision=precision)
    return motion
