"""Retargeting by bone directions: a take of one rig as the motion of another rig's skeleton.

A model carries the skeleton it was trained on (a preset: Bandai-Namco's 22 joints), and a seed
of another rig (CMU, Mixamo, LAFAN1, Unreal Engine) has other joints, other proportions and other units. The
joints of the known naming families correspond through their canonical names (the ``"auto"``
joint map, :mod:`motionzoo.data.joint_map`), so a take can be carried over to the model's
skeleton, frame by frame:

- the take is turned into the target's up axis (detected from its own skeleton, as a seed is);
- the first joint of the target that has a counterpart (the pelvis) follows the counterpart's
  path, scaled by the ratio of the two rigs' leg lengths (rest offsets from the thigh to the
  ankle), which also converts the units;
- every other joint with a counterpart sits at its parent plus its own bone length along the
  direction the take's corresponding bone points in that frame (the take's joints between two
  counterparts, such as CMU's ``LHipJoint``, drop out of the direction); where the limbs branch
  off (pelvis to thighs and spine, chest to clavicles and neck) the bones keep the shape they
  have in a ``reference`` take of the target rig (else in its rest pose: the same shape where
  the girdle's bones hang from one joint), turned as the take's pelvis and chest turn, since
  rigs place their hip and shoulder joints differently;
- target joints above the pelvis (Bandai-Namco's static ``joint_Root``) stay at their rest
  position;
- target joints the take's rig lacks: one between two joints it has (a CMU target's
  ``LHipJoint``, ``LowerBack``, ``LowerNeck`` for a Bandai-Namco take) moves with them as a rigid
  piece of the target's rest pose; one with nothing below it that the take has (CMU's fingers,
  the toes of a rig without them) keeps the angle to its parent's bone and the figure's heading
  that the ``reference`` take (else the rest pose) holds it at;
- joint rotations on the target skeleton are fitted to those positions
  (:func:`motionzoo.bvh.positions_to_bvh`), exactly, since every bone has the target's length.

The result has the target's bones and the take's poses, stride and timing: what a model trained
on the target rig can continue. It is not a full retargeting with contacts (feet may slide where
the rigs' proportions differ), and joints the take lacks do not move on their own.

Example:
    >>> model = motionzoo.load("lstm3_long_small")                     # doctest: +SKIP
    >>> seed = retarget(read_bvh("cmu_walk.bvh"), model)              # doctest: +SKIP
    >>> motion = motionzoo.generate(model, seed, 400)                  # doctest: +SKIP
"""
from __future__ import annotations

import os
import warnings
from typing import Any, Sequence

import numpy as np

from motionzoo.bvh.ik import _min_rotation
from motionzoo.data.joint_map import KNOWN_FAMILIES

__all__ = ["RetargetError", "can_retarget", "retarget", "retarget_joints"]

# the leg chain whose length scales the path: thigh -> knee -> ankle, either side
_LEGS = (("LeftUpLeg", "LeftLeg", "LeftFoot"), ("RightUpLeg", "RightLeg", "RightFoot"))


class RetargetError(ValueError):
    """A take cannot be carried over to a skeleton: joints without counterparts, no legs."""


def _canonical(names: Sequence[str], where: str) -> list[str]:
    from motionzoo.data.joint_map import resolve_joint_map

    return resolve_joint_map("auto").rename(list(names), where)[0]


def retarget_joints(source: Sequence[str], target: Sequence[str]) -> list[int | None]:
    """Per joint of ``target``, the index of its counterpart in ``source`` (by the known
    families' canonical names), or None.

    Example:
        >>> retarget_joints(["Hips", "LHipJoint", "LeftHip"], ["joint_Root", "Hips", "UpperLeg_L"])
        [None, 0, 2]
    """
    index = {n: j for j, n in enumerate(_canonical(source, "the take"))}
    return [index.get(n) for n in _canonical(target, "the skeleton")]


