"""Feet: which joints they are, when they touch the ground, foot skate, ground penetration, foot locking.

Foot skate is what a viewer sees first in generated walking: a planted foot that slides. This
module finds the foot joints of a rig by name, detects ground contact from heights and speeds,
measures skate and ground penetration, and can lock planted feet with two-bone leg IK.

Foot joints (:func:`find_feet`). A joint is a foot joint when a word of its name is ``foot``,
``feet``, ``ankle``, ``toe``, ``toes`` or ``toebase``, alone or glued to a side (``LFoot``,
``lefttoe``, ``Foot_L``), after any namespace (``mixamorig:``). That covers every family in
``../shared/data/bvh``: Bandai-Namco (``Foot_L``, ``Toes_L``), CMU (``LeftFoot``,
``LeftToeBase``; ``LeftAnkle``, ``LeftToe``), Xia, Mixamo, LAFAN1 and the 19-joint mocapbank rig
(ankles only). Words ``end``, ``site``, ``nub``, ``tip`` exclude a joint. ``feet=`` names them
instead. The top foot joint of each leg (the ankle) is the one IK places; its parent is the knee
and the knee's parent the hip (zero-length links are skipped).

Ground and thresholds (:func:`contact_thresholds`), all from the data, per sample:

- the ground is the level the lowest foot joint rests at: the ``ground_percentile`` (1st)
  percentile over frames of the lowest foot joint's height (or ``ground=``);
- each foot joint's rest height is the ``rest_percentile`` (5th) percentile of its height above
  the ground (the toes rest at ~0, the ankles at ~0.1 leg lengths);
- the leg length ``L`` is the median over frames of hip-knee plus knee-ankle, mean over legs;
- height threshold: rest height + ``height_margin`` (0.06) ``L``; speed threshold:
  ``speed_margin`` (0.6) ``L`` per second. On Bandai-Namco (L = 80 cm): 4.8 cm above the
  rest height and 48 cm/s (1.6 cm per frame at 30 fps).

A foot joint is in contact at frame t when it is below its height threshold and slow: the
smaller of its horizontal speeds into and out of frame t is below the speed threshold (so the
landing and the lift-off frames of a foot that stands still in between are contact frames).

Metrics (``scale`` multiplies lengths, e.g. cm per unit):

- :func:`foot_skate`: horizontal distance a foot joint travels from frame t-1 to t where it is
  in contact at both, averaged over those contact steps of every foot joint (cm per contact
  frame). NaN without contact.
- :func:`ground_penetration`: per frame, how far the lowest foot joint is below the ground
  (0 when above); the mean over frames (cm) and the share of frames below.

Foot locking (:func:`fix_feet`; ``generate(..., fix_feet=True)``, ``motionzoo generate
--fix-feet``): each ankle in contact is held at one horizontal place per contact run with
two-bone leg IK (hip fixed, bone lengths exact, knee bent as in the pose), toes in contact are
turned about the ankle, holds fade in and out over ``blend`` frames. Only knees, ankles and toes
move and no bone changes length, so IJV is unchanged. On the ``lstm3_long_small`` preset's
held-out takes it takes foot skate from 0.62 to 0.23 cm per contact frame (real data: 0.22;
``benchmarks/foot_skate.py``).

Thresholds estimated from generated motion would move with its errors: estimate them from real
frames (``reference=``, e.g. the seed) and apply them to the generated ones, as
:func:`motionzoo.evaluation.evaluate_models` does per seed.

Up axis: ``up="y"`` (the default, as in the data here), ``"x"`` or ``"z"``; the other two axes
are horizontal. Positions come as (F, J, 3), (N, F, J, 3), (F, 3J) or (N, F, 3J).

Example:
    >>> import numpy as np
    >>> from motionzoo.feet import find_feet, foot_skate
    >>> names = ["Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"]
    >>> find_feet(names, [-1, 0, 1, 2, 3]).names
    ('LeftFoot', 'LeftToeBase')
    >>> pos = np.zeros((10, 5, 3)); pos[:, :4, 1] = [[90, 85, 45, 8]]   # a standing leg
    >>> pos[:, :, 0] = 0.5 * np.arange(10)[:, None]                       # ... sliding 0.5 per frame
    >>> float(foot_skate(pos, [-1, 0, 1, 2, 3], names, fps=30))
    0.5
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike

from motionzoo.layout import check_parents, descendants, to_joints

__all__ = ["Feet", "FootError", "ContactThresholds", "find_feet", "up_index", "contact_thresholds",
           "detect_contacts", "foot_skate", "ground_penetration", "fix_feet", "foot_scores",
           "GROUND_PERCENTILE", "REST_PERCENTILE", "HEIGHT_MARGIN", "SPEED_MARGIN"]

GROUND_PERCENTILE = 1.0     # percentile of the lowest foot joint's height: the ground
REST_PERCENTILE = 5.0       # percentile of each foot joint's height above the ground: its rest height
HEIGHT_MARGIN = 0.06        # leg lengths above the rest height still in contact
SPEED_MARGIN = 0.6          # leg lengths per second: slower is in contact

_PART = re.compile(r"^(?:l|r|left|right)?(foot|feet|ankle|toes?|toebase)(?:l|r|left|right)?$")
_EXCLUDE = {"end", "site", "nub", "tip"}
_WORDS = re.compile(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+|\d+")


class FootError(ValueError):
    """Feet cannot be found or measured: no foot joints, no leg above them, or bad shapes."""


@dataclass(frozen=True)
class Feet:
    """The foot joints of a rig and the legs IK moves.

    Attributes:
        joints: (K,) indices of every foot joint (ankles and toes), increasing; the last axis of
            :func:`detect_contacts` follows this order.
        names: (K,) their names (``str(index)`` when the rig has none).
        ankles: (A,) the top foot joint of each leg: the joint IK places.
        parents: (J,) the rig's parents.
    """

    joints: np.ndarray
    names: tuple[str, ...]
    ankles: np.ndarray
    parents: np.ndarray


@dataclass(frozen=True)
class ContactThresholds:
    """Ground level and contact thresholds, per sample (see the module docstring).

    Attributes:
        ground: () or (N,) ground level along the up axis, in position units.
        height: (K,) or (N, K) height above the ground below which each foot joint may be in contact.
        speed: () or (N,) horizontal speed (units per second) below which a foot joint may be in contact.
        leg: () or (N,) leg length the margins are measured in.
        rest: (K,) or (N, K) rest height of each foot joint above the ground.
        fps: frame rate the speeds assume.
        up: index of the up axis (0, 1, 2).
    """

    ground: np.ndarray
    height: np.ndarray
    speed: np.ndarray
    leg: np.ndarray
    rest: np.ndarray
    fps: float
    up: int


def up_index(up: Any) -> int:
    """Index of the up axis: ``"x"``/``"y"``/``"z"`` (any case) or 0/1/2.

    Example:
        >>> up_index("Y"), up_index(2)
        (1, 2)
    """
    if isinstance(up, str) and up.strip().lower() in ("x", "y", "z"):
        return "xyz".index(up.strip().lower())
    if not isinstance(up, bool) and isinstance(up, (int, np.integer)) and 0 <= int(up) <= 2:
        return int(up)
    raise FootError(f"up: expected 'x', 'y' or 'z' (the axis pointing up), found {up!r}")


def _parents(parents: Any) -> np.ndarray:
    return check_parents(np.asarray(parents))


def _foot_word(name: str) -> bool:
    base = re.split(r"[:|]", str(name))[-1]
    words = [w.lower() for w in _WORDS.findall(base)]
    if not words or _EXCLUDE & set(words):
        return False
    return any(_PART.match(w) for w in words)


def find_feet(joint_names: Sequence[str] | None, parents: ArrayLike,
              feet: Sequence[str | int] | None = None) -> Feet:
    """The foot joints of a rig, by name (or as given).

    Args:
        joint_names: (J,) joint names, or None when the rig has none (then ``feet`` must give
            indices).
        parents: (J,) parent index per joint, -1 for a root.
        feet: override: the foot joints as names or indices (e.g. ``["LeftAnkle", "RightAnkle"]``).

    Returns:
        A :class:`Feet`.

    Raises:
        FootError: no foot joint found (the message lists what names are expected and the rig's
            joints), a name or index in ``feet`` that is not a joint, or names of the wrong length.

    Example:
        >>> names = ["joint_Root", "Hips", "UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L"]
        >>> f = find_feet(names, [-1, 0, 1, 2, 3, 4])
        >>> f.joints.tolist(), f.ankles.tolist()
        ([4, 5], [4])
        >>> find_feet(names, [-1, 0, 1, 2, 3, 4], feet=["Toes_L"]).names
        ('Toes_L',)
    """
    parents = _parents(parents)
    J = parents.size
    names = None if joint_names is None else [str(n) for n in joint_names]
    if names is not None and len(names) != J:
        raise FootError(f"joint_names: expected {J} names (one per joint in parents), found {len(names)}")
    if feet is not None:
        items = [feet] if isinstance(feet, (str, int, np.integer)) else list(feet)
        if not items:
            raise FootError("feet: expected at least one foot joint name or index, found none")
        idx = []
        for item in items:
            if isinstance(item, (int, np.integer)) and not isinstance(item, bool):
                if not 0 <= int(item) < J:
                    raise FootError(f"feet: expected joint indices in [0, {J}), found {item}")
                idx.append(int(item))
            elif names is not None and str(item) in names:
                idx.append(names.index(str(item)))
            else:
                raise FootError(f"feet: {item!r} is not a joint of the rig; expected one of "
                                f"{names if names is not None else f'the indices 0..{J - 1}'}")
        joints = np.unique(idx)
    else:
        if names is None:
            raise FootError("feet: the rig has no joint names, so its foot joints cannot be found; "
                            "expected joint_names= or feet=[indices]")
        joints = np.array([j for j, n in enumerate(names) if _foot_word(n)], dtype=np.intp)
        if joints.size == 0:
            raise FootError(
                f"no foot joints found among the joints {names}: expected names with a word foot, "
                f"ankle, toe or toebase (e.g. LeftFoot, Foot_L, LeftAnkle, LeftToeBase, Toes_R); "
                f"pass feet=[...] (Python) to name them")
    joints = joints.astype(np.intp)
    is_foot = np.zeros(J, dtype=bool)
    is_foot[joints] = True
    ankles = []
    for j in joints:                      # a foot joint with no foot joint above it tops its leg
        k = parents[j]
        while k >= 0 and not is_foot[k]:
            k = parents[k]
        if k < 0:
            ankles.append(int(j))
    label = [names[j] if names is not None else str(int(j)) for j in joints]
    return Feet(joints=joints, names=tuple(label), ankles=np.asarray(ankles, dtype=np.intp), parents=parents)


def _resolve_feet(parents, joint_names, feet) -> Feet:
    return feet if isinstance(feet, Feet) else find_feet(joint_names, parents, feet)


def _joints_view(positions, J: int, name: str = "positions") -> tuple[np.ndarray, bool]:
    """(N, F, J, 3) float64 and whether the input had a sample axis."""
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim in (3, 4) and x.shape[-2:] == (J, 3):
        pass
    elif x.ndim in (2, 3) and x.shape[-1] == 3 * J:
        x = to_joints(x, J, name=name)
    else:
        raise FootError(f"{name}: expected (F, {J}, 3), (N, F, {J}, 3), (F, {3 * J}) or (N, F, {3 * J}) "
                        f"for {J} joints, found shape {x.shape}")
    batched = x.ndim == 4
    x = x if batched else x[None]
    if x.shape[1] < 2:
        raise FootError(f"{name}: expected at least 2 frames (speeds need a step), found shape "
                        f"{np.shape(positions)}")
    if not np.isfinite(x).all():
        raise FootError(f"{name}: expected finite positions, found NaN or infinite values")
    return x, batched


def _leg(parents: np.ndarray, ankle: int, x: np.ndarray) -> tuple[int, int]:
    """(knee, hip) above ``ankle``, skipping links of zero length in ``x`` (N, F, J, 3)."""
    def up(child: int) -> int:
        k = parents[child]
        while k >= 0:
            length = np.linalg.norm(x[..., child, :] - x[..., k, :], axis=-1)
            if np.median(length) > 1e-9 * (1.0 + np.abs(x).max()):
                return int(k)
            k = parents[k]
        return -1
    knee = up(ankle)
    hip = up(knee) if knee >= 0 else -1
    if hip < 0:
        raise FootError(f"foot joint {ankle}: expected a knee and a hip above it (two links of non-zero "
                        f"length), found {'no knee' if knee < 0 else 'no hip'}")
    return knee, hip


def contact_thresholds(reference: ArrayLike, parents: ArrayLike, joint_names: Sequence[str] | None = None,
                       *, fps: float, up: Any = "y", feet: Any = None, ground: ArrayLike | None = None,
                       ground_percentile: float = GROUND_PERCENTILE, rest_percentile: float = REST_PERCENTILE,
                       height_margin: float = HEIGHT_MARGIN, speed_margin: float = SPEED_MARGIN,
                       ) -> ContactThresholds:
    """Ground level and contact thresholds from real frames (see the module docstring).

    Args:
        reference: real positions, (F, J, 3), (N, F, J, 3), (F, 3J) or (N, F, 3J); one set of
            thresholds per sample.
        parents: (J,) parent index per joint.
        joint_names: (J,) names, to find the feet.
        fps: frame rate of the motion the thresholds are applied to (speeds are per second).
        up: the up axis.
        feet: foot joints (names / indices, or a :class:`Feet`); default found by name.
        ground: the ground level (a float, or (N,) per sample) instead of the estimate.
        ground_percentile, rest_percentile: percentiles for the ground and the rest heights.
        height_margin, speed_margin: the thresholds' margins in leg lengths (per second).

    Returns:
        A :class:`ContactThresholds`.

    Example:
        >>> import numpy as np
        >>> pos = np.zeros((4, 4, 3)); pos[:, :, 1] = [100, 50, 0, 0]; pos[:, 3, 0] = 10
        >>> th = contact_thresholds(pos, [-1, 0, 1, 2], ["Hip", "Knee", "LeftAnkle", "LeftToe"], fps=30)
        >>> float(th.ground), th.height.tolist(), float(th.speed)    # leg length 100
        (0.0, [6.0, 6.0], 60.0)
    """
    if not (np.isfinite(fps) and fps > 0):
        raise FootError(f"fps: expected a positive frame rate, found {fps!r}")
    parents = _parents(parents)
    ft = _resolve_feet(parents, joint_names, feet)
    u = up_index(up)
    x, batched = _joints_view(reference, parents.size, "reference")
    h = x[..., ft.joints, u]                                              # (N, F, K)
    if ground is None:
        g = np.percentile(h.min(axis=-1), ground_percentile, axis=-1)     # (N,)
    else:
        g = np.broadcast_to(np.asarray(ground, dtype=np.float64), (x.shape[0],)).copy()
    rest = np.percentile(h - g[:, None, None], rest_percentile, axis=1)  # (N, K)
    legs = []
    for a in ft.ankles:
        knee, hip = _leg(parents, int(a), x)
        legs.append(np.median(np.linalg.norm(x[:, :, knee] - x[:, :, hip], axis=-1)
                              + np.linalg.norm(x[:, :, a] - x[:, :, knee], axis=-1), axis=1))
    leg = np.mean(legs, axis=0)                                           # (N,)
    height = rest + height_margin * leg[:, None]
    speed = speed_margin * leg
    if not batched:
        g, height, speed, leg, rest = g[0], height[0], speed[0], leg[0], rest[0]
    return ContactThresholds(ground=np.asarray(g), height=height, speed=np.asarray(speed),
                             leg=np.asarray(leg), rest=rest, fps=float(fps), up=u)


def _horizontal(u: int) -> list[int]:
    return [a for a in range(3) if a != u]


def _contacts(x: np.ndarray, ft: Feet, th: ContactThresholds) -> np.ndarray:
    """(N, F, K) contact of each foot joint; x is (N, F, J, 3)."""
    n = x.shape[0]
    ground = np.broadcast_to(th.ground, (n,))[:, None, None]
    height = np.broadcast_to(th.height, (n, ft.joints.size))[:, None, :]
    speed = np.broadcast_to(th.speed, (n,))[:, None, None]
    p = x[..., ft.joints, :]                                              # (N, F, K, 3)
    step = np.linalg.norm(np.diff(p[..., _horizontal(th.up)], axis=1), axis=-1) * th.fps   # (N, F-1, K)
    into = np.concatenate([step[:, :1], step], axis=1)                    # speed into frame t
    out = np.concatenate([step, step[:, -1:]], axis=1)                    # speed out of frame t
    slow = np.minimum(into, out) < speed
    low = p[..., th.up] - ground < height
    return low & slow


def _prepare(positions, parents, joint_names, fps, up, feet, reference, ground, thresholds):
    parents = _parents(parents)
    ft = _resolve_feet(parents, joint_names, feet)
    x, batched = _joints_view(positions, parents.size)
    if thresholds is None:
        ref = positions if reference is None else reference
        thresholds = contact_thresholds(ref, parents, fps=fps, up=up, feet=ft, ground=ground)
        m = np.size(thresholds.ground)
        if reference is not None and np.ndim(thresholds.ground) == 1 and m not in (1, x.shape[0]):
            raise FootError(f"reference: expected one sample or {x.shape[0]} samples like positions, "
                            f"found {thresholds.ground.size}")
    return x, batched, ft, thresholds


def detect_contacts(positions: ArrayLike, parents: ArrayLike, joint_names: Sequence[str] | None = None, *,
                    fps: float, up: Any = "y", feet: Any = None, reference: ArrayLike | None = None,
                    ground: ArrayLike | None = None,
                    thresholds: ContactThresholds | None = None) -> np.ndarray:
    """Which foot joints touch the ground in each frame.

    Args:
        positions: (F, J, 3), (N, F, J, 3), (F, 3J) or (N, F, 3J), F >= 2.
        parents: (J,) parent index per joint.
        joint_names: (J,) names, to find the feet (:func:`find_feet`).
        fps: frame rate.
        up: the up axis (``"y"`` default).
        feet: foot joints (names / indices / :class:`Feet`); default found by name.
        reference: real frames to estimate the thresholds from (one sample, or one per sample);
            default ``positions`` themselves.
        ground: the ground level instead of the estimate.
        thresholds: ready thresholds (:func:`contact_thresholds`); then ``reference`` and
            ``ground`` are not used.

    Returns:
        (F, K) or (N, F, K) bool, K foot joints in ``find_feet(...).joints`` order.

    Raises:
        FootError: no foot joints, bad shapes, fewer than 2 frames, non-finite positions.

    Example:
        >>> import numpy as np
        >>> pos = np.zeros((6, 4, 3)); pos[:, :3, 1] = [100, 50, 0]
        >>> pos[3:, 2] += [[0, 30, 40], [0, 30, 80], [0, 30, 120]]     # the foot lifts off at frame 3
        >>> detect_contacts(pos, [-1, 0, 1, 2], ["Hip", "Knee", "Foot_L", "Toe_L"], fps=30,
        ...                 feet=["Foot_L"]).ravel().tolist()
        [True, True, True, False, False, False]
    """
    x, batched, ft, th = _prepare(positions, parents, joint_names, fps, up, feet, reference, ground,
                                  thresholds)
    c = _contacts(x, ft, th)
    return c if batched else c[0]


def _skate_sums(x: np.ndarray, contacts: np.ndarray, up: int) -> tuple[np.ndarray, np.ndarray]:
    """Per sample: summed horizontal travel over contact steps, and their number. x (N, F, K, 3)."""
    step = np.linalg.norm(np.diff(x[..., _horizontal(up)], axis=1), axis=-1)    # (N, F-1, K)
    both = contacts[:, 1:] & contacts[:, :-1]
    return (step * both).sum(axis=(1, 2)), both.sum(axis=(1, 2))


def foot_skate(positions: ArrayLike, parents: ArrayLike, joint_names: Sequence[str] | None = None, *,
               fps: float, up: Any = "y", feet: Any = None, reference: ArrayLike | None = None,
               ground: ArrayLike | None = None, scale: float = 1.0,
               thresholds: ContactThresholds | None = None) -> Any:
    """Foot skate: horizontal travel of foot joints in contact, per contact frame.

    The horizontal distance each foot joint moves from frame t-1 to t where it is in contact at
    both (:func:`detect_contacts`), summed over foot joints and frames and divided by the number
    of those contact steps.

    Args:
        positions, parents, joint_names, fps, up, feet, reference, ground, thresholds: as in
            :func:`detect_contacts`.
        scale: multiplies lengths (cm per unit).

    Returns:
        A float (one sample) or (N,) per sample, in ``scale`` units per contact frame; NaN where
        no foot is in contact.

    Example:
        >>> import numpy as np
        >>> pos = np.zeros((5, 4, 3)); pos[:, :3, 1] = [100, 50, 0]
        >>> pos[:, :, 2] = [[0], [0.3], [0.6], [0.9], [1.2]]       # slides 1.2 in 4 steps
        >>> float(foot_skate(pos, [-1, 0, 1, 2], ["Hip", "Knee", "Foot_L", "Toe_L"], fps=30,
        ...                  feet=["Foot_L"], scale=10))
        3.0
    """
    x, batched, ft, th = _prepare(positions, parents, joint_names, fps, up, feet, reference, ground,
                                  thresholds)
    travel, steps = _skate_sums(x[..., ft.joints, :], _contacts(x, ft, th), th.up)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(steps > 0, travel * scale / np.maximum(steps, 1), np.nan)
    return out if batched else float(out[0])


def _depth(x: np.ndarray, ft: Feet, ground: np.ndarray, up: int) -> np.ndarray:
    """(N, F) depth of the lowest foot joint below the ground (0 above)."""
    g = np.broadcast_to(ground, (x.shape[0],))[:, None]
    return np.maximum(g - x[..., ft.joints, up].min(axis=-1), 0.0)


def ground_penetration(positions: ArrayLike, parents: ArrayLike, joint_names: Sequence[str] | None = None, *,
                       up: Any = "y", feet: Any = None, reference: ArrayLike | None = None,
                       ground: ArrayLike | None = None, scale: float = 1.0) -> tuple[Any, Any]:
    """Ground penetration: how far the lowest foot joint goes below the ground.

    Args:
        positions: (F, J, 3), (N, F, J, 3), (F, 3J) or (N, F, 3J), F >= 2.
        parents, joint_names, up, feet: as in :func:`detect_contacts`.
        reference: real frames the ground is estimated from (:func:`contact_thresholds`);
            default ``positions`` (then about ``GROUND_PERCENTILE`` % of frames are below by
            construction: pass the real data or ``ground``).
        ground: the ground level (float or (N,)).
        scale: multiplies lengths (cm per unit).

    Returns:
        ``(depth, share)``: the mean over frames of the depth below the ground (0 for frames
        above), in ``scale`` units, and the share of frames below; floats for one sample,
        (N,) arrays for N.

    Example:
        >>> import numpy as np
        >>> pos = np.zeros((4, 4, 3)); pos[:, :3, 1] = [100, 50, 0]
        >>> pos[:, 2, 1] = [0.0, -2.0, 1.0, -1.0]                       # 2 and 1 below the ground
        >>> ground_penetration(pos, [-1, 0, 1, 2], ["Hip", "Knee", "Foot_L", "Toe_L"],
        ...                    feet=["Foot_L"], ground=0.0)
        (0.75, 0.5)
    """
    parents = _parents(parents)
    ft = _resolve_feet(parents, joint_names, feet)
    u = up_index(up)
    x, batched = _joints_view(positions, parents.size)
    if ground is None:
        ground = contact_thresholds(positions if reference is None else reference, parents,
                                    fps=1.0, up=u, feet=ft).ground
    d = _depth(x, ft, np.asarray(ground, dtype=np.float64), u)
    depth, share = d.mean(axis=1) * scale, (d > 0).mean(axis=1)
    return (depth, share) if batched else (float(depth[0]), float(share[0]))


def foot_scores(frames: ArrayLike, reference: ArrayLike, parents: ArrayLike,
                joint_names: Sequence[str] | None = None, *, fps: float, up: Any = "y", feet: Any = None,
                scale: float = 1.0) -> dict[str, np.ndarray]:
    """Per-sample foot figures of (generated) frames, with thresholds and ground from real frames.

    What :func:`motionzoo.evaluation.score_motion` puts in the table: each sample's thresholds
    and ground come from its own reference (e.g. the seed window it continues).

    Args:
        frames: (N, F, J, 3) or (N, F, 3J) frames to score, F >= 2.
        reference: (N, T, J, 3) or (N, T, 3J) real frames, one per sample (T >= 2), or one
            (T, J, 3) / (T, 3J) for all.
        parents, joint_names, fps, up, feet: as in :func:`detect_contacts`.
        scale: multiplies lengths (cm per unit).

    Returns:
        dict of (N,) arrays: ``skate_travel`` (summed horizontal travel over contact steps, in
        ``scale`` units), ``skate_steps`` (their number), ``contact_share`` (share of (frame,
        foot joint) pairs in contact), ``penetration`` (mean depth below the ground, ``scale``
        units), ``below_ground`` (share of frames below). ``skate_travel.sum() /
        skate_steps.sum()`` is the foot skate of all samples together.

    Example:
        >>> import numpy as np
        >>> pos = np.zeros((1, 5, 4, 3)); pos[..., :3, 1] = [100, 50, 0]
        >>> pos[..., 2] = np.arange(5.0)[:, None] * 0.3                # slides 0.3 per frame
        >>> s = foot_scores(pos, pos, [-1, 0, 1, 2], ["Hip", "Knee", "Foot_L", "Toe_L"], fps=30,
        ...                 feet=["Foot_L"])
        >>> s["skate_travel"].round(6).tolist(), s["skate_steps"].tolist(), s["below_ground"].tolist()
        ([1.2], [4], [0.0])
    """
    parents = _parents(parents)
    ft = _resolve_feet(parents, joint_names, feet)
    x, batched = _joints_view(frames, parents.size, "frames")
    if not batched:
        raise FootError(f"frames: expected (N, F, J, 3) or (N, F, 3J) samples, found shape "
                        f"{np.shape(frames)}")
    th = contact_thresholds(reference, parents, fps=fps, up=up, feet=ft)
    if np.size(th.ground) not in (1, x.shape[0]):
        raise FootError(f"reference: expected one sample or {x.shape[0]} samples like frames, "
                        f"found {np.size(th.ground)}")
    c = _contacts(x, ft, th)
    travel, steps = _skate_sums(x[..., ft.joints, :], c, th.up)
    d = _depth(x, ft, th.ground, th.up)
    return {"skate_travel": travel * scale, "skate_steps": steps, "contact_share": c.mean(axis=(1, 2)),
            "penetration": d.mean(axis=1) * scale, "below_ground": (d > 0).mean(axis=1)}


def _smooth(w: np.ndarray) -> np.ndarray:
    return w * w * (3.0 - 2.0 * w)


def _lock_targets(p: np.ndarray, c: np.ndarray, blend: int, keep: int, horiz: list[int]) -> tuple:
    """Where each ankle should be: (N, F, 3) targets and (N, F) weights of the lock.

    p: (N, F, 3) ankle positions; c: (N, F) contact. Inside a contact run the horizontal
    position is held at the run's mean (at frame keep-1 for a run that started in the kept
    frames); over ``blend`` frames before and after a run the hold fades in and out.
    """
    n, f = c.shape
    t = np.broadcast_to(np.arange(f), (n, f))
    prev = np.concatenate([np.zeros((n, 1), bool), c[:, :-1]], axis=1)
    start = np.maximum.accumulate(np.where(c & ~prev, t, -1), axis=1)            # run start (in a run)
    end = np.minimum.accumulate(np.where(~c, t, f)[:, ::-1], axis=1)[:, ::-1]    # first free frame >= t
    last = np.maximum.accumulate(np.where(c, t, -1), axis=1)                     # last contact <= t
    nxt = np.minimum.accumulate(np.where(c, t, f)[:, ::-1], axis=1)[:, ::-1]     # next contact >= t
    total = np.concatenate([np.zeros((n, 1, 3)), np.cumsum(p, axis=1)], axis=1)  # sums of p[:k]
    s0, s1 = np.clip(start, 0, f - 1), np.clip(end, 1, f)
    run_sum = (np.take_along_axis(total, s1[..., None], axis=1)
               - np.take_along_axis(total, s0[..., None], axis=1))
    run_mean = run_sum / np.maximum(s1 - s0, 1)[..., None]                       # mean over t's run
    if keep > 0:                                             # a run from the kept frames stays put
        run_mean = np.where((start < keep)[..., None], p[:, keep - 1:keep], run_mean)

    def anchor(idx):
        return np.take_along_axis(run_mean, np.clip(idx, 0, f - 1)[..., None], axis=1)

    a_in, a_after, a_before = run_mean, anchor(last), anchor(nxt)
    w_after = np.where(last >= 0, np.clip(1.0 - (t - last) / (blend + 1.0), 0, 1), 0.0)
    w_before = np.where(nxt < f, np.clip(1.0 - (nxt - t) / (blend + 1.0), 0, 1), 0.0)
    w_after, w_before = _smooth(w_after), _smooth(w_before)
    both = w_after + w_before
    over = np.maximum(both, 1.0)
    w_after, w_before = w_after / over, w_before / over
    target = p + w_after[..., None] * (a_after - p) + w_before[..., None] * (a_before - p)
    target = np.where(c[..., None], a_in, target)
    weight = np.where(c, 1.0, np.minimum(both, 1.0))
    weight[:, :keep] = 0.0
    vertical = [a for a in range(3) if a not in horiz]
    target[..., vertical] = p[..., vertical]                 # the hold is horizontal only
    return np.where(weight[..., None] > 0, target, p), weight


def _two_bone(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, target: np.ndarray) -> tuple:
    """Knee and ankle that reach ``target`` with the bone lengths of (hip, knee, ankle), knee in the
    plane of the original knee. Arrays (..., 3). Returns (knee', ankle')."""
    l1 = np.linalg.norm(knee - hip, axis=-1, keepdims=True)
    l2 = np.linalg.norm(ankle - knee, axis=-1, keepdims=True)
    # out of reach: go from the ankle towards the target only as far as the leg reaches (so the
    # foot is not lifted off the ground)
    span = target - ankle
    far = l1 + l2
    a2 = (span * span).sum(-1, keepdims=True)
    b2 = ((ankle - hip) * span).sum(-1, keepdims=True)
    c2 = ((ankle - hip) ** 2).sum(-1, keepdims=True) - far * far       # <= 0: the pose reaches the ankle
    root = (-b2 + np.sqrt(np.maximum(b2 * b2 - a2 * c2, 0.0))) / np.maximum(a2, 1e-300)
    target = np.where(a2 > 0, ankle + np.clip(root, 0.0, 1.0) * span, ankle)
    d = target - hip
    dist = np.linalg.norm(d, axis=-1, keepdims=True)
    u = d / np.maximum(dist, 1e-12)
    reach = np.clip(dist, np.abs(l1 - l2), far)                # still out: as close as the leg allows
    new_ankle = hip + u * reach
    x = (l1 * l1 - l2 * l2 + reach * reach) / (2 * np.maximum(reach, 1e-12))
    r = np.sqrt(np.maximum(l1 * l1 - x * x, 0.0))
    kh = knee - hip
    pole = kh - (kh * u).sum(-1, keepdims=True) * u            # knee direction, kept from the pose
    norm = np.linalg.norm(pole, axis=-1, keepdims=True)
    # a straight leg has no knee direction: use any direction perpendicular to the leg
    alt = np.cross(u, np.where(np.abs(u[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]))
    alt /= np.maximum(np.linalg.norm(alt, axis=-1, keepdims=True), 1e-12)
    pole = np.where(norm > 1e-9 * np.maximum(l1, 1e-12), pole / np.maximum(norm, 1e-300), alt)
    return hip + x * u + r * pole, new_ankle


def _turn_toe(ankle: np.ndarray, toe: np.ndarray, target: np.ndarray, up: int,
              cap: np.ndarray | None = None) -> np.ndarray:
    """The toe on its sphere about the ankle nearest the horizontal target, never lower than it was.

    A target at least as far (horizontally) from the ankle as the toe is now is met, the toe
    rising to keep the bone's length, but no higher than ``cap`` (..., the height it may rise to
    while still touching the ground); a nearer one turns the toe about the vertical through the
    ankle, at its own height and distance. Arrays (..., 3).
    """
    horiz = _horizontal(up)
    length = np.linalg.norm(toe - ankle, axis=-1)
    rise = ankle[..., up] - toe[..., up]                               # toe height below the ankle
    radius = np.sqrt(np.maximum(length ** 2 - rise ** 2, 0.0))         # its horizontal distance now
    aim = target[..., horiz] - ankle[..., horiz]
    dist = np.linalg.norm(aim, axis=-1)
    unit = aim / np.maximum(dist, 1e-300)[..., None]
    reach = np.minimum(np.maximum(dist, radius), length)               # horizontal distance kept
    if cap is not None:                                                # rising no higher than cap
        below = np.maximum(ankle[..., up] - np.maximum(cap, toe[..., up]), 0.0)
        reach = np.minimum(reach, np.maximum(np.sqrt(np.maximum(length ** 2 - below ** 2, 0.0)), radius))
    new = toe.copy()
    new[..., horiz] = np.where((dist > 0)[..., None], ankle[..., horiz] + reach[..., None] * unit,
                               toe[..., horiz])
    drop = np.sqrt(np.maximum(length ** 2 - reach ** 2, 0.0))
    new[..., up] = ankle[..., up] - np.where(rise >= 0, drop, -drop)
    return new


def _toes(ft: Feet, parents: np.ndarray, ankle: int) -> list[int]:
    """Foot joints whose nearest foot joint above them is ``ankle`` (the toes IK turns)."""
    is_foot = np.zeros(parents.size, dtype=bool)
    is_foot[ft.joints] = True
    out = []
    for j in ft.joints:
        k = parents[j]
        while k >= 0 and not is_foot[k]:
            k = parents[k]
        if k == ankle:
            out.append(int(j))
    return out


def fix_feet(positions: ArrayLike, parents: ArrayLike, joint_names: Sequence[str] | None = None, *,
             fps: float, up: Any = "y", feet: Any = None, reference: ArrayLike | None = None,
             ground: ArrayLike | None = None, blend: int | None = None, keep_frames: int = 0,
             thresholds: ContactThresholds | None = None) -> np.ndarray:
    """Lock planted feet: hold each ankle in place while it is in contact, with two-bone leg IK.

    For each leg (the top foot joint of :func:`find_feet`, its knee and hip): while the ankle is
    in contact (:func:`detect_contacts`) its horizontal position is held at its mean over the
    contact run (its height is kept as it is), fading in over ``blend`` frames before the run and
    out over ``blend`` frames after it so that nothing pops; where the held place is out of the
    leg's reach the ankle goes towards it only as far as the leg reaches (it is not lifted). The
    knee is solved by two-bone IK: hip fixed, bone lengths hip-knee and knee-ankle exactly those
    of the frame, the knee in the plane of its original direction. Everything below the ankle
    (toes) moves with the ankle; then each toe in contact is held the same way by turning the
    ankle-toe bone about the ankle (its length kept; what hangs below the toe moves with it),
    never lower than it was and no higher than half way to its contact height threshold, so
    that it stays on the ground. Every other joint is untouched, so every bone keeps its length
    (IJV is unchanged). Vectorised over samples and frames.

    Args:
        positions: (F, J, 3), (N, F, J, 3), (F, 3J) or (N, F, 3J), F >= 2.
        parents, joint_names, fps, up, feet, reference, ground, thresholds: as in
            :func:`detect_contacts` (for generated motion pass the real seed as ``reference``).
        blend: frames over which a lock fades in and out; default ``round(0.1 * fps)``, at least 1.
        keep_frames: the first ``keep_frames`` frames (e.g. a real seed in front of the generated
            frames) are left as they are; a contact run that started in them is held at the last
            kept frame.

    Returns:
        The fixed positions, in the layout and dtype given (float64 for integer input).

    Raises:
        FootError: no foot joints, no knee and hip above a foot, bad shapes, bad ``blend``.

    Example:
        >>> fixed = fix_feet(generated, skeleton.parents, skeleton.names, fps=30,
        ...                  reference=seed)                                      # doctest: +SKIP
    """
    arr = np.asarray(positions)
    parents = _parents(parents)
    if blend is None:
        blend = max(1, int(round(0.1 * fps))) if np.isfinite(fps) and fps > 0 else 1
    if isinstance(blend, bool) or int(blend) != blend or blend < 0:
        raise FootError(f"blend: expected a whole number of frames >= 0, found {blend!r}")
    if isinstance(keep_frames, bool) or int(keep_frames) != keep_frames or keep_frames < 0:
        raise FootError(f"keep_frames: expected a whole number of frames >= 0, found {keep_frames!r}")
    x, batched, ft, th = _prepare(positions, parents, joint_names, fps, up, feet, reference, ground,
                                  thresholds)
    c = _contacts(x, ft, th)
    out = x.copy()
    col = {int(j): i for i, j in enumerate(ft.joints)}
    horiz = _horizontal(th.up)
    for a in ft.ankles:                                        # loop over legs (2), not frames
        knee, hip = _leg(parents, int(a), x)
        below_a = descendants(parents, int(a))
        below_k = descendants(parents, knee) & ~below_a
        target, weight = _lock_targets(x[:, :, a], c[..., col[int(a)]], int(blend), int(keep_frames), horiz)
        new_knee, new_ankle = _two_bone(out[:, :, hip], out[:, :, knee], out[:, :, a], target)
        moved = (weight > 0)[..., None]
        d_knee = np.where(moved, new_knee - out[:, :, knee], 0.0)
        d_ankle = np.where(moved, new_ankle - out[:, :, a], 0.0)
        out[:, :, below_a] += d_ankle[:, :, None]
        out[:, :, below_k] += d_knee[:, :, None]
        for t in _toes(ft, parents, int(a)):                   # then each toe turns about the ankle
            target, weight = _lock_targets(out[:, :, t], c[..., col[t]], int(blend), int(keep_frames), horiz)
            # the toe may rise half way to its contact threshold: it stays on the ground
            shape = (x.shape[0], ft.joints.size)
            half = 0.5 * (np.broadcast_to(th.rest, shape) + np.broadcast_to(th.height, shape))[:, col[t]]
            cap = (np.broadcast_to(th.ground, (x.shape[0],)) + half)[:, None]
            new_toe = _turn_toe(out[:, :, a], out[:, :, t], target, th.up, cap)
            d_toe = np.where((weight > 0)[..., None], new_toe - out[:, :, t], 0.0)
            out[:, :, descendants(parents, t)] += d_toe[:, :, None]
    if not batched:
        out = out[0]
    if out.shape != arr.shape:                              # (…, 3J) in, (…, 3J) out
        out = out.reshape(arr.shape)
    return out.astype(arr.dtype if np.issubdtype(arr.dtype, np.floating) else np.float64)
