"""MotionQuality inside a real model.fit: values reach CSVLogger, EarlyStopping and History."""
from __future__ import annotations

import csv

import keras
import numpy as np
import pytest

from motionzoo import metrics
from motionzoo.callbacks import MotionQuality

PARENTS = np.array([-1, 0, 1])
T, D = 8, 9


def motion(n: int, frames: int) -> np.ndarray:
    """(n, frames, 9) rigid 3-joint chains swinging in the x-y plane (constant bone lengths)."""
    t = np.arange(frames)[None, :, None] * 0.1
    a = t + np.linspace(0, 3, n)[:, None, None]
    root = np.concatenate([0.05 * t + 0 * a, 0 * a, 0 * a], -1)
    j1 = root + np.concatenate([np.cos(a), np.sin(a), 0 * a], -1)
    j2 = j1 + 0.5 * np.concatenate([np.cos(2 * a), np.sin(2 * a), 0 * a], -1)
    return np.stack([root, j1, j2], 2).reshape(n, frames, D).astype("float32")


@pytest.fixture(scope="module")
def windows():
    seq = motion(12, T + 1 + 6)
    x = np.concatenate([seq[:, i:i + T] for i in range(6)])
    y = np.concatenate([seq[:, i + T] for i in range(6)])
    val = motion(5, T + 6)
    return x, y, (val[:, :T], val[:, T:], PARENTS)


def tiny_model():
    keras.utils.set_random_seed(1)
    model = keras.Sequential([keras.Input((T, D)), keras.layers.LSTM(8), keras.layers.Dense(D)])
    model.compile(optimizer="rmsprop", loss="mse")
    return model


def test_fit_writes_metrics_for_csvlogger_earlystopping_and_history(windows, tmp_path):
    x, y, val = windows
    model = tiny_model()
    cb = MotionQuality(val, n_frames=6, n_seeds=4, mode="window", cm_per_unit=2.0)
    stop = keras.callbacks.EarlyStopping(monitor="val_ijv", mode="min", patience=3)
    log, best = tmp_path / "log.csv", tmp_path / "best.keras"
    ckpt = keras.callbacks.ModelCheckpoint(str(best), monitor="val_ijv", mode="min", save_best_only=True)
    hist = model.fit(x, y, validation_data=(x[:8], y[:8]), epochs=2, batch_size=16, verbose=0,
                     callbacks=[cb, stop, ckpt, keras.callbacks.CSVLogger(str(log))])
    assert best.is_file() and ckpt.best == pytest.approx(min(hist.history["val_ijv"]))
    with open(log) as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2
    keys = ("val_ijv", "val_ijv_bones", "val_mid", "val_energy", "val_energy_gap", "val_retention_worst")
    # 6 true frames at the default 120 fps do not reach 400 ms (frame 47): no NaN column for it
    assert "val_err_400ms" not in rows[0]
    for key in keys:
        assert key in rows[0]
        np.testing.assert_allclose([float(r[key]) for r in rows], hist.history[key], rtol=1e-6)
    ijv = hist.history["val_ijv"]
    assert all(v > 0 and np.isfinite(v) for v in ijv)
    assert stop.best == pytest.approx(min(ijv))
    # the last epoch's figures are those of the trained model, recomputed now
    again = cb.compute()
    for key in keys:
        assert again[key] == pytest.approx(hist.history[key][-1], rel=1e-5)
    # energy gap against the real continuation of the same 4 seeds, in cm^2
    truth_e = metrics.energy(val[1][:4], scale=2.0).mean()
    assert again["val_energy_gap"] == pytest.approx(abs(again["val_energy"] - truth_e), rel=1e-6)


class Dataset:
    """MotionSequence surface: seeds(), parents, normalizer, cm_per_unit."""

    parents = PARENTS
    normalizer = None
    cm_per_unit = 1.0

    def __init__(self, val):
        self.val = val
        self.calls = 0

    def seeds(self, n, f):
        self.calls += 1
        self.asked = f
        return self.val[0][:n], self.val[1][:n, :f]


def test_every_n_epochs_repeats_values_and_seeds_are_drawn_once(windows, monkeypatch):
    x, y, val = windows
    ds = Dataset(val)
    cb = MotionQuality(ds, n_frames=3, n_seeds=2, every_n_epochs=2, mode="window", prefix="mq_")
    computed = []
    real = cb.compute
    monkeypatch.setattr(cb, "compute", lambda model=None: computed.append(1) or real(model))
    model = tiny_model()
    hist = model.fit(x, y, epochs=3, batch_size=32, verbose=0, callbacks=[cb])
    assert len(computed) == 2                         # epochs 0 and 2
    assert ds.calls == 1
    h = hist.history["mq_ijv"]
    assert len(h) == 3 and h[1] == h[0] and h[2] != h[0]
    assert "val_ijv" not in hist.history


def test_default_stateful_mode_with_a_zoo_model(windows):
    import motionzoo

    x, y, val = windows
    keras.utils.set_random_seed(2)
    model = motionzoo.build("lstm1", input_dim=D, units=8)
    model.compile(optimizer="rmsprop", loss="mse")
    cb = MotionQuality(val, n_frames=4, n_seeds=3)            # mode="auto": stateful here
    hist = model.fit(x, y, epochs=1, batch_size=32, verbose=0, callbacks=[cb])
    window = MotionQuality(val, n_frames=4, n_seeds=3, mode="window").compute(model)
    # after the seed both schemes predict the same first frame; over 4 frames they agree closely
    assert hist.history["val_ijv"][0] == pytest.approx(window["val_ijv"], rel=1e-3, abs=1e-6)


