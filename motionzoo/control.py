"""Path control: a commanded root path that a ``local``-representation model's character follows.

PFNN (Holden et al. 2017) steers a character by the root trajectory in its own facing frame,
which is exactly the ``local`` representation's root channels (sideways and forward velocity in
the previous frame's facing, turning per frame; :mod:`motionzoo.data.representation`). Here the
same control runs on a recurrent model at generation time: :class:`PathFollower` is the per-frame
post hook of generation. For every generated frame it de-normalises the root channels, integrates
the character's ground position and facing exactly as ``LocalRepresentation.decode`` does, and
steers by pure pursuit: it aims at the point ``lookahead_cm`` ahead (along the path) of the
nearest path point and overwrites the frame's turning rate, clamped to ``max_turn``. Optionally
it also sets the speed. The modified frame is both output and fed back, so the model's legs
answer the commanded turn (the feet follow).

A turn written into the root channels rotates the whole body about the pelvis, so a planted
foot would slide sideways by its distance from the pelvis times the extra turn. With ``pivot``
(the default) the follower turns the body about the planted foot instead: the frame's velocity
gets the offset that keeps the lower foot where the model's own turn would have put it.

Paths (:class:`RootPath`) are in cm, on the world ground axes ``(a, b)`` of the model's up axis
(x and z for Y up), relative to the pelvis's ground position at the seed's last frame: ``(0, 0)``
is where the character stands. A path shorter than 50 cm or longer than 100 km is refused as a
units mistake (:class:`PathError`).

:func:`path_error` measures what the issue asks: the mean distance (cm) of the generated root
from the commanded path.

Example:
    >>> path = parse_path("0,0 300,0 300,300")
    >>> path.length_cm
    600.0
    >>> path.distance(np.array([[150.0, 20.0], [310.0, 300.0]])).tolist()
    [20.0, 10.0]
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

from motionzoo.layout import descendants, to_joints

#: the shortest and longest accepted path (cm); outside them the units are almost surely wrong
MIN_LENGTH_CM = 50.0
MAX_LENGTH_CM = 1e7
# memory bound of RootPath.distance: points x segments evaluated at once
_BLOCK = 1 << 22


class PathError(ValueError):
    """A commanded path is malformed: wrong shape, non-finite, too few points, or wrong units."""


def _as_points(points: Any, what: str) -> np.ndarray:
    try:
        p = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise PathError(f"{what}: expected a (K, 2) array of ground points in cm; "
                        f"found {type(points).__name__} that is not numeric ({err})") from None
    if p.ndim != 2 or p.shape[1] != 2:
        raise PathError(f"{what}: expected a (K, 2) array of ground points (a, b) in cm; "
                        f"found shape {p.shape}")
    bad = ~np.isfinite(p).all(axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise PathError(f"{what}: every point must be finite; point {k} is {p[k].tolist()}")
    return p


class RootPath:
    """A commanded ground path: a polyline in cm, open or closed (``loop``).

    Args:
        points: (K, 2) waypoints in cm on the world ground axes (a, b) (x and z for Y up),
            relative to where the character stands at the seed's last frame. Repeated
            consecutive points are dropped; at least 2 distinct points are needed. For a loop
            the last point may repeat the first.
        loop: True closes the path (the pursuit wraps around it).

    Raises:
        PathError: wrong shape, non-finite values, fewer than 2 distinct points, or a total
            length outside [50 cm, 100 km] (a units mistake).

    Example:
        >>> RootPath.from_waypoints([[0, 0], [300, 0], [300, 300]]).length_cm
        600.0
    """

    def __init__(self, points: Any, loop: bool = False, *, what: str = "path") -> None:
        p = _as_points(points, what)
        if len(p):
            keep = np.concatenate([[True], (np.diff(p, axis=0) != 0).any(axis=1)])
            p = p[keep]
        if loop and len(p) > 2 and np.array_equal(p[0], p[-1]):
            p = p[:-1]
        if len(p) < 2:
            raise PathError(f"{what}: expected at least 2 distinct waypoints; found {len(p)} "
                            f"({p.tolist()})")
        self.loop = bool(loop)
        self._points = p
        ends = np.concatenate([p[1:], p[:1]]) if self.loop else p[1:]
        self._start, self._seg = p[:len(ends)], ends - p[:len(ends)]   # (S, 2) each
        self._len = np.hypot(self._seg[:, 0], self._seg[:, 1])          # (S,), all > 0
        self._cum = np.concatenate([[0.0], np.cumsum(self._len)[:-1]])  # arc at segment starts
        length = float(self._len.sum())
        if not MIN_LENGTH_CM <= length <= MAX_LENGTH_CM:
            hint = ("did you give metres?" if length < MIN_LENGTH_CM
                    else "did you give millimetres or model units?")
            raise PathError(f"{what}: the path is {length:g} cm long: waypoints are in cm, {hint} "
                            f"(expected a length in [{MIN_LENGTH_CM:g} cm, {MAX_LENGTH_CM:g} cm])")

    # ------------------------------------------------------------ constructors
    @classmethod
    def from_waypoints(cls, points: Any, loop: bool = False) -> "RootPath":
        """The path through ``points`` (K, 2) cm, K >= 2; see the class.

        Example:
            >>> RootPath.from_waypoints([[0, 0], [0, 100]], loop=True).length_cm
            200.0
        """
        return cls(points, loop, what="path waypoints")

    @classmethod
    def from_velocity(cls, velocity: Any, fps: float) -> "RootPath":
        """The path a per-frame ground velocity traces from (0, 0).

        Args:
            velocity: (n, 2) cm/s per frame on the ground axes (a, b); frame i moves the
                root by ``velocity[i] / fps``.
            fps: frames per second (> 0).

        Example:
            >>> RootPath.from_velocity(np.tile([[0.0, 120.0]], (30, 1)), fps=30).length_cm
            120.0
        """
        if not (isinstance(fps, (int, float, np.number)) and math.isfinite(fps) and fps > 0):
            raise PathError(f"path velocity: fps must be a finite number > 0; found {fps!r}")
        v = _as_points(velocity, "path velocity")
        return cls(np.concatenate([np.zeros((1, 2)), np.cumsum(v / float(fps), axis=0)]),
                   what="path velocity")

    # -------------------------------------------------------------- properties
    @property
    def points(self) -> np.ndarray:
        """(K, 2) distinct waypoints in cm (a copy)."""
        return self._points.copy()

    @property
    def length_cm(self) -> float:
        """Total length in cm (closing segment included for a loop)."""
        return float(self._len.sum())

    def to_text(self) -> str:
        """The waypoints as :func:`parse_path` reads them, e.g. ``"0,0 300,0 300,300"``."""
        return " ".join(f"{a:g},{b:g}" for a, b in self._points)

    def __repr__(self) -> str:
        return (f"RootPath({len(self._points)} points, {self.length_cm:.1f} cm"
                f"{', loop' if self.loop else ''})")

    # ---------------------------------------------------------------- geometry
    def project(self, points_cm: Any) -> tuple[np.ndarray, np.ndarray]:
        """Nearest path point of each point: ``(distance, arc)``, each of shape (...,).

        ``arc`` is the arc length (cm from the first waypoint) of the nearest path point.
        Vectorised over points, in blocks that bound memory on long paths.
        """
        q = np.asarray(points_cm, dtype=np.float64)
        if q.ndim < 1 or q.shape[-1] != 2:
            raise PathError(f"RootPath.distance: expected (..., 2) ground points in cm; "
                            f"found shape {q.shape}")
        flat = q.reshape(-1, 2)
        dist, arc = np.empty(len(flat)), np.empty(len(flat))
        step = max(1, _BLOCK // len(self._len))
        for i in range(0, len(flat), step):   # blocks of points, not frames one by one
            r = flat[i:i + step, None, :] - self._start                 # (n, S, 2)
            t = np.clip((r * self._seg).sum(-1) / self._len ** 2, 0.0, 1.0)
            d = np.hypot(*np.moveaxis(r - t[..., None] * self._seg, -1, 0))
            k = d.argmin(axis=1)
            rows = np.arange(len(k))
            dist[i:i + step] = d[rows, k]
            arc[i:i + step] = self._cum[k] + t[rows, k] * self._len[k]
        return dist.reshape(q.shape[:-1]), arc.reshape(q.shape[:-1])

    def distance(self, points_cm: Any) -> np.ndarray:
        """Distance (cm) of each point (..., F, 2) cm to the polyline: shape (..., F).

        Example:
            >>> parse_path("0,0 100,0").distance(np.array([[50.0, -3.0], [-4.0, 3.0]])).tolist()
            [3.0, 5.0]
        """
        return self.project(points_cm)[0]

    def point_at(self, arc: Any) -> np.ndarray:
        """The path point at arc length ``arc`` (...,) cm: (..., 2). A loop wraps around; an
        open path continues its last segment past the end (and its first before the start)."""
        s = np.asarray(arc, dtype=np.float64)
        if self.loop:
            s = np.mod(s, self.length_cm)
        k = np.clip(np.searchsorted(self._cum, s, side="right") - 1, 0, len(self._len) - 1)
        t = (s - self._cum[k]) / self._len[k]
        return self._start[k] + t[..., None] * self._seg[k]


def parse_path(text: str, loop: bool = False) -> RootPath:
    """The path of a CLI ``--path`` string: waypoints ``a,b`` in cm separated by spaces.

    Args:
        text: e.g. ``"0,0 300,0 300,300"`` (semicolons also separate waypoints).
        loop: close the path.

    Raises:
        PathError: a waypoint that is not two numbers, or any :class:`RootPath` error.

    Example:
        >>> parse_path("0,0 300,0 300,300").points.tolist()
        [[0.0, 0.0], [300.0, 0.0], [300.0, 300.0]]
    """
    if not isinstance(text, str):
        raise PathError(f"--path: expected a string of waypoints like '0,0 300,0 300,300' (cm); "
                        f"found {type(text).__name__}")
    points = []
    for token in text.replace(";", " ").split():
        parts = token.split(",")
        try:
            if len(parts) != 2:
                raise ValueError
            points.append((float(parts[0]), float(parts[1])))
        except ValueError:
            raise PathError(f"--path: waypoint {token!r} is not 'a,b' (two numbers in cm); "
                            f"expected e.g. '0,0 300,0 300,300'") from None
    return RootPath(np.array(points, dtype=np.float64).reshape(-1, 2), loop, what="--path")


def _root_affine(representation: Any, normalizer: Any) -> tuple[np.ndarray, np.ndarray]:
    """(mean, scale) (3,) of the root channels: raw = normalised * scale + mean."""
    if normalizer is None:
        return np.zeros(3), np.ones(3)
    if isinstance(normalizer, (tuple, list)) and len(normalizer) == 2:
        mean, scale = (np.asarray(v, dtype=np.float64).reshape(-1) for v in normalizer)
    else:
        mean = np.asarray(getattr(normalizer, "mean_", None), dtype=np.float64).reshape(-1)
        scale = np.asarray(getattr(normalizer, "scale_", None), dtype=np.float64).reshape(-1)
    D = representation.n_features
    if mean.shape != scale.shape or mean.shape[0] not in (3, D):
        raise PathError(f"PathFollower: normalizer must be a fitted Normalizer or (mean, scale) of "
                        f"the 3 root channels or of all {D} features; found shapes {mean.shape} "
                        f"and {scale.shape}")
    if mean.shape[0] == D:
        mean, scale = mean[-3:], scale[-3:]
    if not (np.isfinite(mean).all() and np.isfinite(scale).all() and (scale > 0).all()):
        raise PathError(f"PathFollower: the root channels' mean/scale must be finite with scale > 0; "
                        f"found mean {mean.tolist()}, scale {scale.tolist()}")
    return mean, scale


def _feature_affine(representation: Any, normalizer: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """(mean, scale) (D,) of every feature, or None when only the root channels' are known."""
    D = representation.n_features
    if normalizer is None:
        return np.zeros(D), np.ones(D)
    if isinstance(normalizer, (tuple, list)):
        mean, scale = (np.asarray(v, dtype=np.float64).reshape(-1) for v in normalizer)
    else:
        mean = np.asarray(normalizer.mean_, dtype=np.float64).reshape(-1)
        scale = np.asarray(normalizer.scale_, dtype=np.float64).reshape(-1)
    return (mean, scale) if mean.shape[0] == D else None


