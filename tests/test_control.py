"""Path control (motionzoo.control): paths, their errors, and the follower on a fake model."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from motionzoo.control import (
    PathError,
    PathFollower,
    RootPath,
    parse_path,
    path_error,
    root_path_cm,
    seed_start,
)
from motionzoo.data.normalization import Normalizer
from motionzoo.data.representation import LocalRepresentation
from motionzoo.synthesis import _RootCarry

NAMES = ["Root", "Hips", "LeftUpLeg", "RightUpLeg"]   # Root: static, above the pelvis
PARENTS = [-1, 0, 1, 1]
CM = 2.54                                              # model units are inches


def _rep():
    return LocalRepresentation(NAMES, PARENTS)


def _seed(start, yaw, n=20, step=1.5):
    """(N, n, 12) global Y-up frames walking straight ahead from ``start`` (N, 2) facing ``yaw``."""
    start, yaw = np.asarray(start, float), np.asarray(yaw, float)
    fwd = np.stack([np.sin(yaw), np.cos(yaw)], -1)            # (N, 2): facing on (x, z)
    across = np.stack([np.cos(yaw), -np.sin(yaw)], -1)        # left hip minus right hip
    g = start[:, None] + (np.arange(n) - n + 1)[None, :, None] * step * fwd[:, None]
    P = np.zeros((len(yaw), n, 4, 3))
    P[:, :, 0] = [5.0, 0.0, -7.0]
    for j, side, h in ((1, 0.0, 36.0), (2, 4.0, 35.0), (3, -4.0, 35.0)):
        P[:, :, j, 0] = g[..., 0] + side * across[:, None, 0]
        P[:, :, j, 2] = g[..., 1] + side * across[:, None, 1]
        P[:, :, j, 1] = h
    return P.reshape(len(yaw), n, 12)


def _normalizer(rep, rng):
    D = rep.n_features
    return Normalizer().fit(rng.normal(rng.uniform(-2, 2, D), rng.uniform(0.5, 3, D), (400, D)))


def _run(path, start, yaw, n_frames, root_cm=(0.0, 4.0), batch=None, **kw):
    """Generate with a fake model whose frames say 'move root_cm (sideways, forward) cm per
    frame, turn 0', through a PathFollower; returns (follower, global frames, produced features)."""
    rep, rng = _rep(), np.random.default_rng(0)
    seed = _seed(start, yaw)
    feats, anchor = rep.encode(seed)
    norm = _normalizer(rep, rng)
    frame = feats[:, -1].copy()
    frame[:, -3:] = [root_cm[0] / CM, root_cm[1] / CM, 0.0]
    fake = torch.as_tensor(norm.transform(frame), dtype=torch.float32)
    pos, yw = seed_start(rep, seed)
    follower = PathFollower(path, rep, pos, yw, normalizer=norm, cm_per_unit=CM, **kw)
    N = len(yw)
    batch = batch or N
    out = np.empty((N, n_frames, rep.n_features), np.float32)
    for lo in range(0, N, batch):
        hook = follower.select(slice(lo, lo + batch))
        frames = [hook(fake[lo:lo + batch]) for _ in range(n_frames)]
        out[lo:lo + batch] = torch.stack(frames, 1).numpy()
    raw = np.asarray(norm.inverse_transform(out), np.float32)
    frames = _RootCarry(rep, feats, anchor).decode(raw)          # as generate decodes
    return follower, frames, raw


def _circle(circumference=1000.0, k=24, heading=0.0):
    """A loop of k waypoints through (0, 0), tangent there to ``heading`` (0: +b), turning left."""
    R = circumference / (2 * math.pi)
    th = np.arange(k) * 2 * math.pi / k
    local = np.stack([R - R * np.cos(th), R * np.sin(th)], -1)   # tangent +b at 0, centre (R, 0)
    c, s = math.cos(heading), math.sin(heading)
    return RootPath.from_waypoints(local @ np.array([[c, -s], [s, c]]), loop=True)