def test_default_mode_scores_a_plain_keras_model_in_its_own_fit(windows):
    # before: the default mode="stateful" stopped the user's fit at the first epoch's end with
    # "generate: mode='stateful' needs a model with step(frame, states) ...; Sequential has none"
    x, y, val = windows
    keras.utils.set_random_seed(2)
    model = keras.Sequential([keras.Input((T, D)), keras.layers.LSTM(8), keras.layers.Dense(D)])
    model.compile(optimizer="rmsprop", loss="mse")
    hist = model.fit(x, y, epochs=2, batch_size=32, verbose=0,
                     callbacks=[MotionQuality(val, n_frames=4, n_seeds=3)])
    window = MotionQuality(val, n_frames=4, n_seeds=3, mode="window").compute(model)
    assert len(hist.history["val_ijv"]) == 2
    assert hist.history["val_ijv"][-1] == window["val_ijv"]   # the same generation, the same weights
    # evaluate_models picks the same way for such a model
    from motionzoo.evaluation import evaluate_models

    seed, truth, parents = val
    table = evaluate_models({"mine": model}, (seed, truth, parents), n_frames=4, n_seeds=3, verbose=0).table
    assert table["mine"]["IJV_avg"] == pytest.approx(window["val_ijv"], rel=1e-6)


def test_values_match_evaluate_models_and_err_400ms_when_reached(windows):
    from motionzoo.evaluation import evaluate_models

    x, y, _ = windows
    val = motion(5, T + 12)
    val = (val[:, :T], val[:, T:], PARENTS)
    model = tiny_model()
    # 25 fps: 400 ms is generated frame 9, inside the 12 generated and 12 true frames
    got = MotionQuality(val, n_frames=12, n_seeds=4, mode="window", fps=25, cm_per_unit=2.0).compute(model)
    rep = evaluate_models({"m": model}, val, n_frames=12, n_seeds=4, mode="window", fps=25,
                          cm_per_unit=2.0, retention_block=12, verbose=0)
    row = rep.table["m"]
    for key, col in (("val_ijv", "IJV_avg"), ("val_ijv_bones", "IJV_bones"), ("val_mid", "MID_avg"),
                     ("val_energy", "Energy_avg"), ("val_err_400ms", "err_400ms"),
                     ("val_retention_worst", "retention_worst")):
        assert got[key] == pytest.approx(row[col], rel=1e-6), key
    # every link of these chains is rigid: IJV over J=3 joints counts 2 bones
    assert got["val_ijv"] == pytest.approx(got["val_ijv_bones"] * 2 / 3)
    assert all(np.isfinite(v) for v in got.values())


def test_truth_frames_are_what_the_seeds_need(windows):
    x, y, val = windows
    ds = Dataset(val)
    cb = MotionQuality(ds, n_frames=10, n_seeds=2, mode="window", truth_frames=4, fps=25)
    out = cb.compute(tiny_model())
    assert ds.calls == 1 and ds.asked == 4 and cb._data.truth.shape[1] == 4
    # 400 ms (frame 9) is generated but the 4 true frames do not reach it: not logged
    assert "val_err_400ms" not in out and np.isfinite(out["val_retention_worst"])
    assert cb.get_config()["truth_frames"] == 4 and cb.get_config()["retention_block"] == 10


def test_bad_arguments():
    with pytest.raises(ValueError, match="n_seeds must be an integer >= 1"):
        MotionQuality((None, None, PARENTS), n_seeds=0)
    with pytest.raises(ValueError, match="truth_frames must be an integer >= 1"):
        MotionQuality((None, None, PARENTS), truth_frames=0)
    with pytest.raises(ValueError, match="retention_block must be an integer >= 2"):
        MotionQuality((None, None, PARENTS), retention_block=1)
    cb = MotionQuality(np.zeros((2, 3)), n_frames=2)
    with pytest.raises(TypeError, match="validation_data: expected a MotionSequence"):
        cb.compute(tiny_model())


def test_the_held_seeds_and_one_epochs_figures_are_what_compute_logs(windows):
    import dataclasses

    import motionzoo
    from motionzoo.callbacks import figures, quality, seeds

    x, y, val = windows
    assert motionzoo.MotionQuality is MotionQuality is quality.MotionQuality
    ds = Dataset(val)
    cb = MotionQuality(ds, n_frames=5, n_seeds=3, mode="window", cm_per_unit=2.0, fps=25)
    assert cb._data is None                          # nothing drawn before the first use
    model = tiny_model()
    got = cb.compute(model)
    held = cb._seeds
    assert isinstance(held, seeds.ValidationSeeds) and ds.calls == 1
    np.testing.assert_array_equal(held.data.truth, val[1][:3, :5])
    assert held.bones.tolist() == [1, 2]             # every link of the chains is rigid
    assert held.truth_energy == pytest.approx(metrics.energy(val[1][:3, :5], scale=2.0).mean())
    assert held.reference_step == pytest.approx(metrics.mean_step(val[1][:3, :5], scale=2.0))
    assert held.horizons_ms == ()                    # 400 ms at 25 fps is frame 9, beyond 5
    with pytest.raises(dataclasses.FrozenInstanceError):
        held.bones = np.array([1])
    again = figures.epoch_figures(model, held, 5, mode="window", block=cb.retention_block)
    assert again == got
    # drawn once: a second compute scores the same seeds
    cb.compute(model)
    assert cb._seeds is held and ds.calls == 1
