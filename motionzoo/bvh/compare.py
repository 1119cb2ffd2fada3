"""Whether a seed's skeleton is the model's: the same hierarchy, bones of the same length.

A seed with the model's joint names can still be another rig: Spine and Chest swapped, or a
take in metres for a centimetre model. Generation then runs, and the figure explodes within
a few frames. :func:`check_seed_skeleton` compares the two rest poses by joint name before
anything is generated.

- Parents are compared by name (the nearest ancestor the model keeps, so a model trained on a
  subset of the joints accepts the full rig).
- Bones are the links of constant length over the seed's frames (or, without frames, the
  links whose child has no position channels): a link whose child carries its own
  translation (Bandai-Namco's ``Hips`` under ``joint_Root``) is not a bone.
- One factor for every bone (metres against centimetres) is refused, naming the factor.
- Other people on the same rig pass: Bandai-Namco's actors share one skeleton, CMU's
  subjects differ by body size, so bones off by more than ``warn_ratio`` only warn.

Example:
    >>> import numpy as np
    >>> from motionzoo.bvh import Skeleton
    >>> rot = ("Zrotation", "Xrotation", "Yrotation")
    >>> cm = Skeleton(["Hips", "Spine", "Head"], [-1, 0, 1],
    ...               [[0, 0, 0], [0, 20, 0], [0, 30, 0]], [rot] * 3)
    >>> m = Skeleton(cm.names, cm.parents, cm.offsets / 100, cm.channels)
    >>> try:
    ...     check_seed_skeleton(cm, m, "walk.bvh")
    ... except ValueError as error:
    ...     print(str(error).split(":")[1].strip())
    every bone is 0.01x the model's (2 bones)
"""
from __future__ import annotations

import warnings
from typing import Any

import numpy as np

__all__ = ["check_seed_skeleton", "rest_positions"]

# a bone counts when its rest length is above this share of the figure's extent
_MIN_BONE = 1e-3
# all bones within this relative spread of one factor: a change of units, not a body
_UNIFORM = 0.02
# every bone more than this factor longer (or shorter) than the model's: another unit, not a build
_OTHER_UNITS = 2.0


def rest_positions(skeleton: Any) -> np.ndarray:
    """(J, 3) joint positions in the rest pose (OFFSETs summed along the chain)."""
    offsets = np.asarray(skeleton.offsets, dtype=np.float64)
    out = np.zeros_like(offsets)
    for j, p in enumerate(np.asarray(skeleton.parents)):   # parents precede children
        out[j] = offsets[j] + (out[p] if p >= 0 else 0.0)
    return out


def _translations(skeleton: Any, positions: Any) -> np.ndarray:
    """(J,) True where the link to the parent is not a bone: it changes length over the
    frames given, or (without frames) the joint has position channels."""
    from motionzoo.metrics import rigid_links, rigid_links_from_skeleton

    if positions is not None and len(positions) > 1:
        return ~rigid_links(np.asarray(positions), skeleton.parents)
    return ~rigid_links_from_skeleton(skeleton)


def _kept_ancestor(seed: Any, j: int, kept: set[str]) -> int:
    p = int(seed.parents[j])
    while p >= 0 and seed.names[p] not in kept:
        p = int(seed.parents[p])
    return p


def check_seed_skeleton(model_skeleton: Any, seed_skeleton: Any, label: str, *,
                        seed_positions: Any = None, warn_ratio: float = 0.25) -> np.ndarray:
    """Refuse a seed whose hierarchy or scale is not the model's; warn on other proportions.

    Args:
        model_skeleton: the skeleton the model was trained on (``model.conventions.skeleton``).
        seed_skeleton: the seed file's skeleton; it must hold every joint of the model's.
        label: what the seed is called in messages (its file name).
        seed_positions: optional (F, J, 3) positions of the seed, in its own joint order; the
            links of constant length over them are the bones compared.
        warn_ratio: bones longer or shorter than the model's by more than this share warn.

    Returns:
        (B,) the seed's bone length over the model's, per compared bone.

    Raises:
        ValueError: a joint whose parent differs (naming the joint and both parents), or every
            bone off by one factor (naming it).
    """
    names = list(model_skeleton.names)
    kept = set(names)
    index = {n: i for i, n in enumerate(seed_skeleton.names)}
    missing = [n for n in names if n not in index]
    if missing:
        raise ValueError(f"{label}: the seed lacks the model's joints {missing[:5]}")
    model_rest, seed_rest = rest_positions(model_skeleton), rest_positions(seed_skeleton)
    moving = _translations(seed_skeleton, seed_positions)
    extent = float(np.ptp(model_rest, axis=0).max()) or 1.0
    ratios, bones = [], []
    for j, name in enumerate(names):
        p = int(model_skeleton.parents[j])
        want = names[p] if p >= 0 else None
        s = index[name]
        sp = _kept_ancestor(seed_skeleton, s, kept)
        got = seed_skeleton.names[sp] if sp >= 0 else None
        if got != want:
            raise ValueError(f"{label}: joint {name!r} has parent {got!r} in the seed but {want!r} in "
                             f"the model's skeleton: a different hierarchy, which the model was not "
                             f"trained on")
        if p < 0 or moving[s] or seed_skeleton.parents[s] != sp:
            continue   # a root, a translation rather than a bone, or a chain the model shortened
        ref = float(np.linalg.norm(model_rest[j] - model_rest[p]))
        if ref <= _MIN_BONE * extent:
            continue   # zero-length links (CMU's LHipJoint) have no scale to compare
        ratios.append(float(np.linalg.norm(seed_rest[s] - seed_rest[sp])) / ref)
        bones.append(name)
    ratios = np.asarray(ratios)
    if not len(ratios):
        return ratios
    factor = float(np.median(ratios))
    uniform = np.abs(ratios / factor - 1).max() <= _UNIFORM if factor > 0 else False
    if uniform and abs(factor - 1) > warn_ratio:
        raise ValueError(f"{label}: every bone is {factor:.3g}x the model's ({len(ratios)} bones): the "
                         f"seed is in other units; rescale it by {1 / factor:.3g} (e.g. --cm-per-unit "
                         f"/ cm_per_unit= when training, or convert the file)")
    # another rig in other units: its proportions differ too, but every bone is far off one way
    if factor > 0 and (ratios.min() > _OTHER_UNITS or ratios.max() < 1 / _OTHER_UNITS):
        raise ValueError(f"{label}: every bone is {ratios.min():.3g}-{ratios.max():.3g}x the model's "
                         f"(median {factor:.3g}x, {len(ratios)} bones): the seed is in other units "
                         f"than the model's data; rescale it by about {1 / factor:.3g} (convert the "
                         f"file), or train on takes of its units")
    off = np.abs(ratios - 1) > warn_ratio
    if off.any():
        worst = int(np.argmax(np.abs(ratios - 1)))
        warnings.warn(f"{label}: {int(off.sum())} of {len(ratios)} bones differ from the model's "
                      f"skeleton by more than {warn_ratio:.0%} (worst: {bones[worst]!r}, "
                      f"{ratios[worst]:.2f}x); the model was trained on other proportions",
                      stacklevel=2)
    return ratios
