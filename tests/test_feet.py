"""Foot contact, foot skate, ground penetration and foot locking (motionzoo.feet)."""
from __future__ import annotations

import keras
import numpy as np
import pytest

import motionzoo
from conftest import REAL_FAMILIES
from motionzoo import feet, metrics
from motionzoo.bvh import read_bvh
from motionzoo.evaluation import GROUND_TRUTH, evaluate_models
from motionzoo.feet import FootError, detect_contacts, find_feet, fix_feet, foot_skate, ground_penetration

NAMES = ["Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "RightUpLeg", "RightLeg", "RightFoot",
         "RightToeBase", "Spine", "Head"]
PARENTS = np.array([-1, 0, 1, 2, 3, 0, 5, 6, 7, 0, 9])
FOOT = {"LeftFoot": 3, "LeftToeBase": 4, "RightFoot": 7, "RightToeBase": 8}
FPS = 30.0
PERIOD, STANCE = 30, 20            # frames per gait cycle, of which the foot stands this many
SHIN = THIGH = 45.0                # cm; leg length 90: speed threshold 0.6 * 90 = 54 cm/s = 1.8 cm/frame


def _knee(hip: np.ndarray, ankle: np.ndarray) -> np.ndarray:
    """The knee at THIGH from the hip and SHIN from the ankle, bent forward (+x) in the x-y plane."""
    v = ankle - hip
    d = np.linalg.norm(v, axis=-1, keepdims=True)
    n = np.stack([-v[..., 1], v[..., 0], np.zeros_like(v[..., 0])], axis=-1) / d
    return (hip + ankle) / 2 + n * np.sqrt(THIGH ** 2 - (d / 2) ** 2)


def walk(frames: int = 150, slide: float = 0.0):
    """(frames, 11, 3) synthetic walk, x forward, y up, cm, 30 fps, and the true stance masks.

    The hips move 1 cm per frame; each foot stands still on the ground for 20 frames of every
    30 (the right foot half a cycle later), then swings 30 cm forward, lifted, in 10 frames
    (2.7 cm per frame). ``slide``: a standing foot slides forward this much per frame.
    Bone lengths are the same in every frame.
    """
    t = np.arange(frames, dtype=np.float64)
    pos = np.zeros((frames, 11, 3))
    pos[:, 0] = np.stack([t, np.full(frames, 90.0), np.zeros(frames)], axis=-1)
    pos[:, 9] = pos[:, 0] + [0, 20, 0]
    pos[:, 10] = pos[:, 9] + [0, 30, 0]
    stance = {}
    for side, (up_leg, knee, ankle, toe, offset, z) in {"Left": (1, 2, 3, 4, 0, 10.0),
                                                         "Right": (5, 6, 7, 8, 15, -10.0)}.items():
        s = (t + offset) % PERIOD
        cycle = (t + offset) // PERIOD
        plant = cycle * PERIOD - offset + 10                 # the hips pass over it mid-stance
        standing = s < STANCE
        k = s - STANCE
        x = np.where(standing, plant + slide * s, plant + slide * (STANCE - 1)
                     + (PERIOD - slide * (STANCE - 1)) * (k + 1) / 11)
        y = np.where(standing, 8.0, 8.0 + 20 * np.sin(np.pi * (k + 1) / 11))
        pos[:, up_leg] = pos[:, 0] + [0, -5, z]
        pos[:, ankle] = np.stack([x, y, np.full(frames, z)], axis=-1)
        pos[:, toe] = pos[:, ankle] + [12, -8, 0]
        pos[:, knee] = _knee(pos[:, up_leg], pos[:, ankle])
        stance[side] = standing
    return pos, stance


def expected_contacts(stance) -> np.ndarray:
    """(F, 4) in find_feet order: LeftFoot, LeftToeBase, RightFoot, RightToeBase."""
    return np.stack([stance["Left"], stance["Left"], stance["Right"], stance["Right"]], axis=-1)


# --- which joints are feet ------------------------------------------------------------------
EXPECTED_FEET = {
    "bandai_namco_dataset1": ["Foot_L", "Toes_L", "Foot_R", "Toes_R"],
    "cmu_bvh11": ["LeftAnkle", "LeftToe", "RightAnkle", "RightToe"],
    "cmu_fairmotion": ["LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase"],
    "xia_deep_motion_editing": ["LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase"],
    "test_mocapbank.bvh": ["LeftAnkle", "RightAnkle"],
    "test_freebvh.bvh": ["mixamorig:RightFoot", "mixamorig:RightToeBase", "mixamorig:LeftFoot",
                         "mixamorig:LeftToeBase"],
    "pypi_bvhtools": ["LeftFoot", "LeftToe", "RightFoot", "RightToe"],
}