def _foot_groups(representation: Any) -> list[list[int]] | None:
    """Per leg, the kept-joint indices of its foot joints (ankle and toes), or None when the
    rig's feet are not found by name (:func:`motionzoo.feet.find_feet`)."""
    from motionzoo.feet import FootError, find_feet

    try:
        feet = find_feet(representation.names, representation.parents)
    except FootError:
        return None
    where = {j: i for i, j in enumerate(representation.kept)}
    groups = []
    for ankle in feet.ankles:
        below = descendants(feet.parents, int(ankle))
        group = [where[int(j)] for j in feet.joints if below[int(j)] and int(j) in where]
        if group:
            groups.append(group)
    return groups or None


def seed_start(representation: Any, seed: Any) -> tuple[np.ndarray, np.ndarray]:
    """Pelvis ground position (N, 2) and facing (N,) at the last frame of global seed frames,
    in model units, as generation's decode continues from them.

    Args:
        representation: the model's ``LocalRepresentation``.
        seed: (N, T, 3J) or (T, 3J) global frames.

    Example:
        >>> pos, yaw = seed_start(rep, seed)                                 # doctest: +SKIP
    """
    x = np.asarray(seed, dtype=np.float64)
    x = x[None] if x.ndim == 2 else x
    feats, anchor = representation.encode(x)
    nk = len(representation.kept)
    turn = feats[..., 3 * nk + 2].copy()
    turn[..., 0] = 0.0
    yaw = anchor[:, 2] + turn.sum(axis=-1)
    g = to_joints(x[:, -1], representation.n_joints)[:, representation.pelvis]
    return np.stack([g[:, representation._a], g[:, representation._b]], axis=-1), yaw