# ------------------------------------------------------------------------- the follower
def test_follower_keeps_a_constant_speed_walker_on_a_10_m_loop_and_decode_agrees():
    path = _circle(heading=0.3)
    follower, frames, _ = _run(path, [[30.0, -12.0], [-3.0, 4.0]], [0.3, 0.3], 600)
    traj = follower.trajectory()
    assert traj.shape == (2, 600, 2)
    # the follower integrates exactly as decode: the generated pelvis path is its own
    np.testing.assert_allclose(root_path_cm(frames, _rep(), CM, follower.origin), traj, atol=1e-4)
    err = path_error(frames, path, _rep(), CM, follower.origin)
    assert err < 5.0                       # measured 0.7 cm
    assert path.distance(traj).max() < 5.0
    # the model's own speed is kept: 4 cm per frame, 2400 cm = more than 2 laps
    np.testing.assert_allclose(np.linalg.norm(np.diff(traj, axis=1), axis=-1), 4.0, rtol=1e-5)


def test_follower_turns_the_corner_of_an_open_path_and_batches_keep_their_own_state():
    path = parse_path("0,0 300,0 300,300")
    yaw = [math.pi / 2, 0.0, math.pi / 2]      # facing +a (along the first leg); or +b: 90 deg off
    follower, frames, _ = _run(path, [[0.0, 0.0], [10.0, 20.0], [-5.0, 1.0]], yaw, 140, batch=2)
    traj = follower.trajectory()
    assert traj.shape == (3, 140, 2)
    np.testing.assert_allclose(root_path_cm(frames, _rep(), CM, follower.origin), traj, atol=1e-4)
    err = path.distance(traj).mean(axis=1)
    assert err[0] < 5.0 and err[2] < 5.0 and err[1] < 20.0   # measured 1.8, 1.8, 10.8 cm
    np.testing.assert_allclose(err[0], err[2], atol=1e-6)     # same start facing, same answer
    # 560 cm walked, the corner cut a little: on the second leg, near its end
    assert abs(traj[0, -1, 0] - 300.0) < 3.0 and 260.0 < traj[0, -1, 1] < 300.0


def test_follower_goes_on_along_the_last_segment_past_the_end():
    follower, _, _ = _run(parse_path("0,0 200,0"), [[0.0, 0.0]], [math.pi / 2], 100)
    end = follower.trajectory()[0, -1]
    np.testing.assert_allclose(end, [400.0, 0.0], atol=0.5)


def test_follower_sets_a_commanded_speed_and_steers_a_sideways_walker_by_where_it_goes():
    path = _circle(heading=0.0)
    follower, frames, raw = _run(path, [[0.0, 0.0]], [0.0], 300, speed_cm_s=90.0, fps=30)
    traj = follower.trajectory()
    np.testing.assert_allclose(np.linalg.norm(np.diff(traj, axis=1), axis=-1), 3.0, rtol=1e-5)
    np.testing.assert_allclose(np.hypot(raw[..., -3], raw[..., -2]) * CM, 3.0, rtol=1e-5)
    assert path.distance(traj).mean() < 5.0
    # a model that only side-steps to its right, facing +a, so moving +b at the start
    side, _, _ = _run(path, [[0.0, 0.0]], [math.pi / 2], 600, root_cm=(-4.0, 0.0))
    assert path.distance(side.trajectory()).mean() < 5.0       # measured 0.7 cm


def test_turns_are_clamped_to_max_turn():
    _, _, raw = _run(parse_path("0,0 0,-300"), [[0.0, 0.0]], [0.0], 50, max_turn=0.02)
    assert np.abs(raw[0, :, -1]).max() <= 0.02 + 1e-6
    assert np.isclose(np.abs(raw[0, 0, -1]), 0.02, atol=1e-6)   # target behind: full turn