@pytest.mark.parametrize("rel", [f for f, _ in REAL_FAMILIES])
def test_find_feet_names_the_feet_of_every_family(bvh_dir, rel):
    sk = read_bvh(bvh_dir / rel).skeleton
    key = rel.split("/")[0] if rel.split("/")[0] in EXPECTED_FEET else rel.split("/")[-1]
    found = find_feet(sk.names, sk.parents)
    assert list(found.names) == EXPECTED_FEET[key]
    # one IK joint per leg: the top foot joint, with a knee and hip above it
    assert [sk.names[a] for a in found.ankles] == [n for n in EXPECTED_FEET[key] if "To" not in n]


def test_find_feet_override_and_clear_errors():
    assert find_feet(NAMES, PARENTS).names == ("LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase")
    f = find_feet(NAMES, PARENTS, feet=["RightToeBase", 3])
    assert f.joints.tolist() == [3, 8] and f.ankles.tolist() == [3, 8]
    with pytest.raises(FootError, match=r"no foot joints found among the joints \['Hips', 'Spine'\].*"
                                        r"LeftFoot.*feet="):
        find_feet(["Hips", "Spine"], [-1, 0])
    with pytest.raises(FootError, match=r"feet: 'LeftHeel' is not a joint of the rig; expected one of"):
        find_feet(NAMES, PARENTS, feet=["LeftHeel"])
    with pytest.raises(FootError, match=r"feet: expected joint indices in \[0, 11\), found 11"):
        find_feet(NAMES, PARENTS, feet=[11])
    with pytest.raises(FootError, match="joint_names: expected 11 names .* found 2"):
        find_feet(["Hips", "LeftFoot"], PARENTS)
    with pytest.raises(FootError, match="has no joint names"):
        find_feet(None, PARENTS)
    # end sites and hands are not feet
    assert find_feet(["Hips", "LeftFoot", "LeftToe_End", "LeftHand"], [-1, 0, 1, 0]).names == ("LeftFoot",)


# --- contacts ----------------------------------------------------------------------------
def test_contacts_of_a_synthetic_walk_are_its_stance_frames_exactly():
    pos, stance = walk()
    c = detect_contacts(pos, PARENTS, NAMES, fps=FPS)
    assert c.shape == (150, 4)
    np.testing.assert_array_equal(c, expected_contacts(stance))
    th = feet.contact_thresholds(pos, PARENTS, NAMES, fps=FPS)
    assert float(th.ground) == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(th.height, [8 + 0.06 * 90, 0.06 * 90] * 2, atol=1e-9)
    assert float(th.speed) == pytest.approx(0.6 * 90)
    # the same with the (F, 3J) layout, a batch of two, and Z up (the walk rotated)
    np.testing.assert_array_equal(detect_contacts(pos.reshape(150, -1), PARENTS, NAMES, fps=FPS), c)
    both = detect_contacts(np.stack([pos, pos]), PARENTS, NAMES, fps=FPS)
    np.testing.assert_array_equal(both, np.stack([c, c]))
    zup = pos[..., [0, 2, 1]] * [1, -1, 1]
    np.testing.assert_array_equal(detect_contacts(zup, PARENTS, NAMES, fps=FPS, up="z"), c)


@pytest.mark.parametrize("rel", ["bandai_namco_dataset1/dataset-1_walk_normal_001.bvh",
                                 "cmu_bvh11/131_01.bvh", "cmu_fairmotion/01_01.bvh"])
def test_contacts_on_real_takes_are_plausible(bvh_dir, rel):
    m = read_bvh(bvh_dir / rel)
    c = detect_contacts(m.positions(), m.skeleton.parents, m.skeleton.names, fps=m.fps)
    share = c.mean(axis=0)
    assert ((share > 0.2) & (share < 0.8)).all(), share
    # some foot touches the ground in most frames (01_01 has jumps), and each foot stands and swings
    assert c.any(axis=1).mean() > 0.75
    assert (np.diff(c.astype(int), axis=0) != 0).any(axis=0).all()