class PathFollower:
    """The generation post hook that steers a ``local``-representation model along a path.

    Per frame (``__call__``): the frame's root channels are de-normalised; the character's
    ground position and facing are integrated exactly as ``LocalRepresentation.decode`` does
    (``pos += R(yaw_prev) (sideways, forward)``, then ``yaw += turn``); the nearest path point is
    found near the previous one (within about a lookahead, so a path that crosses itself is
    followed in order); the target is ``lookahead_cm`` further along the path; and the turning
    channel is set by pure pursuit, ``turn = 2 sin(e) v / d`` (``e`` the angle between the
    direction of travel and the target, ``v`` this frame's speed, ``d`` the distance to the
    target; full turn when the target is behind), clamped to ``max_turn``. The direction of
    travel is the facing plus the direction of the model's recent local velocity, so a model
    that walks sideways or backwards is steered by where it goes. With ``speed_cm_s`` the
    velocity is rescaled to it (its direction kept); without it the model keeps its own speed.

    With ``pivot`` the turn is made about the planted foot: each leg's foot point is the mean
    ground position of its foot joints (ankle and toes, found by name), the legs are weighted by
    ``softmax(-height / 1.5 cm)`` of their lowest foot joint, and the velocity gets
    ``R(model turn) f - R(written turn) f`` for that point ``f`` (the body's offset that keeps
    it in place). The pivot needs the feet's features de-normalised: a fitted Normalizer (or
    ``(mean, scale)`` of all features); given only the root channels' or on a rig whose feet
    are not found by name, the turn stays about the pelvis.

    Args:
        path: the :class:`RootPath` (cm, relative to ``position``).
        representation: the model's ``LocalRepresentation`` (with facing: ``"local"``).
        position: (N, 2) pelvis ground positions (a, b) at the seed's last frame, model units.
        yaw: (N,) facing at the seed's last frame (radians; 0 faces +b).
        normalizer: the model's fitted Normalizer, or ``(mean, scale)`` of the 3 root channels
            (or of all features), or None when frames are not normalised.
        cm_per_unit: centimetres per model unit.
        lookahead_cm: pursuit distance along the path.
        max_turn: largest turning rate written (radians per frame; 0.1 is 172 deg/s at 30 fps).
        speed_cm_s: commanded ground speed (cm/s) or None to keep the model's.
        fps: frames per second; needed with ``speed_cm_s``.
        pivot: turn about the planted foot rather than the pelvis (see above).

    Example:
        >>> pos, yaw = seed_start(rep, seed)                                 # doctest: +SKIP
        >>> follower = PathFollower(parse_path("0,0 300,0 300,300"), rep, pos, yaw,
        ...                         normalizer=norm, cm_per_unit=1.0)        # doctest: +SKIP
        >>> hook = follower.select(slice(0, 32))       # one batch of sequences # doctest: +SKIP
        >>> y = hook(y)                                # each generated (B, D) frame # doctest: +SKIP
    """

    def __init__(self, path: RootPath, representation: Any, position: Any, yaw: Any, *,
                 normalizer: Any = None, cm_per_unit: float = 1.0, lookahead_cm: float = 60.0,
                 max_turn: float = 0.1, speed_cm_s: float | None = None,
                 fps: float | None = None, pivot: bool = True) -> None:
        if not isinstance(path, RootPath):
            raise PathError(f"PathFollower: path must be a RootPath (RootPath.from_waypoints, "
                            f"parse_path); found {type(path).__name__}")
        if not getattr(representation, "facing", False) or not hasattr(representation, "kept"):
            found = "the 'global' representation" if representation is None else \
                type(representation).__name__
            if representation is not None and not getattr(representation, "facing", True):
                found += " without facing (root_velocity)"
            raise PathError(f"PathFollower: path control needs a model in the 'local' "
                            f"representation (root velocity in its facing frame and turning); "
                            f"found {found}")
        pos = np.asarray(position, dtype=np.float64)
        pos = pos[None] if pos.ndim == 1 else pos
        yw = np.asarray(yaw, dtype=np.float64).reshape(-1)
        if pos.ndim != 2 or pos.shape[1] != 2 or pos.shape[0] != yw.shape[0]:
            raise PathError(f"PathFollower: position must be (N, 2) and yaw (N,); found shapes "
                            f"{pos.shape} and {yw.shape}")
        if not (np.isfinite(pos).all() and np.isfinite(yw).all()):
            raise PathError("PathFollower: the start position and yaw must be finite")
        for name, value, lo in (("cm_per_unit", cm_per_unit, 0.0), ("lookahead_cm", lookahead_cm, 0.0),
                                ("max_turn", max_turn, 0.0)):
            if not (isinstance(value, (int, float, np.number)) and math.isfinite(value) and value > lo):
                raise PathError(f"PathFollower: {name} must be a finite number > {lo:g}; found {value!r}")
        if speed_cm_s is not None:
            if not (isinstance(speed_cm_s, (int, float, np.number)) and math.isfinite(speed_cm_s)
                    and speed_cm_s >= 0):
                raise PathError(f"PathFollower: speed_cm_s must be a number >= 0 (cm/s) or None; "
                                f"found {speed_cm_s!r}")
            if not (isinstance(fps, (int, float, np.number)) and math.isfinite(fps) and fps > 0):
                raise PathError(f"PathFollower: speed_cm_s needs fps (frames per second > 0); "
                                f"found fps={fps!r}")
        self.path, self.representation = path, representation
        self.origin, self.yaw0 = pos, yw
        self.cm_per_unit, self.lookahead_cm = float(cm_per_unit), float(lookahead_cm)
        self.max_turn = float(max_turn)
        self.speed_cm_s, self.fps = speed_cm_s, fps
        self.mean, self.scale = _root_affine(representation, normalizer)
        self._col = 3 * len(representation.kept)
        self.pivot = bool(pivot)
        groups = _foot_groups(representation) if self.pivot else None
        affine = _feature_affine(representation, normalizer) if groups else None
        if groups is None or affine is None:
            self._feet = None
        else:   # the columns (a, b, up) of every foot joint, and the legs' averaging matrix
            joints = sorted({j for g in groups for j in g})
            axes = (representation._a, representation._b, representation._u)
            cols = np.array([[3 * j + k for k in axes] for j in joints])          # (K, 3)
            legs = np.zeros((len(groups), len(joints)))
            for i, g in enumerate(groups):
                legs[i, [joints.index(j) for j in g]] = 1.0 / len(g)
            self._feet = {"cols": cols, "legs": legs, "mean": affine[0][cols], "scale": affine[1][cols],
                          "sigma": 1.5 / self.cm_per_unit}
        self.arc0 = path.project(np.zeros((1, 2)))[1].repeat(len(yw))
        self._rows = slice(None)
        self._state: dict[str, torch.Tensor] | None = None
        self._history: list[torch.Tensor] = []
        self._parts: list[PathFollower] = []

    # ---------------------------------------------------------------- batches
    def select(self, rows: slice) -> "PathFollower":
        """The hook for one batch of sequences (generation runs in batches), with its own state.

        Use one follower per generation: every batch handed out is kept for :meth:`trajectory`.
        """
        other = object.__new__(PathFollower)
        other.__dict__.update(self.__dict__)
        idx = np.arange(len(self.yaw0))[rows]
        other.origin, other.yaw0, other.arc0 = self.origin[idx], self.yaw0[idx], self.arc0[idx]
        other._rows, other._state, other._history, other._parts = rows, None, [], []
        self._parts.append(other)
        return other

    def trajectory(self) -> np.ndarray:
        """(N, F, 2) integrated pelvis ground path (cm, relative to the start) of the F frames
        seen so far; a follower that handed out batches (:meth:`select`) joins theirs in order."""
        if self._parts and not self._history:
            return np.concatenate([p.trajectory() for p in self._parts], axis=0)
        if not self._history:
            return np.zeros((len(self.yaw0), 0, 2))
        return torch.stack(self._history, dim=1).cpu().numpy()

    # ------------------------------------------------------------- one frame
    def _init_state(self, device: torch.device) -> dict[str, torch.Tensor]:
        def t(x):
            return torch.as_tensor(np.asarray(x, dtype=np.float64), device=device)

        path = self.path
        B = len(self.yaw0)
        self._state = {
            "pos": torch.zeros(B, 2, dtype=torch.float64, device=device),   # cm from the start
            "yaw": t(self.yaw0), "arc": t(self.arc0),
            "dir": torch.zeros(B, 2, dtype=torch.float64, device=device),   # recent local velocity
            "start": t(path._start), "seg": t(path._seg), "len": t(path._len), "cum": t(path._cum),
            "mean": t(self.mean), "scale": t(self.scale)}
        if self._feet is not None:
            self._state.update({"foot_" + k: t(v) for k, v in self._feet.items() if k != "cols"})
            self._state["foot_cols"] = torch.as_tensor(self._feet["cols"], device=device)
        return self._state

    def _pivot_point(self, st: dict, y: torch.Tensor) -> torch.Tensor:
        """(B, 2) ground point (a, b) in the frame's facing, relative to the pelvis, of the
        planted foot: the legs' foot points weighted by how low each leg is."""
        K = st["foot_cols"].shape[0]
        p = y[:, st["foot_cols"].reshape(-1)].double().reshape(-1, K, 3) * st["foot_scale"] \
            + st["foot_mean"]                                                  # (B, K, 3)
        legs = st["foot_legs"]                                                   # (L, K)
        inf = torch.tensor(math.inf, dtype=p.dtype, device=p.device)
        low = torch.where(legs > 0, p[:, None, :, 2], inf).amin(dim=-1)         # (B, L)
        w = torch.softmax(-low / st["foot_sigma"], dim=-1)
        point = torch.einsum("lk,bkc->blc", legs, p[..., :2])                  # (B, L, 2)
        return (w[..., None] * point).sum(dim=1)

    def _point_at(self, st: dict, s: torch.Tensor) -> torch.Tensor:
        if self.path.loop:
            s = torch.remainder(s, self.path.length_cm)
        k = (torch.searchsorted(st["cum"], s, right=True) - 1).clamp(0, len(self.path._len) - 1)
        t = (s - st["cum"][k]) / st["len"][k]
        return st["start"][k] + t[:, None] * st["seg"][k]

    def _progress(self, st: dict, p: torch.Tensor) -> torch.Tensor:
        """Arc length of the nearest path point within a window about the last one."""
        L, S = self.path.length_cm, len(self.path._len)
        ahead = min(self.lookahead_cm, L / 4) if self.path.loop else self.lookahead_cm
        back = min(self.lookahead_cm / 2, L / 4) if self.path.loop else self.lookahead_cm / 2
        prev = st["arc"]
        c = st["cum"].expand(len(prev), S)
        if self.path.loop:   # the copy of each segment (lap) nearest the last progress
            c = c + L * torch.round((prev[:, None] - st["cum"] - st["len"] / 2) / L)
        lo = ((prev[:, None] - back - c) / st["len"]).clamp(0.0, 1.0)
        hi = ((prev[:, None] + ahead - c) / st["len"]).clamp(max=1.0)
        if not self.path.loop:   # past the end the last segment goes on
            lo[:, -1] = ((prev - back - c[:, -1]) / st["len"][-1]).clamp_min(0.0)
            hi[:, -1] = (prev + ahead - c[:, -1]) / st["len"][-1]
        r = p[:, None, :] - st["start"]                                  # (B, S, 2)
        t = ((r * st["seg"]).sum(-1) / st["len"] ** 2)
        t = torch.minimum(torch.maximum(t, lo), hi)
        d = ((r - t[..., None] * st["seg"]) ** 2).sum(-1)
        d = torch.where(lo <= hi, d, torch.full_like(d, math.inf))
        k = d.argmin(dim=1)
        rows = torch.arange(len(k), device=p.device)
        return c[rows, k] + t[rows, k] * st["len"][k]

    def __call__(self, y: torch.Tensor) -> torch.Tensor:
        if y.ndim != 2 or y.shape[0] != len(self.yaw0) or y.shape[1] < self._col + 3:
            raise PathError(f"PathFollower: expected ({len(self.yaw0)}, {self.representation.n_features}) "
                            f"frames (this hook's sequences x features); found {tuple(y.shape)}")
        st = self._state or self._init_state(y.device)
        cols = slice(self._col, self._col + 3)
        mean, scale = st["mean"], st["scale"]
        m_y, s_y = mean.to(y.dtype), scale.to(y.dtype)

        def read(c):   # de-normalised as generation's inverse_transform does it, in y's dtype
            return (out[:, c] * s_y[c - self._col] + m_y[c - self._col]).double()

        out = y.clone()
        raw = (y[:, cols] * s_y + m_y).double()                          # (B, 3) model units
        va, vb = raw[:, 0], raw[:, 1]
        if self.speed_cm_s is not None:
            want = self.speed_cm_s / self.fps / self.cm_per_unit        # units per frame
            n = torch.hypot(va, vb)
            moving = n > 1e-9
            va = torch.where(moving, va * want / n.clamp_min(1e-9), torch.zeros_like(va))
            vb = torch.where(moving, vb * want / n.clamp_min(1e-9), torch.full_like(vb, want))
            out[:, self._col] = ((va - mean[0]) / scale[0]).to(y.dtype)
            out[:, self._col + 1] = ((vb - mean[1]) / scale[1]).to(y.dtype)
            # integrate what is written (and decoded), float rounding included
            va, vb = read(self._col), read(self._col + 1)
        yaw = st["yaw"]
        c, s = torch.cos(yaw), torch.sin(yaw)
        step = torch.stack([va * c + vb * s, -va * s + vb * c], dim=1) * self.cm_per_unit
        st["pos"] = p = st["pos"] + step
        st["dir"] = 0.9 * st["dir"] + 0.1 * torch.stack([va, vb], dim=1)
        st["arc"] = self._progress(st, p)
        target = self._point_at(st, st["arc"] + self.lookahead_cm)
        to = target - p
        phi = torch.atan2(st["dir"][:, 0], st["dir"][:, 1])            # travel vs facing
        err = torch.atan2(to[:, 0], to[:, 1]) - (yaw + phi)
        err = torch.atan2(torch.sin(err), torch.cos(err))
        dist = torch.hypot(to[:, 0], to[:, 1]).clamp_min(1e-6)
        speed = torch.hypot(step[:, 0], step[:, 1])
        turn = 2.0 * torch.sin(err) * speed / dist
        turn = torch.where(err.abs() > math.pi / 2, torch.sign(err) * self.max_turn, turn)
        turn = turn.clamp(-self.max_turn, self.max_turn)
        out[:, self._col + 2] = ((turn - mean[2]) / scale[2]).to(y.dtype)
        written = read(self._col + 2)
        if self._feet is not None:   # turn about the planted foot: shift the body to keep it
            f = self._pivot_point(st, y)
            own = raw[:, 2]

            def rot(th):
                c_, s_ = torch.cos(th), torch.sin(th)
                return torch.stack([f[:, 0] * c_ + f[:, 1] * s_, -f[:, 0] * s_ + f[:, 1] * c_], dim=1)

            d = rot(own) - rot(written)
            out[:, self._col] = ((va + d[:, 0] - mean[0]) / scale[0]).to(y.dtype)
            out[:, self._col + 1] = ((vb + d[:, 1] - mean[1]) / scale[1]).to(y.dtype)
            va2, vb2 = read(self._col), read(self._col + 1)   # what is decoded, rounding included
            st["pos"] = p = p - step + torch.stack([va2 * c + vb2 * s, -va2 * s + vb2 * c],
                                                   dim=1) * self.cm_per_unit
        st["yaw"] = yaw + written
        self._history.append(p)
        return out