FOOT_NAMES = ["Root", "Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg", "RightLeg", "RightFoot"]
FOOT_PARENTS = [-1, 0, 1, 2, 3, 1, 5, 6]


def _feet_seed(left_height, right_height, n=20):
    """(1, n, 24) global Y-up frames walking +z, facing +z, the feet at the given heights."""
    offsets = [(0, 36, 0), (4, 34, 0), (4, 18, 0), (12, left_height, 3), (-4, 34, 0), (-4, 18, 0),
               (-10, right_height, -2)]
    P = np.zeros((1, n, 8, 3))
    P[:, :, 0] = [5.0, 0.0, -7.0]
    P[0, :, 1:] = np.array(offsets, float)
    P[0, :, 1:, 2] += 1.5 * np.arange(n)[:, None]
    return P.reshape(1, n, 24)


@pytest.mark.parametrize("planted", ["LeftFoot", "RightFoot"])
def test_pivot_turns_the_body_about_the_planted_foot(planted):
    rep = LocalRepresentation(FOOT_NAMES, FOOT_PARENTS)
    heights = (1.0, 9.0) if planted == "LeftFoot" else (9.0, 1.0)
    seed = _feet_seed(*heights)
    feats, anchor = rep.encode(seed)
    norm = _normalizer(rep, np.random.default_rng(1))
    own = feats[:, -1].copy()
    own[:, -3:] = [0.0, 1.5, 0.004]                        # the model: straight on, turning a little
    y = torch.as_tensor(norm.transform(own), dtype=torch.float32)
    pos, yaw = seed_start(rep, seed)
    path = parse_path("0,0 0,40 -300,40")                 # a hard left ahead: the follower turns
    j = FOOT_NAMES.index(planted)
    other = FOOT_NAMES.index("RightFoot" if planted == "LeftFoot" else "LeftFoot")
    feet = {}
    for pivot in (True, False):
        hook = PathFollower(path, rep, pos, yaw, normalizer=norm, cm_per_unit=CM, pivot=pivot)
        written = np.asarray(norm.inverse_transform(hook(y).numpy()), np.float32)
        assert abs(written[0, -1] - 0.004) > 0.05        # the turn was overwritten, by a lot
        frames = {k: _RootCarry(rep, feats, anchor).decode(f[:, None])[0, 0].reshape(8, 3)
                  for k, f in (("own", own.astype(np.float32)), ("written", written))}
        feet[pivot] = frames
        # the trajectory is what decode makes of the written frame
        np.testing.assert_allclose(root_path_cm(frames["written"].reshape(1, 1, 24), rep, CM,
                                                hook.origin)[0], hook.trajectory()[0], atol=1e-4)
    # with the pivot the planted foot stays where the model's own turn put it (the raised one's
    # weight is exp(-8 / (1.5 / 2.54)): 1e-6); about the pelvis it slides by its offset x turn
    kept = feet[True]
    np.testing.assert_allclose(kept["written"][j, [0, 2]], kept["own"][j, [0, 2]], atol=1e-3)
    assert np.linalg.norm(kept["written"][other, [0, 2]] - kept["own"][other, [0, 2]]) > 1.0
    slid = feet[False]
    assert np.linalg.norm(slid["written"][j, [0, 2]] - slid["own"][j, [0, 2]]) > 1.0
    np.testing.assert_allclose(slid["written"][1, [0, 2]], slid["own"][1, [0, 2]], atol=1e-4)


def test_pivot_needs_the_feet_and_their_features():
    rep = LocalRepresentation(FOOT_NAMES, FOOT_PARENTS)
    seed = _feet_seed(1.0, 9.0)
    pos, yaw = seed_start(rep, seed)
    path = parse_path("0,0 0,300")
    norm = _normalizer(rep, np.random.default_rng(1))
    assert PathFollower(path, rep, pos, yaw, normalizer=norm)._feet is not None
    # only the root channels' affine: the feet cannot be read, the turn stays about the pelvis
    roots = (norm.mean_[-3:], norm.scale_[-3:])
    assert PathFollower(path, rep, pos, yaw, normalizer=roots)._feet is None
    assert PathFollower(path, _rep(), *seed_start(_rep(), _seed([[0.0, 0.0]], [0.0])))._feet is None