# --- skate and penetration ----------------------------------------------------------------
def test_foot_skate_of_a_sliding_foot_is_its_slide():
    still, _ = walk()
    assert foot_skate(still, PARENTS, NAMES, fps=FPS) == pytest.approx(0.0, abs=1e-12)
    sliding, stance = walk(slide=0.5)
    # the standing feet slide 0.5 cm per frame: every contact step travels 0.5
    np.testing.assert_array_equal(detect_contacts(sliding, PARENTS, NAMES, fps=FPS),
                                  expected_contacts(stance))
    assert foot_skate(sliding, PARENTS, NAMES, fps=FPS) == pytest.approx(0.5, rel=1e-12)
    assert foot_skate(sliding, PARENTS, NAMES, fps=FPS, scale=2.0) == pytest.approx(1.0, rel=1e-12)
    per = foot_skate(np.stack([still, sliding]), PARENTS, NAMES, fps=FPS)
    np.testing.assert_allclose(per, [0.0, 0.5], atol=1e-12)
    # one foot, sliding 1.2 in 4 steps while standing: 0.3 per contact frame
    pos = np.zeros((5, 4, 3))
    pos[:, :3, 1] = [100, 50, 0]
    pos[:, :, 2] = np.arange(5.0)[:, None] * 0.3
    assert foot_skate(pos, [-1, 0, 1, 2], ["Hip", "Knee", "Foot_L", "Toe_L"], fps=30,
                      feet=["Foot_L"]) == pytest.approx(0.3)
    # no contact at all (the foot flies fast): NaN, not 0
    pos[:, :, 2] = np.arange(5.0)[:, None] * 10
    assert np.isnan(foot_skate(pos, [-1, 0, 1, 2], ["Hip", "Knee", "Foot_L", "Toe_L"], fps=30,
                               feet=["Foot_L"]))


def test_ground_penetration_is_exact_on_a_constructed_case():
    real, _ = walk()
    sunk = real.copy()
    sunk[10:20] += [0, -2.0, 0]             # 10 of 150 frames 2 cm too low (a toe is always down)
    sunk[40:45] += [0, -1.0, 0]             # 5 frames 1 cm too low
    depth, share = ground_penetration(sunk, PARENTS, NAMES, reference=real)
    assert depth == pytest.approx((10 * 2 + 5 * 1) / 150, rel=1e-12)
    assert share == pytest.approx(15 / 150, rel=1e-12)
    assert ground_penetration(sunk, PARENTS, NAMES, ground=-1.5, scale=10) == (
        pytest.approx(10 * 0.5 * 10 / 150), pytest.approx(10 / 150))
    assert ground_penetration(real, PARENTS, NAMES, ground=0.0) == (0.0, 0.0)
    d, s = ground_penetration(np.stack([real, sunk]), PARENTS, NAMES, reference=real)
    np.testing.assert_allclose(d, [0, 25 / 150], atol=1e-12)
    np.testing.assert_allclose(s, [0, 15 / 150], atol=1e-12)


def test_metrics_reexports_the_foot_metrics():
    assert metrics.foot_skate is foot_skate and metrics.ground_penetration is ground_penetration