def root_path_cm(global_frames: Any, representation: Any, cm_per_unit: float = 1.0,
                 origin: Any = None) -> np.ndarray:
    """The pelvis ground trajectory (..., F, 2) in cm of global frames (..., F, 3J).

    Args:
        global_frames: generated (or any) global joint-major frames.
        representation: gives the pelvis (``rep.pelvis``) and the ground axes.
        cm_per_unit: centimetres per model unit.
        origin: (..., 2) model-unit ground point subtracted per sequence (e.g.
            ``PathFollower.origin``); None takes each sequence's first frame.

    Example:
        >>> root_path_cm(frames, rep, 1.0, follower.origin)                 # doctest: +SKIP
    """
    x = np.asarray(global_frames, dtype=np.float64)
    P = to_joints(x, representation.n_joints, name="root_path_cm: global_frames")
    g = P[..., representation.pelvis, :][..., [representation._a, representation._b]]
    o = g[..., 0, :] if origin is None else np.asarray(origin, dtype=np.float64)
    if o.shape != g.shape[:-2] + (2,):
        raise PathError(f"root_path_cm: origin must be {g.shape[:-2] + (2,)} (one ground point per "
                        f"sequence, model units); found {o.shape}")
    return (g - o[..., None, :]) * float(cm_per_unit)


def path_error(global_frames: Any, path: RootPath, representation: Any, cm_per_unit: float = 1.0,
               origin: Any = None) -> float:
    """Mean distance (cm) of the generated root from the commanded path, over frames and sequences.

    Args:
        global_frames: (..., F, 3J) generated global frames.
        path: the commanded :class:`RootPath`.
        representation, cm_per_unit, origin: as :func:`root_path_cm` (origin: the pelvis ground
            position at the seed's last frame, ``PathFollower.origin``).

    Example:
        >>> path_error(frames, path, rep, 1.0, follower.origin)              # doctest: +SKIP
        12.3
    """
    return float(path.distance(root_path_cm(global_frames, representation, cm_per_unit, origin)).mean())
