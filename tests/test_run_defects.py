"""Run-directory defects of issue 21 (#3, #11, #12, #13, #20, #21): each test fails before its fix."""
from __future__ import annotations

import csv
import json
import os
import shutil
from pathlib import Path
from types import SimpleNamespace

import keras
import numpy as np
import pytest
import yaml

import motionzoo.runs as training
from motionzoo.cli import main
from motionzoo.runs import RunError, RunLock, load_run, train_run
from motionzoo.runs import callbacks as run_callbacks
from motionzoo.runs import directory as run_directory
from motionzoo.runs import train as run_train

TINY = dict(units=8, window=30, step=15)


@pytest.fixture(scope="module")
def base_run(tmp_path_factory, synthetic_paths):
    out = tmp_path_factory.mktemp("base") / "run"
    train_run("lstm1_small", out, data=synthetic_paths, epochs=3, overrides=TINY, verbose=0,
              quality_frames=10, quality_seeds=2)
    return out


@pytest.fixture
def run_copy(base_run, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(base_run, out)
    return out


def _state(out: Path) -> dict:
    return json.loads((out / "state.json").read_text())


def _weights_equal(a, b) -> bool:
    return len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))


def _make_best_unbeatable_after(out: Path, value: float = 1e9) -> None:
    """A state whose best any next epoch beats (so that epoch writes model.keras)."""
    state = _state(out)
    state.update(best=value)
    (out / "state.json").write_text(json.dumps(state))


# ------------------------------------------------------------------ #3 quality settings
def test_quality_settings_are_recorded_and_resume_uses_them(run_copy, monkeypatch):
    saved = yaml.safe_load((run_copy / "config.yaml").read_text())["training"]
    assert (saved["quality_frames"], saved["quality_seeds"]) == (10, 2)
    seen = []
    make = run_train._motion_quality
    monkeypatch.setattr(run_train, "_motion_quality",
                        lambda val, frames, seeds: seen.append((frames, seeds)) or make(val, frames, seeds))
    train_run("lstm1_small", run_copy, resume=True, epochs=4, verbose=0)
    assert seen == [(10, 2)]   # the run's own, not the defaults (60, 8)


def test_the_monitor_shortens_the_real_continuation_before_it_drops_seeds():
    from motionzoo.bvh import Skeleton
    from motionzoo.data import MotionSequence

    rng = np.random.default_rng(0)
    # 3 windows (all in the long take) have 400 frames after them, 88 + 9 * 6 have 60
    takes = [rng.normal(size=(n, 6)).astype("float32") for n in [420] + [90] * 9]
    val = MotionSequence(takes, window=10, step=4, batch_size=4, shuffle=False,
                         skeleton=Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1, 0]],
                                           [("Xposition", "Yposition", "Zposition"), ("Zrotation",)]))
    assert (val.seed_count(400), val.seed_count(60)) == (3, 88 + 9 * 6)
    quality = run_train._motion_quality(val, 400, 16)
    assert (quality.truth_frames, len(quality._seeds.data.seed)) == (60, 16)
    quality = run_train._motion_quality(val, 400, 3)   # 400 frames of truth give all 3 seeds
    assert (quality.truth_frames, len(quality._seeds.data.seed)) == (400, 3)


def test_resume_refuses_other_quality_settings_naming_them(run_copy, capsys):
    with pytest.raises(RunError) as info:
        train_run("lstm1_small", run_copy, resume=True, epochs=4, quality_seeds=8, quality_frames=60,
                  verbose=0)
    assert "quality_seeds: the run has 2, the command asks for 8" in str(info.value)
    assert "quality_frames: the run has 10, the command asks for 60" in str(info.value)
    rc = main(["train", "lstm1_small", "--out", str(run_copy), "--resume", "--quality-seeds", "3"])
    assert rc == 1 and "quality_seeds: the run has 2, the command asks for 3" in capsys.readouterr().err
    assert _state(run_copy)["epochs_done"] == 3


