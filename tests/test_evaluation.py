"""Table-1 evaluation on models whose generated motion is known exactly."""
from __future__ import annotations

import csv
import io
import json

import keras
import numpy as np
import pytest

from conftest import REAL_FAMILIES
from motionzoo import metrics
from motionzoo.evaluation import GROUND_TRUTH, EvaluationReport, evaluate_models

PARENTS = np.array([-1, 0, 1, 1])          # root, spine, two arms off the spine
NAMES = ["Hips", "Spine", "LArm", "RArm"]
BONES = np.array([[0, 1.0, 0], [0.8, 0.2, 0], [-0.6, 0.3, 0]])  # offsets of joints 1..3


def rigid_motion(n: int, frames: int, seed: int = 0) -> np.ndarray:
    """(n, frames, 12) rigid motion: root drifts, the whole body turns about y."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames)[None, :, None]
    phase = rng.uniform(0, 2 * np.pi, (n, 1, 1))
    angle = 0.05 * t + phase                                   # (n, F, 1)
    c, s = np.cos(angle), np.sin(angle)
    root = np.concatenate([0.1 * t + 0 * phase, 0 * angle, np.sin(angle)], axis=-1)   # (n, F, 3)

    def rot(v):
        return np.concatenate([c * v[0] + s * v[2], 0 * angle + v[1], -s * v[0] + c * v[2]], -1)

    spine = root + rot(BONES[0])
    pos = np.stack([root, spine, spine + rot(BONES[1]), spine + rot(BONES[2])], axis=2)
    return pos.reshape(n, frames, 12)


def split(motion: np.ndarray, window: int):
    return motion[:, :window], motion[:, window:]


def last_frame_model(window: int, dim: int, fn):
    inp = keras.Input((window, dim))
    return keras.Model(inp, keras.layers.Lambda(lambda x: fn(x[:, -1]))(inp))


class StatefulShift:
    """A generate-compatible stateful 'model': each new frame is the last one plus 0.25."""

    def get_initial_state(self, batch_size):
        return []

    def step(self, frame, states):
        return frame + 0.25, states


@pytest.fixture(scope="module")
def data():
    seed, truth = split(rigid_motion(6, 30), 10)              # 6 seeds of 10 frames, 20 true frames
    return seed, truth


def test_table_values_match_the_known_generated_motion(data):
    seed, truth = data
    shift = last_frame_model(10, 12, lambda f: f + 0.5)       # translates the last seed frame
    grow = last_frame_model(10, 12, lambda f: f * 1.5)        # scales it: bones grow 1.5x per frame
    rep = evaluate_models({"shift": shift, "grow": grow}, (seed, truth, PARENTS, NAMES),
                          n_frames=4, n_seeds=5, mode="window", cm_per_unit=2.0, verbose=0,
                          fps=25, retention_block=4)
    assert rep.names == ["shift", "grow", GROUND_TRUTH]
    assert rep.columns == ["IJV_avg", "IJV_bones", "MID_avg", "Energy_avg", "Energy_std", "err_80ms",
                           "err_160ms", "err_320ms", "err_400ms", "err_1000ms", "retention_worst"]
    m = 12
    # shift: every step is 0.5 on all 12 dofs (4 frames, 3 steps); bones unchanged
    row = rep.table["shift"]
    assert row["IJV_avg"] == pytest.approx(0.0, abs=1e-5)
    assert row["IJV_bones"] == pytest.approx(0.0, abs=1e-5)
    assert row["MID_avg"] == pytest.approx(3 * 0.5 * np.sqrt(m) * 2.0 / 4, rel=1e-5)
    assert row["Energy_avg"] == pytest.approx(3 * m * (0.5 * 2.0) ** 2 / (m * 4), rel=1e-5)
    assert row["Energy_std"] == pytest.approx(0.0, abs=1e-5)
    # grow: frame i has bones 1.5**i times the reference (rigid motion: first = last seed frame).
    # IJV_bones is the mean per bone (3 bones); IJV_avg and Fig. 1 divide the same sum by
    # K = J = 4 joints as the paper's Eq. 2 does (the expectation changed from the per-bone
    # mean when IJV_avg became paper-exact).
    lengths = np.linalg.norm(BONES, axis=1)
    per_bone = np.array([(1.5 ** i - 1) * lengths.mean() * 2.0 for i in (1, 2, 3, 4)])
    np.testing.assert_allclose(rep.ijv_per_frame["grow"], per_bone * 3 / 4, rtol=1e-5)
    assert rep.table["grow"]["IJV_bones"] == pytest.approx(per_bone.mean(), rel=1e-5)
    assert rep.table["grow"]["IJV_avg"] == pytest.approx(per_bone.mean() * 3 / 4, rel=1e-5)
    np.testing.assert_allclose(rep.ijv_per_joint["grow"],
                               lengths * np.mean([1.5 ** i - 1 for i in (1, 2, 3, 4)]) * 2.0, rtol=1e-5)
    # position error at 25 fps: 80 ms is generated frame 1, 160 ms frame 3; 320 ms (frame 7) and
    # beyond: the 4 generated frames do not reach -> NaN
    last = seed[:5, -1].reshape(5, 4, 3)
    gen = last[:, None] + 0.5 * np.arange(1, 5)[None, :, None, None]        # (5, 4 frames, 4, 3)
    true = truth[:5, :4].reshape(5, 4, 4, 3)
    for ms, k in ((80, 1), (160, 3)):
        expected = np.linalg.norm(gen[:, k] - true[:, k], axis=-1).mean() * 2.0
        assert row[f"err_{ms}ms"] == pytest.approx(expected, rel=1e-5)
        assert rep.position_error["shift"][ms] == row[f"err_{ms}ms"]
    assert all(np.isnan(row[c]) for c in ("err_320ms", "err_400ms", "err_1000ms"))
    # retention: one block of 4 frames (3 steps of 0.5 * sqrt(12) * 2 cm) over the real mean step
    ref = metrics.mean_step(truth[:5, :4], scale=2.0)
    assert rep.settings["reference_step"] == pytest.approx(ref)
    np.testing.assert_allclose(rep.retention_per_block["shift"], [0.5 * np.sqrt(m) * 2.0 / ref], rtol=1e-5)
    assert row["retention_worst"] == pytest.approx(0.5 * np.sqrt(m) * 2.0 / ref, rel=1e-5)
    # ground truth: rigid real continuation -> IJV 0, position error 0, retention exactly 1
    gt = rep.table[GROUND_TRUTH]
    assert gt["IJV_avg"] < 1e-9 and gt["IJV_bones"] < 1e-9
    assert gt["MID_avg"] == pytest.approx(metrics.mid(truth[:5, :4], scale=2.0).mean())
    e = metrics.energy(truth[:5, :4], scale=2.0)
    assert (gt["Energy_avg"], gt["Energy_std"]) == pytest.approx((e.mean(), e.std()))
    np.testing.assert_allclose(rep.energy[GROUND_TRUTH], e)
    assert gt["err_80ms"] == 0.0 and gt["err_160ms"] == 0.0 and np.isnan(gt["err_400ms"])
    assert gt["retention_worst"] == pytest.approx(1.0)
    assert rep.joint_names == ["Spine", "LArm", "RArm"] and rep.joints.tolist() == [1, 2, 3]
    s = rep.settings
    assert s["n_seeds"] == 5 and s["n_frames"] == 4 and s["truth_frames"] == 4
    assert s["rigid_links"] == ["Spine", "LArm", "RArm"] and s["non_rigid_links"] == []
    assert s["bones"] == "rigid" and s["fps"] == 25.0 and s["fps_known"] is True
    assert s["horizons_ms"] == [80, 160, 320, 400, 1000] and s["retention_block"] == 4


class FakeSequence:
    """The MotionSequence surface evaluate_models uses (contract in docs/architecture.md)."""

    def __init__(self, seed, truth):
        self._seed, self._truth = seed, truth
        self.parents = PARENTS
        self.joint_names = NAMES
        self.cm_per_unit = 10.0
        self.normalizer = Halve()
        self.calls = []

    def seeds(self, n_seeds, n_frames):
        self.calls.append((n_seeds, n_frames))
        return self._seed[:n_seeds], self._truth[:n_seeds, :n_frames]


class Halve:
    def transform(self, x):
        return np.asarray(x) / 2

    def inverse_transform(self, x):
        return np.asarray(x) * 2


def test_dataset_source_normalizer_units_and_stateful_mode(data):
    seed, truth = data
    ds = FakeSequence(seed, truth)
    rep = evaluate_models({"s": StatefulShift()}, ds, n_frames=3, n_seeds=4, mode="stateful", verbose=0)
    assert ds.calls == [(4, 3)]
    # +0.25 per frame in normalised units is +0.5 raw, times 10 cm per unit
    assert rep.table["s"]["MID_avg"] == pytest.approx(2 * 0.5 * np.sqrt(12) * 10 / 3, rel=1e-5)
    assert rep.settings["cm_per_unit"] == 10.0
    assert " cm" in rep.to_markdown()


def test_a_motion_sequence_of_unknown_scale_is_reported_in_units_not_cm(data):
    from motionzoo.bvh import Skeleton
    from motionzoo.data import MotionSequence

    seed, truth = data
    takes = list(np.concatenate([seed, truth], axis=1).reshape(6, 30, 4, 3))
    skeleton = Skeleton(NAMES, PARENTS, np.vstack([np.zeros(3), BONES]),
                        [("Xposition", "Yposition", "Zposition")] + [()] * 3)
    unknown = MotionSequence(takes, window=10, step=10, skeleton=skeleton, normalize=False,
                             shuffle=False, cm_per_unit=None)
    assert MotionSequence(takes, window=10, step=10, skeleton=skeleton).cm_per_unit is None
    rep = evaluate_models({"s": StatefulShift()}, unknown, n_frames=3, n_seeds=4, verbose=0)
    assert rep.settings["cm_known"] is False and rep.settings["cm_per_unit"] == 1.0
    md = rep.to_markdown()
    assert " cm" not in md and "| MID_avg | " in md and " units |" in md
    known = MotionSequence(takes, window=10, step=10, skeleton=skeleton, normalize=False,
                           shuffle=False, cm_per_unit=2.0)
    rep2 = evaluate_models({"s": StatefulShift()}, known, n_frames=3, n_seeds=4, verbose=0)
    md2 = rep2.to_markdown()
    assert rep2.settings["cm_known"] is True and " cm |" in md2 and " units" not in md2
    assert rep2.table["s"]["MID_avg"] == pytest.approx(2 * rep.table["s"]["MID_avg"], rel=1e-6)
    with pytest.raises(ValueError, match=r"cm_per_unit must be a positive number or None, found -1"):
        MotionSequence(takes, window=10, step=10, skeleton=skeleton, cm_per_unit=-1)


def test_outputs_markdown_csv_json_and_saved_folder(data, tmp_path):
    seed, truth = data
    shift = last_frame_model(10, 12, lambda f: f + 0.5)
    rep = evaluate_models({"LSTM,odd": shift}, (seed, truth, PARENTS), n_frames=5, n_seeds=6,
                          mode="window", energy_threshold=0.01, verbose=0)
    md = rep.to_markdown()
    lines = md.strip().splitlines()
    assert lines[0] == f"| metric | LSTM,odd | {GROUND_TRUTH} |"
    columns = ["IJV_avg", "IJV_bones", "MID_avg", "Energy_avg", "Energy_std", "err_80ms", "err_160ms",
               "err_320ms", "err_400ms", "err_1000ms", "retention_worst", "IJV_above", "kept"]
    assert [ln.split("|")[1].strip() for ln in lines[2:]] == columns
    # no fps: 120 fps assumed, so even 80 ms (frame 9) lies beyond the 5 frames -> NaN;
    # no block of >= 50 of the 5 frames -> retention NaN. NaN prints as "nan" / null.
    assert rep.settings["fps"] == 120.0 and rep.settings["fps_known"] is False
    assert lines[2 + columns.index("err_80ms")] == "| err_80ms | nan | nan |"
    assert lines[2 + columns.index("retention_worst")] == "| retention_worst | nan | nan |"
    # no cm_per_unit anywhere: values are in data units, printed as "units", not "cm"
    assert " cm" not in md and lines[2 + columns.index("IJV_avg")].endswith(" units | 0.000 units |")
    rows = list(csv.reader(io.StringIO(rep.to_csv())))
    assert rows[0] == ["model"] + columns
    assert rows[1][0] == "LSTM,odd"
    assert float(rows[1][4]) == pytest.approx(rep.table["LSTM,odd"]["Energy_avg"])
    assert rows[1][6] == "nan"
    # every shift sample has energy 4*0.25/5 = 0.2 > 0.01: all kept
    assert float(rows[1][-1]) == 1.0
    meta = json.loads(rep.to_json())
    assert meta["models"] == ["LSTM,odd", GROUND_TRUTH]
    assert len(meta["ijv_per_frame"][GROUND_TRUTH]) == 5 and meta["joint_names"] is None
    assert meta["table"]["LSTM,odd"]["err_1000ms"] is None
    assert meta["position_error"][GROUND_TRUTH] == {"80": None, "160": None, "320": None, "400": None,
                                                   "1000": None}
    assert meta["retention_per_block"]["LSTM,odd"] == []
    # no joint names: the links are named by index
    assert meta["settings"]["rigid_links"] == [1, 2, 3] and meta["settings"]["non_rigid_links"] == []

    out = rep.save(tmp_path / "table1")
    assert sorted(p.name for p in out.iterdir()) == ["arrays.npz", "table.csv", "table.json", "table.md"]
    assert (out / "table.md").read_text() == md
    back = EvaluationReport.load(out)
    assert back.names == rep.names and back.columns == rep.columns
    for name in rep.names:
        np.testing.assert_array_equal(back.energy[name], rep.energy[name])
        np.testing.assert_array_equal(back.ijv_per_joint[name], rep.ijv_per_joint[name])
        np.testing.assert_array_equal(back.retention_per_block[name], rep.retention_per_block[name])
        assert back.position_error[name] == pytest.approx(rep.position_error[name], nan_ok=True)
        assert back.table[name] == pytest.approx(rep.table[name], nan_ok=True)


def test_saved_retention_and_errors_round_trip_with_values(data, tmp_path):
    seed, truth = data
    still = last_frame_model(10, 12, lambda f: f)                # freezes on the last seed frame
    rep = evaluate_models({"still": still}, (seed, truth, PARENTS, NAMES), n_frames=12, n_seeds=3,
                          mode="window", verbose=0, fps=25, retention_block=4)
    np.testing.assert_allclose(rep.retention_per_block["still"], [0.0, 0.0, 0.0])
    assert rep.table["still"]["retention_worst"] == 0.0
    np.testing.assert_allclose(rep.retention_per_block[GROUND_TRUTH].mean(), 1.0, rtol=0.2)
    assert rep.position_error["still"][80] > 0 and rep.position_error[GROUND_TRUTH][400] == 0.0
    back = EvaluationReport.load(rep.save(tmp_path / "r"))
    for name in rep.names:
        np.testing.assert_array_equal(back.retention_per_block[name], rep.retention_per_block[name])
        assert back.position_error[name] == pytest.approx(rep.position_error[name], nan_ok=True)
    assert back.settings["rigid_links"] == ["Spine", "LArm", "RArm"]


def with_static_root(motion: np.ndarray) -> np.ndarray:
    """Bandai-Namco's layout: a static joint_Root at the origin above the moving hips."""
    n, f, _ = motion.shape
    return np.concatenate([np.zeros((n, f, 3)), motion], axis=-1)