# --- fix_feet ------------------------------------------------------------------------------
def test_fix_feet_holds_standing_feet_and_keeps_every_bone():
    sliding, stance = walk(slide=0.5)
    real, _ = walk()
    fixed = fix_feet(sliding, PARENTS, NAMES, fps=FPS, reference=real)
    # every ankle holds one horizontal position (its mean) over each stance, height as it was
    for side, ankle in (("Left", 3), ("Right", 7)):
        s = stance[side]
        edges = np.flatnonzero(np.diff(np.r_[0, s.astype(int), 0]))     # run starts and ends
        assert len(edges) >= 10
        for a, e in zip(edges[::2], edges[1::2]):
            held = np.repeat(sliding[a:e, ankle][:, [0, 2]].mean(axis=0, keepdims=True), e - a, axis=0)
            np.testing.assert_allclose(fixed[a:e, ankle][:, [0, 2]], held, atol=1e-9)
    np.testing.assert_allclose(fixed[..., [3, 7], 1], sliding[..., [3, 7], 1], atol=1e-9)
    assert foot_skate(fixed, PARENTS, NAMES, fps=FPS, reference=real) < 0.1 * foot_skate(
        sliding, PARENTS, NAMES, fps=FPS, reference=real)
    # bones keep their lengths exactly, so IJV does not change
    np.testing.assert_allclose(metrics.bone_lengths(fixed, PARENTS), metrics.bone_lengths(sliding, PARENTS),
                               atol=1e-9)
    assert np.abs(metrics.ijv(fixed, PARENTS, real[0]) - metrics.ijv(sliding, PARENTS, real[0])).max() < 1e-9
    # only the legs below the hip joints move
    np.testing.assert_array_equal(fixed[:, [0, 1, 5, 9, 10]], sliding[:, [0, 1, 5, 9, 10]])
    assert np.abs(fixed[:, [2, 3, 4, 6, 7, 8]] - sliding[:, [2, 3, 4, 6, 7, 8]]).max() > 1.0
    # the knees stay in the leg's plane, bent forward as in the pose
    for hip, knee, ankle in ((1, 2, 3), (5, 6, 7)):
        v = fixed[:, ankle] - fixed[:, hip]
        forward = np.stack([-v[:, 1], v[:, 0], 0 * v[:, 0]], axis=-1) / np.linalg.norm(v, axis=-1)[:, None]
        assert (((fixed[:, knee] - fixed[:, hip]) * forward).sum(-1) > 10).all()
        np.testing.assert_allclose(fixed[:, knee, 2], fixed[:, hip, 2], atol=1e-9)
    # no pop: the hold fades in and out over 3 frames (blend=round(0.1 * fps)), so the longest
    # ankle step grows by 0.28 cm (5.93 -> 6.22); held and let go at once (blend=0) it jumps 8.69
    longest = np.linalg.norm(np.diff(sliding[:, [3, 7]], axis=0), axis=-1).max()
    step = np.linalg.norm(np.diff(fixed[:, [3, 7]], axis=0), axis=-1).max()
    assert step < longest + 0.5
    abrupt = fix_feet(sliding, PARENTS, NAMES, fps=FPS, reference=real, blend=0)
    assert np.linalg.norm(np.diff(abrupt[:, [3, 7]], axis=0), axis=-1).max() > longest + 2.0
    # layout and dtype as given; kept frames untouched
    flat = fix_feet(sliding.reshape(150, -1).astype(np.float32), PARENTS, NAMES, fps=FPS, reference=real)
    assert flat.shape == (150, 33) and flat.dtype == np.float32
    np.testing.assert_allclose(flat.reshape(150, 11, 3), fixed, atol=1e-3)
    kept = fix_feet(sliding, PARENTS, NAMES, fps=FPS, reference=real, keep_frames=40)
    np.testing.assert_array_equal(kept[:40], sliding[:40])
    assert np.abs(kept[40:] - sliding[40:]).max() > 1.0


def test_fix_feet_unreachable_target_and_straight_leg_keep_lengths():
    pos = np.zeros((6, 4, 3))
    pos[:, 0] = [0, 90, 0]
    pos[:, 1] = [0, 45, 0]                       # a straight leg: no knee direction to keep
    pos[:, 2] = [0, 0, 0]
    pos[:, 3] = [10, 0, 0]
    pos[3:, 0] += [[30, 0, 0], [60, 0, 0], [90, 0, 0]]   # the hip walks away from the planted foot
    pos[3:, 1] += [[30, 0, 0], [60, 0, 0], [90, 0, 0]]
    pos[3:, 2:] += np.array([[30, 0, 0], [60, 0, 0], [90, 0, 0]])[:, None]
    names = ["Hip", "Knee", "LeftFoot", "LeftToe"]
    fixed = fix_feet(pos, [-1, 0, 1, 2], names, fps=1.0, feet=["LeftFoot"], thresholds=feet.ContactThresholds(
        ground=np.asarray(0.0), height=np.array([1.0]), speed=np.asarray(1e9), leg=np.asarray(90.0),
        rest=np.array([0.0]), fps=1.0, up=1))
    assert np.isfinite(fixed).all()
    np.testing.assert_allclose(metrics.bone_lengths(fixed, [-1, 0, 1, 2]),
                               metrics.bone_lengths(pos, [-1, 0, 1, 2]), atol=1e-9)