def _coverage(source: Sequence[str], skeleton: Any) -> tuple[list, int | None, set, list[str]]:
    """``(counterparts, pelvis, the pelvis and its ancestors, target joints that cannot be
    placed)``: a joint without a counterpart is placed where it lies on one chain between
    joints with counterparts, or, with nothing below it that has one, at its angle to its
    parent's bone (:func:`_uncovered`); one that branches (a chest the take lacks) cannot."""
    corr = retarget_joints(source, skeleton.names)
    canonical = _canonical(skeleton.names, "the skeleton")
    parents = np.asarray(skeleton.parents)
    # the pelvis: "Hips" where both have it (a static root above it, as Bandai-Namco's joint_Root,
    # stays at rest even where the take has one), else the first joint with a counterpart
    first = next((j for j, c in enumerate(corr) if c is not None and canonical[j] == "Hips"),
                 next((j for j, c in enumerate(corr) if c is not None), None))
    if first is None:
        return corr, None, set(), list(skeleton.names)
    above = {first}   # the pelvis and its ancestors: no direction needed
    p = parents[first]
    while p >= 0:
        above.add(int(p))
        p = parents[p]
    refused = _uncovered(skeleton, corr, first, above)[2]
    return corr, first, above, [skeleton.names[j] for j in refused]


def _uncovered(skeleton: Any, corr: list, first: int, above: set) -> tuple[dict, list[int], list[int]]:
    """The target joints below the pelvis without a counterpart, by how they are placed:
    ``(chains, leaves, refused)``. ``chains`` maps a joint with a counterpart whose parent has
    none to ``(anchor, members)``: its nearest ancestor with one and the joints between (CMU's
    ``LHipJoint``, ``LowerBack``, ``LowerNeck``), carried as one rigid piece along the take's
    anchor-to-joint direction. ``leaves``: joints with no counterpart anywhere below (CMU's
    fingers, toes a take lacks), kept at their angle to their parent's bone (:func:`_leaf_shapes`).
    ``refused``: joints without one that branch into several parts that have one."""
    parents = np.asarray(skeleton.parents)
    n = skeleton.n_joints
    below: list[set[int]] = [set() for _ in range(n)]   # covered joints reached through uncovered ones
    for j in range(n - 1, -1, -1):   # children after parents: fold upwards
        if corr[j] is not None:
            below[j] = {j}
        p = int(parents[j])
        if p >= 0 and corr[p] is None:
            below[p] |= below[j]
    chains, leaves, refused = {}, [], []
    for j in range(n):
        if corr[j] is not None or j in above or j == first or int(parents[j]) in above - {first}:
            continue
        if not below[j]:
            leaves.append(j)
        elif len(below[j]) > 1:
            refused.append(j)
    for c in range(n):
        p = int(parents[c])
        if corr[c] is None or p < 0 or corr[p] is not None or p in above:
            continue
        members, a = [], p
        while a >= 0 and corr[a] is None and a not in above:
            members.append(a)
            a = int(parents[a])
        if a >= 0 and corr[a] is not None and not any(m in refused for m in members):
            chains[c] = (a, members[::-1])
        else:   # hung from a static root the take has no counterpart of
            refused += [m for m in members if m not in refused]
    return chains, leaves, sorted(refused)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def can_retarget(source: Sequence[str], skeleton: Any) -> bool:
    """Whether a take with joints ``source`` can be carried over to ``skeleton`` by
    :func:`retarget`: the families' names match its pelvis, and every joint below it without a
    counterpart lies on one chain (or ends one) rather than branching."""
    try:
        _, first, _, missing = _coverage(source, skeleton)
    except ValueError:   # names the maps cannot take apart
        return False
    return first is not None and not missing


def _bone_lengths(skeleton: Any, positions: np.ndarray | None = None) -> np.ndarray:
    """Per joint, the length of the bone from its parent (0 for a root): the median over the
    frames of ``positions`` where given (a joint's translation channels may set it), else its
    OFFSET's."""
    from motionzoo.metrics import bone_joints, bone_lengths

    lengths = skeleton.bone_lengths()
    if positions is not None:
        lengths[bone_joints(skeleton.parents)] = np.median(bone_lengths(positions, skeleton.parents), axis=0)
    return lengths


def _leg_length(lengths: np.ndarray, canonical: list[str]) -> float:
    """Thigh plus shin (the knee's and the ankle's bones), averaged over the sides that have
    them (0: none)."""
    index = {n: j for j, n in enumerate(canonical)}
    legs = [lengths[index[b]] + lengths[index[c]] for a, b, c in _LEGS if all(n in index for n in (a, b, c))]
    return float(np.mean(legs)) if legs else 0.0