def test_translation_link_is_left_out_and_ground_truth_scores_zero(data):
    seed, truth = (with_static_root(a) for a in data)
    parents = np.array([-1, 0, 1, 2, 2])                        # joint_Root -> Hips -> Spine -> arms
    names = ["joint_Root"] + NAMES
    still = last_frame_model(10, 15, lambda f: f)
    rep = evaluate_models({"still": still}, (seed, truth, parents, names), n_frames=6, n_seeds=4,
                          mode="window", verbose=0, fps=25)
    assert rep.settings["non_rigid_links"] == ["Hips"]
    assert rep.settings["rigid_links"] == ["Spine", "LArm", "RArm"]
    assert rep.joint_names == ["Spine", "LArm", "RArm"] and rep.ijv_per_joint["still"].shape == (3,)
    gt = rep.table[GROUND_TRUTH]
    assert gt["IJV_bones"] < 1e-9 and gt["IJV_avg"] < 1e-9
    # a frozen copy keeps every bone too (float32 through the keras model)
    assert rep.table["still"]["IJV_bones"] < 1e-6
    # counting the translation link as a bone makes the real motion itself look broken
    rep_all = evaluate_models({"still": still}, (seed, truth, parents, names), n_frames=6, n_seeds=4,
                              mode="window", verbose=0, fps=25, bones="all")
    assert rep_all.settings["non_rigid_links"] == [] and rep_all.settings["bones"] == "all"
    assert rep_all.table[GROUND_TRUTH]["IJV_bones"] > 0.01
    # an explicit mask is taken as given
    rep_one = evaluate_models({"still": still}, (seed, truth, parents, names), n_frames=6, n_seeds=4,
                              mode="window", verbose=0, bones=[2])
    assert rep_one.settings["rigid_links"] == ["Spine"] and rep_one.settings["bones"] == "given"
    with pytest.raises(ValueError, match="bones: joint 0 is a root"):
        evaluate_models({"still": still}, (seed, truth, parents, names), n_frames=6, bones=[0])


