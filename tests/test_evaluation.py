"""Table-1 evaluation on models whose generated motion is known exactly."""
from __future__ import annotations

import csv
import io
import json

import keras
import numpy as np
import pytest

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
    rot = lambda v: np.concatenate([c * v[0] + s * v[2], 0 * angle + v[1], -s * v[0] + c * v[2]], -1)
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
                          n_frames=4, n_seeds=5, mode="window", cm_per_unit=2.0, verbose=0)
    assert rep.names == ["shift", "grow", GROUND_TRUTH]
    m = 12
    # shift: every step is 0.5 on all 12 dofs (4 frames, 3 steps); bones unchanged
    row = rep.table["shift"]
    assert row["IJV_avg"] == pytest.approx(0.0, abs=1e-5)
    assert row["MID_avg"] == pytest.approx(3 * 0.5 * np.sqrt(m) * 2.0 / 4, rel=1e-5)
    assert row["Energy_avg"] == pytest.approx(3 * m * (0.5 * 2.0) ** 2 / (m * 4), rel=1e-5)
    assert row["Energy_std"] == pytest.approx(0.0, abs=1e-5)
    # grow: frame i has bones 1.5**i times the reference (rigid motion: first = last seed frame)
    lengths = np.linalg.norm(BONES, axis=1)
    per_frame = np.array([(1.5 ** i - 1) * lengths.mean() * 2.0 for i in (1, 2, 3, 4)])
    np.testing.assert_allclose(rep.ijv_per_frame["grow"], per_frame, rtol=1e-5)
    assert rep.table["grow"]["IJV_avg"] == pytest.approx(per_frame.mean(), rel=1e-5)
    np.testing.assert_allclose(rep.ijv_per_joint["grow"],
                               lengths * np.mean([1.5 ** i - 1 for i in (1, 2, 3, 4)]) * 2.0, rtol=1e-5)
    # ground truth: rigid real continuation -> IJV 0; MID / energy as the metrics compute them
    gt = rep.table[GROUND_TRUTH]
    assert gt["IJV_avg"] < 1e-9
    assert gt["MID_avg"] == pytest.approx(metrics.mid(truth[:5, :4], scale=2.0).mean())
    e = metrics.energy(truth[:5, :4], scale=2.0)
    assert (gt["Energy_avg"], gt["Energy_std"]) == pytest.approx((e.mean(), e.std()))
    np.testing.assert_allclose(rep.energy[GROUND_TRUTH], e)
    assert rep.joint_names == ["Spine", "LArm", "RArm"] and rep.joints.tolist() == [1, 2, 3]
    assert rep.settings["n_seeds"] == 5 and rep.settings["n_frames"] == 4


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


def test_outputs_markdown_csv_json_and_saved_folder(data, tmp_path):
    seed, truth = data
    shift = last_frame_model(10, 12, lambda f: f + 0.5)
    rep = evaluate_models({"LSTM,odd": shift}, (seed, truth, PARENTS), n_frames=5, n_seeds=6,
                          mode="window", energy_threshold=0.01, verbose=0)
    md = rep.to_markdown()
    lines = md.strip().splitlines()
    assert lines[0] == f"| metric | LSTM,odd | {GROUND_TRUTH} |"
    assert [ln.split("|")[1].strip() for ln in lines[2:]] == [
        "IJV_avg", "MID_avg", "Energy_avg", "Energy_std", "IJV_above", "kept"]
    # no cm_per_unit anywhere: values are in data units, printed without "cm"
    assert " cm" not in md
    rows = list(csv.reader(io.StringIO(rep.to_csv())))
    assert rows[0] == ["model", "IJV_avg", "MID_avg", "Energy_avg", "Energy_std", "IJV_above", "kept"]
    assert rows[1][0] == "LSTM,odd"
    assert float(rows[1][3]) == pytest.approx(rep.table["LSTM,odd"]["Energy_avg"])
    # every shift sample has energy 4*0.25/5 = 0.2 > 0.01: all kept
    assert float(rows[1][6]) == 1.0
    meta = json.loads(rep.to_json())
    assert meta["models"] == ["LSTM,odd", GROUND_TRUTH]
    assert len(meta["ijv_per_frame"][GROUND_TRUTH]) == 5 and meta["joint_names"] is None

    out = rep.save(tmp_path / "table1")
    assert sorted(p.name for p in out.iterdir()) == ["arrays.npz", "table.csv", "table.json", "table.md"]
    assert (out / "table.md").read_text() == md
    back = EvaluationReport.load(out)
    assert back.names == rep.names and back.columns == rep.columns
    for name in rep.names:
        np.testing.assert_array_equal(back.energy[name], rep.energy[name])
        np.testing.assert_array_equal(back.ijv_per_joint[name], rep.ijv_per_joint[name])
        assert back.table[name] == pytest.approx(rep.table[name], nan_ok=True)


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