def _girdles(skeleton: Any, canonical: list[str],
             corr: list | None = None) -> list[tuple[int, int, int, int]]:
    """``(joint, left, right, middle)`` of the joints where the limbs branch off (the pelvis:
    thighs and spine; the chest: clavicles and neck), by canonical name. With ``corr`` (the
    counterparts), a child without one stands for the first joint below it that has one (CMU's
    ``LHipJoint`` for its thigh)."""
    out = []
    parents = np.asarray(skeleton.parents)
    for b in range(skeleton.n_joints):
        kids = [int(k) for k in np.flatnonzero(parents == b)]
        left = [k for k in kids if canonical[k].startswith("Left")]
        right = [k for k in kids if canonical[k].startswith("Right")]
        middle = [k for k in kids if k not in left and k not in right]
        if len(left) == len(right) == len(middle) == 1:
            ends = [_covered_end(k, parents, corr) for k in (left[0], right[0], middle[0])]
            if None not in ends:
                out.append((b, *ends))
    return out


def _covered_end(k: int, parents: np.ndarray, corr: list | None) -> int | None:
    """``k``, or without a counterpart the one joint below it on a single chain that has one."""
    while corr is not None and corr[k] is None:
        kids = np.flatnonzero(parents == k)
        if len(kids) != 1:
            return None
        k = int(kids[0])
    return k


def _frames(P: np.ndarray, b: int, left: int, right: int, middle: int) -> np.ndarray:
    """(F, 3, 3) orthonormal frames of a girdle: columns left-right, along the middle child, and
    their cross product."""
    lat = P[:, left] - P[:, right]
    lat /= np.maximum(np.linalg.norm(lat, axis=1, keepdims=True), 1e-12)
    cen = P[:, middle] - P[:, b]
    cen -= np.sum(cen * lat, axis=1, keepdims=True) * lat
    cen /= np.maximum(np.linalg.norm(cen, axis=1, keepdims=True), 1e-12)
    return np.stack([lat, cen, np.cross(lat, cen)], axis=-1)


def _apart(P: np.ndarray, skeleton: Any, corr: list, left: int, right: int) -> tuple[int, int]:
    """The first pair down the two sides of a girdle whose counterparts in the take are apart
    (CMU's clavicle joints sit on one point of the chest: its upper arms then give the side)."""
    parents = np.asarray(skeleton.parents)
    for _ in range(4):
        gap = np.linalg.norm(P[:, corr[left]] - P[:, corr[right]], axis=1)
        if np.median(gap) > 1e-6 * max(float(np.abs(P).max()), 1.0):
            return left, right
        down = [[int(k) for k in np.flatnonzero(parents == j) if corr[k] is not None] for j in (left, right)]
        if len(down[0]) != 1 or len(down[1]) != 1:
            break
        left, right = down[0][0], down[1][0]
    return left, right


def _girdle_shapes(P: np.ndarray, skeleton: Any, girdles: list) -> dict[int, np.ndarray]:
    """Per child of a girdle, the direction of its bone in the girdle's frame, averaged over the
    frames of ``P``, positions on ``skeleton`` (the target rig's own shape of its pelvis and
    shoulders: a take of it, or its rest pose, which holds the same shape where the girdle's
    bones hang from one joint)."""
    shapes = {}
    identity = list(range(skeleton.n_joints))
    for b, left, right, middle in girdles:
        kids = (left, right, middle)
        R = _frames(P, b, *_apart(P, skeleton, identity, left, right), middle)
        for k in kids:
            d = P[:, k] - P[:, b]
            d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
            local = np.einsum("fij,fi->fj", R, d)   # R^T d, frame by frame
            mean = local.mean(axis=0)
            shapes[k] = mean / max(float(np.linalg.norm(mean)), 1e-12)
    return shapes