def _preset_take(frames: int, fix: bool):
    model = motionzoo.load("lstm3_long_small")
    conv = model.conventions
    seed, _, fps = motionzoo.synthesis.seed_window(model, motionzoo.presets.preset_seed("lstm3_long_small"))
    out = motionzoo.generate(model, seed[None], frames, verbose=0, fix_feet=fix)[0]
    return seed, out, conv.skeleton, fps


def test_fix_feet_in_generate_reduces_skate_and_keeps_ijv():
    seed, raw, sk, fps = _preset_take(150, False)
    _, fixed, _, _ = _preset_take(150, True)
    before = feet.foot_scores(raw[None], seed[None], sk.parents, sk.names, fps=fps)
    after = feet.foot_scores(fixed[None], seed[None], sk.parents, sk.names, fps=fps)
    skate = [float(s["skate_travel"][0] / s["skate_steps"][0]) for s in (before, after)]
    assert skate[1] < 0.6 * skate[0], skate
    assert after["contact_share"][0] > 0.8 * before["contact_share"][0]
    ijv = [metrics.ijv(x, sk.parents, seed[0]) for x in (raw, fixed)]
    assert np.abs(ijv[1] - ijv[0]).max() < 1e-3
    legs = [sk.names.index(n) for n in ("LowerLeg_L", "Foot_L", "Toes_L", "LowerLeg_R", "Foot_R", "Toes_R")]
    rest = [j for j in range(sk.n_joints) if j not in legs]
    a, b = raw.reshape(-1, sk.n_joints, 3), fixed.reshape(-1, sk.n_joints, 3)
    np.testing.assert_array_equal(b[:, rest], a[:, rest])
    assert np.abs(b[:, legs] - a[:, legs]).max() > 0.5
    # no pop at the seed boundary: the first generated frame moves no more than it did
    last = seed[-1].reshape(-1, 3)
    jump = [np.linalg.norm(x.reshape(-1, sk.n_joints, 3)[0] - last, axis=-1).max() for x in (raw, fixed)]
    assert jump[1] <= jump[0] + 1e-3


def test_fix_feet_needs_a_skeleton_and_bad_input_says_what_was_expected():
    model = motionzoo.build("lstm1", input_dim=6, units=4)
    with pytest.raises(ValueError, match="fix_feet=True needs the skeleton's joint names and frame rate"):
        motionzoo.generate(model, np.zeros((10, 6), "float32"), 3, fix_feet=True, verbose=0)
    pos, _ = walk(20)
    with pytest.raises(FootError, match=r"positions: expected \(F, 11, 3\), \(N, F, 11, 3\), \(F, 33\) or "
                                        r"\(N, F, 33\) for 11 joints, found shape \(20, 10, 3\)"):
        foot_skate(pos[:, :10], PARENTS, NAMES, fps=FPS)
    with pytest.raises(FootError, match="expected at least 2 frames"):
        detect_contacts(pos[:1], PARENTS, NAMES, fps=FPS)
    with pytest.raises(FootError, match="fps: expected a positive frame rate, found 0"):
        foot_skate(pos, PARENTS, NAMES, fps=0)
    with pytest.raises(FootError, match="up: expected 'x', 'y' or 'z'"):
        detect_contacts(pos, PARENTS, NAMES, fps=FPS, up="w")
    bad = pos.copy()
    bad[3, 2] = np.nan
    with pytest.raises(FootError, match="expected finite positions"):
        fix_feet(bad, PARENTS, NAMES, fps=FPS)
    with pytest.raises(FootError, match="expected a knee and a hip above it"):
        detect_contacts(pos[:, [0, 3]], [-1, 0], ["Hips", "LeftFoot"], fps=FPS)
    with pytest.raises(FootError, match=r"reference: expected one sample or 2 samples like positions, "
                                        r"found 3"):
        foot_skate(np.stack([pos, pos]), PARENTS, NAMES, fps=FPS, reference=np.stack([pos, pos, pos]))
    with pytest.raises(FootError, match="blend: expected a whole number of frames"):
        fix_feet(pos, PARENTS, NAMES, fps=FPS, blend=-1)


