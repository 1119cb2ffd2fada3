"""Retargeting by bone directions: a take of one rig as the motion of another rig's skeleton.

A model carries the skeleton it was trained on (a preset: Bandai-Namco's 22 joints), and a seed
of another rig (CMU, Mixamo, LAFAN1) has other joints, other proportions and other units. The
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
  have in a ``reference`` take of the target rig, turned as the take's pelvis and chest turn,
  since rigs place their hip and shoulder joints differently;
- target joints above the pelvis (Bandai-Namco's static ``joint_Root``) stay at their rest
  position;
- joint rotations on the target skeleton are fitted to those positions
  (:func:`motionzoo.bvh.positions_to_bvh`), exactly, since every bone has the target's length.

The result has the target's bones and the take's poses, stride and timing: what a model trained
on the target rig can continue. It is not a full retargeting with contacts (feet may slide where
the rigs' proportions differ) or the fingers a target lacks.

Example:
    >>> model = motionzoo.load("lstm3_long_small")                     # doctest: +SKIP
    >>> seed = retarget(read_bvh("cmu_walk.bvh"), model)              # doctest: +SKIP
    >>> motion = motionzoo.generate(model, seed, 400)                  # doctest: +SKIP
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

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
    """``(counterparts, pelvis, the pelvis and its ancestors, target joints left uncovered)``."""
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
    return corr, first, above, [skeleton.names[j] for j, c in enumerate(corr) if c is None and j not in above]


def can_retarget(source: Sequence[str], skeleton: Any) -> bool:
    """Whether a take with joints ``source`` can be carried over to ``skeleton`` by
    :func:`retarget`: every joint below its pelvis has a counterpart by canonical name."""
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


def _girdles(skeleton: Any, canonical: list[str]) -> list[tuple[int, int, int, int]]:
    """``(joint, left child, right child, middle child)`` of the joints where the limbs branch
    off (the pelvis: thighs and spine; the chest: clavicles and neck), by canonical name."""
    out = []
    parents = np.asarray(skeleton.parents)
    for b in range(skeleton.n_joints):
        kids = [int(k) for k in np.flatnonzero(parents == b)]
        left = [k for k in kids if canonical[k].startswith("Left")]
        right = [k for k in kids if canonical[k].startswith("Right")]
        middle = [k for k in kids if k not in left and k not in right]
        if len(left) == len(right) == len(middle) == 1:
            out.append((b, left[0], right[0], middle[0]))
    return out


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


def _girdle_shapes(reference: Any, girdles: list) -> dict[int, np.ndarray]:
    """Per child of a girdle, the direction of its bone in the girdle's frame, averaged over the
    reference take's frames (the target rig's own shape of its pelvis and shoulders)."""
    P = reference.positions()
    shapes = {}
    for b, *kids in girdles:
        R = _frames(P, b, *kids)
        for k in kids:
            d = P[:, k] - P[:, b]
            d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
            local = np.einsum("fij,fi->fj", R, d)   # R^T d, frame by frame
            mean = local.mean(axis=0)
            shapes[k] = mean / max(float(np.linalg.norm(mean)), 1e-12)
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
        motion: the take, a :class:`~motionzoo.bvh.Motion` (e.g. ``read_bvh(path)``).
        target: the rig to carry it to: a :class:`~motionzoo.bvh.Skeleton`, or a model carrying
            conventions (its skeleton and up axis; its ``reference_clip`` as ``reference``:
            ``motionzoo.load`` gives a preset its shipped clip, a run its first held-out take).
        up_axis: the take's up axis: ``"auto"`` (detected from its skeleton), ``"y"``, ``"z"``...
        target_up: the up axis of the target's motion (default the model's, else ``"y"``).
        reference: a take on the target skeleton (a preset's seed clip, a training take),
            standing along ``target_up``: the bones where the limbs branch off (pelvis to thighs
            and spine, chest to clavicles and neck) then keep its shape, turned with the take's
            pelvis and chest, instead of the take's rig's (CMU's hips sit lower and closer
            together: a Bandai-Namco preset seeded with them crouches). None: every bone follows
            the take's direction.
        where: the take's name in messages (default ``"the take"``).

    Returns:
        A Motion on the target skeleton at the take's frame time, standing along ``target_up``.

    Raises:
        RetargetError: a joint of the skeleton below its pelvis has no counterpart in the take
            (the families' names do not cover it), or either rig has no legs to scale by.
    """
    from motionzoo.bvh import positions_to_bvh
    from motionzoo.bvh.axes import resolve_up_axis, rotate_positions, up_rotation
    from motionzoo.bvh.compare import rest_positions

    skeleton, model_up, model_reference = _model_target(target)
    target_up = target_up or model_up or "y"
    reference = model_reference if reference is None else reference
    where = where or "the take"
    src = motion.skeleton
    corr, first, above, missing = _coverage(src.names, skeleton)
    parents = np.asarray(skeleton.parents)
    canonical = _canonical(skeleton.names, "the skeleton")
    if first is None:
        raise RetargetError(f"retarget: {where} ({src.n_joints} joints) has no joint that corresponds to "
                            f"one of the skeleton's ({skeleton.n_joints}: {', '.join(skeleton.names[:4])}, "
                            f"...) under the known families' names (CMU, Mixamo, Bandai-Namco, LAFAN1)")
    if missing:
        raise RetargetError(
            f"retarget: {where} has no counterpart for {len(missing)} joint(s) of the skeleton "
            f"({', '.join(missing[:6])}{', ...' if len(missing) > 6 else ''}) under the known "
            f"families' names (CMU, Mixamo, Bandai-Namco, LAFAN1): the rigs do not cover each other")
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
    girdles = [g for g in _girdles(skeleton, canonical) if all(corr[j] is not None for j in g)]
    shaped: dict[int, np.ndarray] = {}   # child -> its bone's direction, per frame
    if reference is not None and girdles:
        shapes = _girdle_shapes(reference, girdles)
        for b, left, right, middle in girdles:
            sides = _apart(positions, skeleton, corr, left, right)
            R = _frames(positions, corr[b], corr[sides[0]], corr[sides[1]], corr[middle])
            for k in (left, right, middle):
                shaped[k] = R @ shapes[k]
    out = np.empty((positions.shape[0], skeleton.n_joints, 3))
    for j in range(skeleton.n_joints):   # parents first: each joint from its parent
        p = int(parents[j])
        if j == first:
            out[:, j] = positions[:, corr[j]] * (scale_tgt / scale_src)
        elif j in above:
            out[:, j] = rest[j]
        elif corr[p] is None:   # beside the pelvis under a static root: held at its rest place
            out[:, j] = out[:, p] + skeleton.offsets[j]
        elif j in shaped:
            out[:, j] = out[:, p] + lengths[j] * shaped[j]
        else:
            along = positions[:, corr[j]] - positions[:, corr[p]]
            norm = np.linalg.norm(along, axis=1, keepdims=True)
            offset = np.asarray(skeleton.offsets[j], dtype=np.float64)
            rest_dir = offset / max(float(np.linalg.norm(offset)), 1e-12)
            unit = np.where(norm > 1e-9, along / np.maximum(norm, 1e-12), rest_dir)
            out[:, j] = out[:, p] + lengths[j] * unit
    # the reference: where its joints carry translation, so do these (bones as long as its)
    return positions_to_bvh(out, skeleton, frame_time=motion.frame_time,
                            reference=False if reference is None else reference)