def _bone_frames(P: np.ndarray, parents: np.ndarray, p: int, first: int, canonical: list[str],
                 up: str, child: int | None = None) -> np.ndarray:
    """(F, 3, 3) frames of joint ``p``'s rotation in positions ``P``: columns along its bone to
    ``child`` (a child the take has: an upper arm's elbow for its twist bone), else along the
    bone that ends at ``p`` (a foot's shin for its toes), the figure's heading (normal to its
    thighs' line and the up axis) made normal to it, and their cross product; the pelvis (or a
    bone of no length up to it): heading, up, left. The joints below ``p`` that the take lacks
    keep their place in it."""
    axis = np.eye(3)["xyz".index(up)]
    q = p
    while child is None and q != first and np.linalg.norm(P[:, q] - P[:, parents[q]], axis=-1).max() < 1e-9:
        q = int(parents[q])
    index = {n: j for j, n in enumerate(canonical)}
    lat = (P[:, index["LeftUpLeg"]] - P[:, index["RightUpLeg"]]
           if "LeftUpLeg" in index and "RightUpLeg" in index
           else np.broadcast_to(np.eye(3)[0], P[:, 0].shape))
    ahead = _unit(np.cross(lat, axis))
    if child is not None:
        along = _unit(P[:, child] - P[:, p])
    else:
        along = axis if q == first else _unit(P[:, q] - P[:, parents[q]])
    side = ahead - np.sum(ahead * along, axis=-1, keepdims=True) * along
    lost = np.linalg.norm(side, axis=-1) < 1e-6   # the bone along the heading: the up axis instead
    side[lost] = (axis - np.sum(axis * along, axis=-1, keepdims=True) * along)[lost]
    side = _unit(side)
    return np.stack(np.broadcast_arrays(along, side, np.cross(along, side)), axis=-1)


def _placed_child(p: int, skeleton: Any, leaves: Sequence[int]) -> int | None:
    """A child of ``p`` that is not one of ``leaves`` and lies away from it (its bone then turns
    ``p``'s leaves with it), or None."""
    offsets = np.asarray(skeleton.offsets)
    kids = [int(k) for k in np.flatnonzero(np.asarray(skeleton.parents) == p)
            if k not in leaves and np.linalg.norm(offsets[k]) > 1e-9]
    return kids[0] if kids else None


def _leaf_shapes(leaves: list[int], skeleton: Any, first: int, canonical: list[str], up: str,
                 reference: Any) -> dict[int, np.ndarray]:
    """Per joint the take lacks (with nothing below it that it has), its direction from its
    parent in the parent's bone frame (:func:`_bone_frames`): averaged over a reference take's
    frames (a foot's toes point ahead as the rig's own takes have them), else the rest pose's."""
    from motionzoo.bvh.compare import rest_positions

    P = rest_positions(skeleton)[None] if reference is None else reference.positions()
    parents = np.asarray(skeleton.parents)
    shapes = {}
    for j in leaves:
        p = int(parents[j])
        d = P[:, j] - P[:, p]
        keep = np.linalg.norm(d, axis=-1) > 1e-9
        if not keep.any():
            shapes[j] = np.zeros(3)
            continue
        F = _bone_frames(P, parents, p, first, canonical, up, _placed_child(p, skeleton, leaves))
        local = np.einsum("fij,fi->fj", F[keep], _unit(d[keep])).mean(axis=0)
        shapes[j] = local / max(float(np.linalg.norm(local)), 1e-12)
    return shapes


def _model_target(target: Any) -> tuple[Any, str | None, Any]:
    """``(skeleton, up axis, reference take)`` of a Skeleton, or of a model carrying conventions
    (a preset's reference: the seed clip it ships)."""
    conv = getattr(target, "conventions", None)
    if conv is None:
        return target, None, None
    if getattr(conv, "skeleton", None) is None:
        raise RetargetError("retarget: the model carries no skeleton to carry the take over to")
    clip = getattr(target, "reference_clip", None)   # a preset's or a run's (motionzoo.load)
    if clip is None:
        return conv.skeleton, conv.up_axis, None
    from motionzoo.bvh import BVHError, read_bvh

    try:
        reference = read_bvh(clip)
    except (BVHError, OSError):   # moved or changed since: directions only
        return conv.skeleton, conv.up_axis, None
    if list(reference.skeleton.names) != list(conv.skeleton.names):   # a take renamed by a map
        reference = None
    return conv.skeleton, conv.up_axis, reference