def test_truth_frames_shorter_than_generation(data):
    seed, truth = data
    ds = FakeSequence(seed, truth)
    ds.fps = 25.0
    rep = evaluate_models({"s": StatefulShift()}, ds, n_frames=12, n_seeds=4, truth_frames=6, verbose=0)
    assert ds.calls == [(4, 6)]                                  # seeds need only 6 true frames
    assert rep.ijv_per_frame["s"].shape == (12,) and rep.ijv_per_frame[GROUND_TRUTH].shape == (6,)
    assert rep.settings["truth_frames"] == 6 and rep.settings["n_frames"] == 12
    assert rep.settings["fps"] == 25.0 and rep.settings["fps_known"] is True
    # 160 ms = frame 3 exists in both; 320 ms = frame 7 is beyond the 6 true frames -> NaN
    assert rep.table["s"]["err_160ms"] > 0 and np.isnan(rep.table["s"]["err_320ms"])
    assert rep.table[GROUND_TRUTH]["err_160ms"] == 0.0 and np.isnan(rep.table[GROUND_TRUTH]["err_320ms"])
    gt = rep.table[GROUND_TRUTH]
    assert gt["MID_avg"] == pytest.approx(metrics.mid(truth[:4, :6], scale=10.0).mean())
    # a tuple: truth may be shorter than n_frames once truth_frames is given
    rep = evaluate_models({"s": StatefulShift()}, (seed, truth[:, :6], PARENTS), n_frames=12,
                          n_seeds=4, truth_frames=5, verbose=0)
    assert rep.ijv_per_frame[GROUND_TRUTH].shape == (5,)
    with pytest.raises(ValueError, match=r"truth must be .*truth_frames=8"):
        evaluate_models({"s": StatefulShift()}, (seed, truth[:, :6], PARENTS), n_frames=12, truth_frames=8)