def test_a_run_from_before_quality_was_recorded_has_the_old_defaults(run_copy):
    saved = yaml.safe_load((run_copy / "config.yaml").read_text())
    del saved["training"]["quality_frames"], saved["training"]["quality_seeds"]
    (run_copy / "config.yaml").write_text(yaml.safe_dump(saved))
    with pytest.raises(RunError, match="quality_seeds: the run has 8, the command asks for 2"):
        train_run("lstm1_small", run_copy, resume=True, epochs=4, quality_seeds=2, verbose=0)


def test_history_keeps_columns_a_resume_adds(run_copy):
    # the run's first epochs logged no val_ijv (as with --quality-seeds 0); a resume logs it
    with open(run_copy / "history.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    keep = ["epoch", "loss", "val_loss"]
    with open(run_copy / "history.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=keep, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    train_run("lstm1_small", run_copy, resume=True, epochs=4, verbose=0)
    with open(run_copy / "history.csv", newline="") as handle:
        table = list(csv.reader(handle))
    header = table[0]
    assert header[0] == "epoch" and {"val_ijv", "val_mid", "val_energy"} <= set(header)
    assert header == ["epoch"] + sorted(header[1:])
    last = dict(zip(header, table[-1]))
    assert last["epoch"] == "3" and float(last["val_ijv"]) >= 0
    first = dict(zip(header, table[1]))
    assert first["val_ijv"] == "" and float(first["val_loss"]) == float(rows[0]["val_loss"])


# ------------------------------------------------------------------ #11 truncated model.keras
def test_resume_after_a_truncated_model_keras_makes_the_state_true(run_copy):
    data = (run_copy / "model.keras").read_bytes()
    (run_copy / "model.keras").write_bytes(data[:len(data) // 2])
    with pytest.warns(UserWarning, match=r"model.keras: cannot be read as a Keras model.*rewrote it "
                                         r"from last.keras \(epoch 3\).*previous best, epoch \d, is lost"):
        train_run("lstm1_small", run_copy, resume=True, epochs=3, verbose=0)   # nothing to train
    assert (run_copy / "model.keras").read_bytes() == (run_copy / "last.keras").read_bytes()
    state = _state(run_copy)
    assert (state["best_epoch"], state["kept_epoch"], state["wait"]) == (2, 3, 0)
    with open(run_copy / "history.csv", newline="") as handle:
        last_row = list(csv.DictReader(handle))[-1]
    assert state["best"] == pytest.approx(float(last_row["val_loss"]))
    assert json.loads((run_copy / "metrics.json").read_text())["kept_epoch"] == 3
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)   # no fallback warning any more: the file is whole
        load_run(run_copy)


# ------------------------------------------------------------------ #12 history.csv missing
def test_resume_without_history_csv_is_an_error_naming_it(run_copy):
    (run_copy / "history.csv").unlink()
    with pytest.raises(RunError, match=r"cannot resume .*history.csv is missing"):
        train_run("lstm1_small", run_copy, resume=True, epochs=4, verbose=0)
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    assert "A missing or corrupt `config.yaml`, `state.json`, `history.csv`" in readme


# ------------------------------------------------------------------ #13 best ahead of the state
def test_a_crash_between_model_keras_and_last_keras_leaves_model_keras_as_state_says(
        run_copy, monkeypatch):
    _make_best_unbeatable_after(run_copy)   # epoch 4 will be the best: it writes the best model
    before = (run_copy / "model.keras").read_bytes()
    save = run_callbacks._save_model

    def crash_at_last(model, path):
        if path.name == "last.keras":
            raise SystemExit("killed before last.keras")
        save(model, path)

    monkeypatch.setattr(run_callbacks, "_save_model", crash_at_last)
    with pytest.raises(SystemExit):
        train_run("lstm1_small", run_copy, resume=True, epochs=4, verbose=0)
    assert (run_copy / "model.keras").read_bytes() == before    # not ahead of state.json
    assert _state(run_copy)["epochs_done"] == 3
    monkeypatch.setattr(run_callbacks, "_save_model", save)
    train_run("lstm1_small", run_copy, resume=True, epochs=4, verbose=0)
    assert not list(run_copy.glob(".model.pending-*"))         # the stale pending file is gone
    assert _state(run_copy)["kept_epoch"] == 4


def test_a_crash_after_state_json_names_the_pending_best(run_copy, monkeypatch):
    _make_best_unbeatable_after(run_copy)
    replace = os.replace

    def crash_at_rename(src, dst):
        if Path(dst).name == "model.keras" and Path(src).name.startswith(".model.pending-"):
            raise SystemExit("killed before the rename")
        replace(src, dst)

    monkeypatch.setattr(run_callbacks.os, "replace", crash_at_rename)
    with pytest.raises(SystemExit):
        train_run("lstm1_small", run_copy, resume=True, epochs=4, verbose=0)
    monkeypatch.setattr(run_callbacks.os, "replace", replace)
    state = _state(run_copy)
    assert (state["kept_epoch"], state["best_pending"]) == (4, ".model.pending-4.keras")
    pending = keras.saving.load_model(run_copy / ".model.pending-4.keras")
    assert _weights_equal(load_run(run_copy).model.get_weights(), pending.get_weights())
    train_run("lstm1_small", run_copy, resume=True, epochs=4, verbose=0)   # nothing to train
    assert not (run_copy / ".model.pending-4.keras").exists()
    assert _weights_equal(keras.saving.load_model(run_copy / "model.keras").get_weights(),
                          pending.get_weights())


# ------------------------------------------------------------------ #20 messages
def test_a_truncated_keras_file_is_not_called_missing(run_copy):
    data = (run_copy / "last.keras").read_bytes()
    (run_copy / "last.keras").write_bytes(data[:100])
    with pytest.raises(RunError) as info:
        run_directory._load_model(run_copy / "last.keras")
    assert "File not found" not in str(info.value)
    assert "the file is there, 100 bytes, but is not a .keras zip archive: truncated" in str(info.value)


def test_the_summary_counts_the_epochs_this_command_trained(run_copy, capsys):
    assert main(["train", "lstm1_small", "--out", str(run_copy), "--resume", "--epochs", "4"]) == 0
    out = capsys.readouterr().out
    assert "trained lstm1_small for 1 epochs (4 in all)" in out
    assert main(["train", "lstm1_small", "--out", str(run_copy), "--resume", "--epochs", "4"]) == 0
    out = capsys.readouterr().out
    assert "nothing to train" in out and "trained lstm1_small for" not in out
    assert f"nothing trained: {run_copy} holds lstm1_small after 4 epochs" in out


def test_a_lock_that_is_a_directory_is_named(tmp_path):
    (tmp_path / ".lock").mkdir()
    with pytest.raises(RunError, match=r"\.lock is a directory, where motionzoo keeps the run's lock "
                                       r"file; remove it"):
        RunLock(tmp_path).acquire()


# ------------------------------------------------------------------ #21 time budget
def test_the_time_budget_stops_only_between_epochs(tmp_path, synthetic_paths, monkeypatch):
    clock = [0.0]
    monkeypatch.setattr(run_callbacks, "time", SimpleNamespace(perf_counter=lambda: clock[0]))

    class Tick(keras.callbacks.Callback):   # every batch takes 1 "second"
        def on_train_batch_end(self, batch, logs=None):
            clock[0] += 1.0

    out = tmp_path / "run"
    run = train_run("lstm1_small", out, data=synthetic_paths, epochs=10, verbose=0,
                    overrides={**TINY, "batch_size": 8},
                    quality_seeds=0, time_budget=1.5, callbacks=[Tick()])
    batches = len(training.make_splits(run.config, run.training["source"], verbose=0,
                                       **{k: run.training[k] for k in training.SPLIT_FIELDS
                                          if k in run.training})[0])
    assert batches > 3   # a budget of 1.5 batches: cut after the third batch before the fix
    state = _state(out)
    assert state["epochs_done"] == 1
    # the one epoch ran all its batches: last.keras holds as many optimizer steps
    assert state["iterations"] == batches