# ------------------------------------------------------------------------ paths, geometry
def test_distance_exact_values_on_a_polyline_and_a_loop():
    open_ = parse_path("0,0 100,0 100,100")
    pts = np.array([[[50.0, 10.0], [110.0, 50.0]], [[150.0, 150.0], [-30.0, 40.0]]])
    np.testing.assert_allclose(open_.distance(pts), [[10.0, 10.0], [50 * math.sqrt(2), 50.0]])
    square = RootPath.from_waypoints([[0, 0], [100, 0], [100, 100], [0, 100]], loop=True)
    assert square.length_cm == 400.0
    np.testing.assert_allclose(square.distance(np.array([-10.0, 50.0])), 10.0)
    np.testing.assert_allclose(RootPath(square.points).distance(np.array([-10.0, 50.0])),
                               math.hypot(10, 50))
    d, arc = open_.project(np.array([[100.0, 30.0], [-5.0, 0.0]]))
    np.testing.assert_allclose(arc, [130.0, 0.0])
    np.testing.assert_allclose(square.point_at(np.array([450.0, 390.0])), [[50.0, 0.0], [0.0, 10.0]])
    np.testing.assert_allclose(open_.point_at(np.array([250.0])), [[100.0, 150.0]])   # extended


def test_parse_path_round_trip_and_from_velocity():
    path = parse_path("0,0 300,0 300,300")
    assert path.points.tolist() == [[0, 0], [300, 0], [300, 300]] and path.length_cm == 600.0
    assert parse_path(path.to_text()).points.tolist() == path.points.tolist()
    assert parse_path("0,0;12.5,-40 80,1e2").points.tolist() == [[0, 0], [12.5, -40], [80, 100]]
    v = np.concatenate([np.tile([[120.0, 0.0]], (30, 1)), np.tile([[0.0, 60.0]], (60, 1))])
    vp = RootPath.from_velocity(v, fps=30)
    assert math.isclose(vp.length_cm, 240.0) and vp.points[-1].tolist() == [120.0, 120.0]


@pytest.mark.parametrize("points, match", [
    ([[0, 0], [0.1, 0]], r"the path is 0\.1 cm long: waypoints are in cm, did you give metres\?"),
    ([[0, 0], [3, 0], [3, 3]], r"the path is 6 cm long: waypoints are in cm"),
    ([[0, 0], [2e7, 0]], r"the path is 2e\+07 cm long: waypoints are in cm, did you give millimetres"),
    ([[0, 0, 0], [100, 0, 0]], r"expected a \(K, 2\) array .* found shape \(2, 3\)"),
    ([0, 100], r"found shape \(2,\)"),
    ([[0, 0], [100, float("nan")]], r"every point must be finite; point 1 is \[100.0, nan\]"),
    ([[5, 5], [5, 5], [5, 5]], r"at least 2 distinct waypoints; found 1"),
    ([[0, 0]], r"at least 2 distinct waypoints; found 1"),
    ("abc", r"not numeric"),
])
def test_path_errors_name_value_expected_and_found(points, match):
    with pytest.raises(PathError, match=match):
        RootPath.from_waypoints(points)
    assert issubclass(PathError, ValueError)