def test_no_rigid_link_warns_and_counts_every_link():
    rng = np.random.default_rng(0)
    seed, truth = rng.normal(size=(3, 10, 12)), rng.normal(size=(3, 8, 12))
    with pytest.warns(UserWarning, match="no link has a constant length"):
        rep = evaluate_models({"s": StatefulShift()}, (seed, truth, PARENTS), n_frames=8, verbose=0)
    assert rep.settings["bones"] == "all" and rep.settings["rigid_links"] == [1, 2, 3]


def test_ijv_above_energy_by_hand():
    rep = EvaluationReport(
        names=["a"], table={"a": {}}, ijv_per_frame={}, ijv_per_joint={}, mid={},
        ijv_per_sample={"a": np.array([1.0, 2.0, 4.0])}, energy={"a": np.array([0.1, 0.5, 0.9])},
        joints=np.array([1]))
    ijv, kept = rep.ijv_above_energy([0.0, 0.3, 0.6, 1.0])
    np.testing.assert_allclose(ijv["a"], [7 / 3, 3.0, 4.0, np.nan])
    np.testing.assert_allclose(kept["a"], [1.0, 2 / 3, 1 / 3, 0.0])


def test_bad_inputs_are_named(data):
    seed, truth = data
    model = last_frame_model(10, 12, lambda f: f)
    with pytest.raises(ValueError, match=r"truth must be .*n_frames=50"):
        evaluate_models({"m": model}, (seed, truth, PARENTS), n_frames=50, mode="window")
    with pytest.raises(ValueError, match=r"seed must be \(N, T, 15\) for 5 joints"):
        evaluate_models({"m": model}, (seed, truth, [-1, 0, 1, 1, 1]), n_frames=5, mode="window")
    with pytest.raises(TypeError, match="test_data: expected a MotionSequence"):
        evaluate_models({"m": model}, seed, n_frames=5)
    with pytest.raises(ValueError, match="reserved"):
        evaluate_models({GROUND_TRUTH: model}, (seed, truth, PARENTS), n_frames=5)