# --- in the evaluation table ------------------------------------------------------------------
def test_evaluation_table_has_foot_columns_beside_ijv():
    pos, _ = walk(200)
    flat = pos.reshape(200, -1)
    seed = np.stack([flat[0:60], flat[15:75]])
    truth = np.stack([flat[60:100], flat[75:115]])
    dx = np.zeros(33, "float32")
    dx[0::3] = 0.5                                          # the last frame, moved 0.5 forward per frame
    inp = keras.Input((60, 33))
    model = keras.Model(inp, keras.layers.Lambda(lambda x: x[:, -1] + keras.ops.convert_to_tensor(dx))(inp))
    rep = evaluate_models({"slide": model}, (seed, truth, PARENTS, NAMES), n_frames=20, n_seeds=2,
                          mode="window", cm_per_unit=2.0, fps=FPS, verbose=0)
    assert rep.columns[:6] == ["IJV_avg", "IJV_bones", "foot_skate", "contact_share", "penetration",
                               "below_ground"]
    assert rep.settings["feet"] == ["LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase"]
    # window mode feeds each output back: the pose of the seed's last frame slides 0.5 per frame,
    # so every standing foot skates 0.5 (x 2 cm per unit) per contact frame
    assert rep.table["slide"]["foot_skate"] == pytest.approx(1.0, rel=1e-5)
    assert rep.table[GROUND_TRUTH]["foot_skate"] == pytest.approx(0.0, abs=1e-12)
    assert rep.table[GROUND_TRUTH]["penetration"] == 0.0 and rep.table[GROUND_TRUTH]["below_ground"] == 0.0
    share = expected_contacts(walk(200)[1])                  # the first 20 truth frames are scored
    assert rep.table[GROUND_TRUTH]["contact_share"] == pytest.approx(
        (share[60:80].mean() + share[75:95].mean()) / 2)
    assert "| foot_skate | 1.000 cm | 0.000 cm |" in rep.to_markdown()
    # a rig without feet has no foot columns; feet=None turns them off
    none = evaluate_models({"slide": model}, (seed, truth, PARENTS, [f"j{i}" for i in range(11)]), n_frames=5,
                           n_seeds=2, mode="window", fps=FPS, verbose=0)
    assert "foot_skate" not in none.columns and none.settings["feet"] is None
    legless = ["Hips"] + [f"j{i}" for i in range(1, 9)] + ["LeftFoot", "Head"]   # a 'foot' on the hips
    none = evaluate_models({"slide": model}, (seed, truth, PARENTS, legless), n_frames=5, n_seeds=2,
                           mode="window", fps=FPS, verbose=0)
    assert "foot_skate" not in none.columns and none.settings["feet"] is None
    with pytest.raises(FootError, match="'LeftHeel' is not a joint"):
        evaluate_models({"slide": model}, (seed, truth, PARENTS, NAMES), n_frames=5, n_seeds=2,
                        mode="window", fps=FPS, verbose=0, feet=["LeftHeel"])
    off = evaluate_models({"slide": model}, (seed, truth, PARENTS, NAMES), n_frames=5, n_seeds=2,
                          mode="window", fps=FPS, verbose=0, feet=None)
    assert "foot_skate" not in off.columns


def test_cli_generate_fix_feet_moves_only_the_legs(tmp_path, capsys):
    from motionzoo.cli import main

    out = {}
    for flag in ([], ["--fix-feet"]):
        path = tmp_path / f"w{len(flag)}.npz"
        assert main(["generate", "--preset", "lstm3_long_small", "--frames", "60", "--out", str(path),
                     *flag]) == 0
        out[bool(flag)] = motionzoo.synthesis.load_npz(path)
    raw, fixed = out[False]["positions"], out[True]["positions"]
    names = list(out[True]["joint_names"])
    parents = out[True]["parents"]
    seed = int(out[True]["seed_frames"])
    legs = [names.index(n) for n in ("LowerLeg_L", "Foot_L", "Toes_L", "LowerLeg_R", "Foot_R", "Toes_R")]
    rest = [j for j in range(len(names)) if j not in legs]
    np.testing.assert_array_equal(fixed[:, rest], raw[:, rest])
    np.testing.assert_array_equal(fixed[:seed], raw[:seed])                  # the seed as it was
    assert np.abs(fixed[:, legs] - raw[:, legs]).max() > 0.5
    np.testing.assert_allclose(metrics.bone_lengths(fixed, parents), metrics.bone_lengths(raw, parents),
                               atol=1e-3)
    skate = [foot_skate(x[seed:], parents, names, fps=30, reference=x[:seed]) for x in (raw, fixed)]
    assert skate[1] < skate[0]