def test_parse_path_and_velocity_errors():
    with pytest.raises(PathError, match=r"waypoint '300' is not 'a,b'"):
        parse_path("0,0 300")
    with pytest.raises(PathError, match=r"waypoint '1,x' is not 'a,b'"):
        parse_path("0,0 1,x")
    with pytest.raises(PathError, match=r"the path is 3 cm long.*did you give metres"):
        parse_path("0,0 3,0")
    with pytest.raises(PathError, match=r"at least 2 distinct waypoints; found 0"):
        parse_path("")
    with pytest.raises(PathError, match=r"fps must be a finite number > 0; found 0"):
        RootPath.from_velocity(np.ones((5, 2)), fps=0)
    with pytest.raises(PathError, match=r"path velocity: expected a \(K, 2\)"):
        RootPath.from_velocity(np.ones((5, 3)), fps=30)
    with pytest.raises(PathError, match=r"expected \(\.\.\., 2\) ground points"):
        parse_path("0,0 100,0").distance(np.ones((4, 3)))


def test_follower_errors():
    path, rep = parse_path("0,0 300,0"), _rep()
    with pytest.raises(PathError, match="needs a model in the 'local' representation.*root_velocity"):
        PathFollower(path, LocalRepresentation(NAMES, PARENTS, facing=False), [[0, 0]], [0])
    with pytest.raises(PathError, match="needs a model in the 'local' representation.*global"):
        PathFollower(path, None, [[0, 0]], [0])
    with pytest.raises(PathError, match=r"position must be \(N, 2\) and yaw \(N,\); "
                                        r"found shapes \(1, 2\) and \(2,\)"):
        PathFollower(path, rep, [[0, 0]], [0, 1])
    with pytest.raises(PathError, match="speed_cm_s needs fps"):
        PathFollower(path, rep, [[0, 0]], [0], speed_cm_s=100)
    with pytest.raises(PathError, match="cm_per_unit must be a finite number > 0; found -1"):
        PathFollower(path, rep, [[0, 0]], [0], cm_per_unit=-1)
    with pytest.raises(PathError, match=r"\(mean, scale\) of the 3 root channels or of all 12 "
                                        r"features; found shapes \(5,\)"):
        PathFollower(path, rep, [[0, 0]], [0], normalizer=(np.zeros(5), np.ones(5)))
    with pytest.raises(PathError, match="must be a RootPath"):
        PathFollower([[0, 0], [100, 0]], rep, [[0, 0]], [0])
    hook = PathFollower(path, rep, [[0, 0], [1, 1]], [0, 0]).select(slice(0, 1))
    with pytest.raises(PathError, match=r"expected \(1, 12\) frames .* found \(2, 12\)"):
        hook(torch.zeros(2, 12))
    with pytest.raises(PathError, match=r"origin must be \(2, 2\)"):
        root_path_cm(np.zeros((2, 5, 12)), rep, 1.0, np.zeros(2))


def test_seed_start_is_where_generation_continues_from():
    rep = _rep()
    seed = _seed([[30.0, -12.0]], [2.5])
    pos, yaw = seed_start(rep, seed)
    np.testing.assert_allclose(pos, [[30.0, -12.0]], atol=1e-9)
    np.testing.assert_allclose(np.angle(np.exp(1j * (yaw - 2.5))), 0.0, atol=1e-9)


def test_follower_keeps_to_the_order_of_a_path_that_crosses_itself():
    t = np.arange(64) * 2 * math.pi / 64
    eight = RootPath.from_waypoints(np.stack([200 * np.sin(2 * t), 300 * np.sin(t)], -1), loop=True)
    yaw = math.atan2(400.0, 300.0)             # the tangent at the start
    follower, frames, _ = _run(eight, [[0.0, 0.0]], [yaw], 500)
    traj = follower.trajectory()[0]
    assert path_error(frames, eight, _rep(), CM, follower.origin) < 5.0
    # both lobes, in the path's order: first the +b one, then (after the crossing) the -b one
    top, bottom = int(traj[:, 1].argmax()), int(traj[:, 1].argmin())
    assert traj[top, 1] > 280 and traj[bottom, 1] < -280 and top < bottom