class StatefulStill:
    """A generate-compatible stateful 'model' that freezes on the seed's last frame."""

    def get_initial_state(self, batch_size):
        return []

    def step(self, frame, states):
        return frame, states




@pytest.mark.parametrize("name, non_rigid", REAL_FAMILIES, ids=[f for f, _ in REAL_FAMILIES])
def test_ground_truth_of_every_real_family_scores_zero_ijv_on_rigid_links(bvh_dir, name, non_rigid):
    from motionzoo.bvh import read_bvh

    path = bvh_dir / name
    if not path.is_file():
        pytest.skip(f"{name} is not in {bvh_dir}")
    motion = read_bvh(path)
    # float32, as MotionSequence gives them: 3 seeds of 20 frames with 40 true frames each,
    # spread over the take (the shortest of these files has 69 frames)
    frames = motion.positions().reshape(motion.n_frames, -1).astype("float32")
    last = frames.shape[0] - 60
    assert last >= 0
    starts = [0, last // 2, last]
    seed = np.stack([frames[s:s + 20] for s in starts])
    truth = np.stack([frames[s + 20:s + 60] for s in starts])
    skel = motion.skeleton
    # 6 cm per unit bounds every family's unit (cm files: 1; CMU's 1/0.45 inch: 5.64)
    rep = evaluate_models({"still": StatefulStill()}, (seed, truth, skel.parents, skel.names), n_frames=40,
                          mode="stateful", cm_per_unit=6.0, fps=motion.fps, retention_block=40, verbose=0)
    assert rep.settings["non_rigid_links"] == non_rigid
    assert len(rep.settings["rigid_links"]) == int((np.asarray(skel.parents) >= 0).sum()) - len(non_rigid)
    gt = rep.table[GROUND_TRUTH]
    assert gt["IJV_bones"] < 1e-3 and gt["IJV_avg"] < 1e-3
    assert gt["err_320ms"] == 0.0                                   # 40 true frames reach 320 ms
    assert gt["retention_worst"] == pytest.approx(1.0)
    assert rep.table["still"]["retention_worst"] == 0.0            # frozen: nothing moves


# --- the package's modules ----------------------------------------------------------------------
def test_every_name_of_the_former_module_is_still_importable_from_motionzoo_evaluation():
    import motionzoo
    import motionzoo.evaluation as ev
    from motionzoo.evaluation import columns, evaluate, report, scoring, seeds

    assert ev.__all__ == ["evaluate_models", "EvaluationReport", "score_motion", "GROUND_TRUTH",
                          "error_column"]
    assert ev.evaluate_models is evaluate.evaluate_models is motionzoo.evaluate_models
    assert ev.EvaluationReport is report.EvaluationReport
    assert ev.score_motion is scoring.score_motion
    assert (ev.resolve_data, ev.resolve_bones) == (seeds.resolve_data, seeds.resolve_bones)
    assert (ev.GROUND_TRUTH, ev.COLUMNS, ev.error_column(80)) == (
        "ground truth", ("IJV_avg", "IJV_bones", "MID_avg", "Energy_avg", "Energy_std"), "err_80ms")
    assert ev.COLUMNS is columns.COLUMNS
    assert (ev.HORIZONS_MS, ev.RETENTION_BLOCK, ev.DEFAULT_FPS) == ((80, 160, 320, 400, 1000), 100, 120.0)


def test_a_report_built_by_hand_goes_through_the_writers_and_back(tmp_path):
    from motionzoo.evaluation import writers

    names = ['say "hi"', GROUND_TRUTH]
    row = {"IJV_avg": 1.0, "IJV_bones": 2.0, "foot_skate": 0.5, "contact_share": 0.25, "penetration": 0.125,
           "below_ground": 0.0, "MID_avg": 3.0, "Energy_avg": 4.0, "Energy_std": float("nan"),
           "err_400ms": 7.0, "retention_worst": 1.0}
    rep = EvaluationReport(
        names=names, table={n: dict(row) for n in names},
        ijv_per_frame={n: np.array([1.0, 2.0]) for n in names},
        ijv_per_joint={n: np.array([0.5]) for n in names},
        ijv_per_sample={n: np.array([1.5]) for n in names}, energy={n: np.array([4.0]) for n in names},
        mid={n: np.array([3.0]) for n in names}, joints=np.array([1]), joint_names=["Spine"],
        settings={"cm_known": True, "diverged": {names[0]: 3}},
        retention_per_block={n: np.array([1.0]) for n in names},
        position_error={n: {400: 7.0} for n in names})
    md = rep.to_markdown(digits=1).splitlines()
    # lengths carry the unit, shares and energies do not; NaN prints as nan
    assert md[2:13] == [
        '| IJV_avg | 1.0 cm | 1.0 cm |', '| IJV_bones | 2.0 cm | 2.0 cm |',
        '| foot_skate | 0.5 cm | 0.5 cm |', '| contact_share | 0.2 | 0.2 |',
        '| penetration | 0.1 cm | 0.1 cm |', '| below_ground | 0.0 | 0.0 |', '| MID_avg | 3.0 cm | 3.0 cm |',
        '| Energy_avg | 4.0 | 4.0 |', '| Energy_std | nan | nan |', '| err_400ms | 7.0 cm | 7.0 cm |',
        '| retention_worst | 1.0 | 1.0 |']
    assert md[-1] == 'say "hi": diverged (NaN or infinite output) at generated frame 3'
    assert rep.to_csv().splitlines()[1].startswith('"say ""hi""",1.0,2.0,0.5,')
    assert rep.to_markdown() == writers.markdown(rep) and rep.to_dict() == writers.report_dict(rep)
    out = rep.save(tmp_path / "hand")
    assert sorted(p.name for p in out.iterdir()) == ["arrays.npz", "table.csv", "table.json", "table.md"]
    fields = writers.read_report(out)
    assert fields["names"] == names and fields["joint_names"] == ["Spine"]
    assert fields["position_error"] == {n: {400: 7.0} for n in names}
    assert np.isnan(fields["table"][GROUND_TRUTH]["Energy_std"])      # null in JSON, NaN again
    back = EvaluationReport(**fields)
    assert back.to_json() == rep.to_json() and back.to_csv() == rep.to_csv()


def test_evaluate_models_refuses_test_data_of_other_joints_than_the_model(bvh_dir):
    import motionzoo
    from motionzoo.data import MotionSequence

    model = motionzoo.load("lstm3_long_small")
    cmu = MotionSequence(bvh_dir / "cmu_bvh11" / "131_01.bvh", window=60, step=60, normalize=False)
    with pytest.raises(ValueError, match=r"^evaluate_models: model 'p' takes 22 joints \(joint_Root, Hips, "
                                         r".*\); the test data have 31 \(Hips, LHipJoint, .*\): 18 of the "
                                         r"model's are not in them \(joint_Root, Spine, .*another skeleton"):
        evaluate_models({"p": model}, cmu, n_frames=10, n_seeds=2, verbose=0)
    # the model's joints in another order (parents still first): the frames would be other joints
    names = list(model.conventions.skeleton.names)
    legs = [n for n in names if n.endswith("_L") and "Leg" in n or n in ("Foot_L", "Toes_L")]
    reordered = [n for n in names if n not in legs] + legs
    take = bvh_dir / "bandai_namco_dataset1" / "dataset-1_walk_normal_001.bvh"
    data = MotionSequence(take, window=60, step=60, normalize=False, joints=reordered)
    assert data.joint_names == reordered != names
    with pytest.raises(ValueError, match=r"the same joints in another order or with more; read them with "
                                         r"the model's joints, MotionSequence\(files, "
                                         r"joints=model.conventions"):
        evaluate_models({"p": model}, data, n_frames=10, n_seeds=2, verbose=0)
    # in the model's order they are scored
    data = MotionSequence(take, window=60, step=60, normalize=False, joints=names)
    report = evaluate_models({"p": model}, data, n_frames=10, n_seeds=2, verbose=0)
    assert np.isfinite(report.table["p"]["IJV_avg"])