def retarget(motion: Any, target: Any, *, up_axis: str = "auto", target_up: str | None = None,
             reference: Any = None, where: str | None = None) -> Any:
    """``motion`` (a take of another rig) as a :class:`~motionzoo.bvh.Motion` on ``target``'s
    skeleton.

    Args:
        motion: the take: a :class:`~motionzoo.bvh.Motion` (e.g. ``read_bvh(path)[120:360]``) or
            the path of a BVH file.
        target: the rig to carry it to: a :class:`~motionzoo.bvh.Skeleton`, or a model carrying
            conventions (its skeleton and up axis; its ``reference_clip`` as ``reference``:
            ``motionzoo.load`` gives a preset its shipped clip, a run its first held-out take).
        up_axis: the take's up axis: ``"auto"`` (detected from its skeleton), ``"y"``, ``"z"``...
        target_up: the up axis of the target's motion (default the model's, else ``"y"``).
        reference: a take on the target skeleton (a preset's seed clip, a training take),
            standing along ``target_up``: the bones where the limbs branch off (pelvis to thighs
            and spine, chest to clavicles and neck) keep its shape, turned with the take's
            pelvis and chest, instead of the take's rig's (CMU's hips sit lower and closer
            together: a Bandai-Namco preset seeded with them crouches), and joints the take
            lacks its angles. None: the model's ``reference_clip``, else the target skeleton's
            rest pose, which has the same girdles (a model fitted in Python has no clip).
            False: every bone follows the take's direction (the take's rig's girdles).
        where: the take's name in messages (default ``"the take"``).

    Returns:
        A Motion on the target skeleton at the take's frame time, standing along ``target_up``.

    Joints of the skeleton that the take's rig lacks are placed too: one between two joints
    it has (CMU's ``LHipJoint``, ``LowerBack``, ``LowerNeck``) moves with them as one rigid piece
    of the skeleton's rest pose; one with nothing below it that the take has (fingers, or toes of
    a rig without them) keeps the angle to its parent's bone (and the figure's heading) that the
    reference take, else the rest pose, gives it, with a warning naming them.

    Raises:
        RetargetError: a joint of the skeleton below its pelvis has no counterpart in the take
            and branches into parts that have one (a chest the take lacks: where its neck and
            arms would hang is unknown), or either rig has no legs to scale by.
    """
    from motionzoo.bvh import positions_to_bvh
    from motionzoo.bvh.axes import resolve_up_axis, rotate_positions, up_rotation
    from motionzoo.bvh.compare import rest_positions

    skeleton, model_up, model_reference = _model_target(target)
    target_up = target_up or model_up or "y"
    directions_only = reference is False
    reference = (model_reference if reference is None else reference) if not directions_only else None
    if isinstance(motion, (str, os.PathLike)):
        from motionzoo.bvh import read_bvh

        where = where or str(motion)
        motion = read_bvh(motion)
    where = where or "the take"
    src = motion.skeleton
    corr, first, above, missing = _coverage(src.names, skeleton)
    parents = np.asarray(skeleton.parents)
    canonical = _canonical(skeleton.names, "the skeleton")
    if first is None:
        raise RetargetError(f"retarget: {where} ({src.n_joints} joints) has no joint that corresponds to "
                            f"one of the skeleton's ({skeleton.n_joints}: {', '.join(skeleton.names[:4])}, "
                            f"...) under the known families' names ({KNOWN_FAMILIES})")
    if missing:
        raise RetargetError(
            f"retarget: {where} has no counterpart for {len(missing)} joint(s) of the skeleton "
            f"({', '.join(missing[:6])}{', ...' if len(missing) > 6 else ''}) under the known "
            f"families' names ({KNOWN_FAMILIES}): the rigs do not cover each other")
    if reference is not None and list(reference.skeleton.names) != list(skeleton.names):
        raise RetargetError(f"retarget: reference= must be a take on the skeleton (its joints, in "
                            f"order); it has {reference.skeleton.n_joints} joints")
    positions = motion.positions()
    ref = None if reference is None else reference.positions()
    # the bones: the target's as its reference take has them (else its OFFSETs), the take's as
    # its frames do; the path is scaled by the ratio of the legs
    lengths = _bone_lengths(skeleton, ref)
    scale_src = _leg_length(_bone_lengths(src, positions), _canonical(src.names, where))
    scale_tgt = _leg_length(lengths, canonical)
    if not (scale_src > 0 and scale_tgt > 0):
        raise RetargetError(f"retarget: {where} or the skeleton has no thigh-knee-ankle chain "
                            f"(LeftUpLeg, LeftLeg, LeftFoot or the right ones, by canonical name) to "
                            f"scale the path by")
    up = resolve_up_axis(up_axis, positions, src.parents, src.names, target=target_up,
                         label=f"retarget: {where}")
    positions = rotate_positions(positions, up_rotation(up, target_up))
    rest = rest_positions(skeleton)
    chains, leaves, _ = _uncovered(skeleton, corr, first, above)
    members = {m: c for c, (_, ms) in chains.items() for m in ms}   # joint -> the chain's end
    girdles = [g for g in _girdles(skeleton, canonical, corr) if all(corr[j] is not None for j in g)]
    shaped: dict[int, np.ndarray] = {}   # child (or a chain's end) -> its direction, per frame
    if girdles and not directions_only:
        shapes = (_girdle_shapes(rest[None], skeleton, girdles) if reference is None else
                  _girdle_shapes(reference.positions(), reference.skeleton, girdles))
        for b, left, right, middle in girdles:
            sides = _apart(positions, skeleton, corr, left, right)
            R = _frames(positions, corr[b], corr[sides[0]], corr[sides[1]], corr[middle])
            for k in (left, right, middle):
                shaped[k] = R @ shapes[k]
    leaf_shapes = _leaf_shapes(leaves, skeleton, first, canonical, target_up, reference)
    if leaves:
        names = ", ".join(skeleton.names[j] for j in leaves)
        held = "the rest pose" if reference is None else "the rig's reference take"
        warnings.warn(f"retarget: {where} has no counterpart for {names}: placed at the angle to "
                      f"their parent's bone that {held} holds them at", stacklevel=2)
    out = np.empty((positions.shape[0], skeleton.n_joints, 3))
    pelvis = positions[:, corr[first]] * (scale_tgt / scale_src)
    # the path goes where the target's file can carry it: the pelvis, or where it has no position
    # channels (Unreal's mannequins: a root that carries the motion) its nearest ancestor that has
    carried = {first}
    carrier = first
    while carrier >= 0 and not any(c.endswith("position") for c in skeleton.channels[carrier]):
        carrier = int(parents[carrier])
        carried.add(carrier)
    if carrier < 0:   # no joint can move: the pelvis alone, as before
        carried = {first}
    turns: dict[int, np.ndarray] = {}   # chain end -> the rigid turn of its chain, per frame
    for j in range(skeleton.n_joints):   # parents first: each joint from its parent
        p = int(parents[j])
        if j in carried:   # the pelvis, and the joints up to the one its path is written on
            out[:, j] = pelvis + (rest[j] - rest[first])
        elif j in above:
            out[:, j] = rest[j]
        elif j in leaves:   # after the others: their frames need both thighs
            continue
        elif p in above and p != first and None in (corr[p], corr[j]):
            out[:, j] = out[:, p] + skeleton.offsets[j]   # beside the pelvis under a static root: at rest
        elif j in members or j in chains:   # a piece between joints with counterparts: rigid
            c = members.get(j, j)
            a = chains[c][0]
            if c not in turns:
                along = shaped[c] if c in shaped else _unit(positions[:, corr[c]] - positions[:, corr[a]])
                turns[c] = _min_rotation(_unit(rest[c] - rest[a]), along)
            out[:, j] = out[:, a] + turns[c] @ (rest[j] - rest[a])
        elif j in shaped:
            out[:, j] = out[:, p] + lengths[j] * shaped[j]
        else:
            along = positions[:, corr[j]] - positions[:, corr[p]]
            norm = np.linalg.norm(along, axis=1, keepdims=True)
            offset = np.asarray(skeleton.offsets[j], dtype=np.float64)
            rest_dir = offset / max(float(np.linalg.norm(offset)), 1e-12)
            unit = np.where(norm > 1e-9, along / np.maximum(norm, 1e-12), rest_dir)
            out[:, j] = out[:, p] + lengths[j] * unit
    for j in leaves:   # parents first here too: a leaf's parent is placed, or a leaf before it
        p = int(parents[j])
        frames = _bone_frames(out, parents, p, first, canonical, target_up,
                              _placed_child(p, skeleton, leaves))
        out[:, j] = out[:, p] + lengths[j] * np.einsum("fij,j->fi", frames, leaf_shapes[j])
    # the reference: where its joints carry translation, so do these (bones as long as its)
    return positions_to_bvh(out, skeleton, frame_time=motion.frame_time,
                            reference=False if reference is None else reference)
