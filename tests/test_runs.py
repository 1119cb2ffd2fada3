"""Run directories: the best model survives resumes, settings are honoured or refused, one writer
at a time, crash-consistent state, and every corrupt file is named (issue 14)."""
from __future__ import annotations

import csv
import json
import os
import shutil
from pathlib import Path

import keras
import numpy as np
import pytest
import yaml

import motionzoo.runs as training
from motionzoo.cli import main
from motionzoo.runs import RunError, RunLock, load_run, run_splits, train_run
from motionzoo.runs import callbacks as run_callbacks
from motionzoo.runs import train as run_train

TINY = dict(units=8, window=30, step=15)
TINY_ARGS = ["units=8", "window=30", "step=15"]


@pytest.fixture(scope="module")
def base_run(tmp_path_factory, synthetic_paths):
    out = tmp_path_factory.mktemp("base") / "run"
    train_run("lstm1_small", out, data=synthetic_paths, epochs=3, overrides=TINY, verbose=0)
    return out


@pytest.fixture
def run_copy(base_run, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(base_run, out)
    return out


def _make_first_epoch_the_best(run: Path) -> None:
    """Epoch 1 (0-based 0) becomes the run's unbeatable best, with EarlyStopping having waited 2."""
    rows = list(csv.DictReader(open(run / "history.csv")))
    rows[0]["val_loss"] = "1e-09"
    with open(run / "history.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    state = json.loads((run / "state.json").read_text())
    state.update(best=1e-9, best_epoch=0, wait=2)
    (run / "state.json").write_text(json.dumps(state))


def _epochs(out: Path) -> list[int]:
    with open(out / "history.csv") as handle:
        return [int(row["epoch"]) for row in csv.DictReader(handle)]


def _weights_equal(a, b) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(a, b))


# ------------------------------------------------------------------ 1: the best model stays
def test_resume_with_nothing_left_to_train_keeps_model_keras(run_copy, capsys):
    before = (run_copy / "model.keras").read_bytes()
    run = train_run("lstm1_small", run_copy, resume=True, epochs=3, verbose=0)
    assert "nothing to train" in capsys.readouterr().out
    assert (run_copy / "model.keras").read_bytes() == before
    assert _epochs(run_copy) == [0, 1, 2]
    assert _weights_equal(run.model.get_weights(),
                          keras.saving.load_model(run_copy / "model.keras").get_weights())


def test_resume_keeps_the_runs_best_and_continues_early_stopping(run_copy):
    # make epoch 0 the run's unbeatable best, then resume with patience 3: EarlyStopping must
    # count the two epochs already waited and stop after one more, keeping model.keras
    best_model = keras.saving.load_model(run_copy / "model.keras")
    _make_first_epoch_the_best(run_copy)
    best_bytes = (run_copy / "model.keras").read_bytes()

    run = train_run("lstm1_small", run_copy, resume=True, epochs=20, patience=3, verbose=0)
    assert _epochs(run_copy) == [0, 1, 2, 3]  # a fresh EarlyStopping would train 4 more epochs
    state = json.loads((run_copy / "state.json").read_text())
    assert (state["epochs_done"], state["best_epoch"], state["wait"], state["stopped_early"]) == \
        (4, 0, 3, True)
    assert (run_copy / "model.keras").read_bytes() == best_bytes
    assert _weights_equal(run.model.get_weights(), best_model.get_weights())
    last = keras.saving.load_model(run_copy / "last.keras")
    assert not _weights_equal(last.get_weights(), best_model.get_weights())


def test_resume_of_an_early_stopped_run_trains_only_with_more_patience(run_copy, capsys):
    state = json.loads((run_copy / "state.json").read_text())
    state.update(best_epoch=0, wait=2, stopped_early=True)
    (run_copy / "state.json").write_text(json.dumps(state))
    train_run("lstm1_small", run_copy, resume=True, epochs=10, patience=2, verbose=0)
    assert "stopped early" in capsys.readouterr().out and _epochs(run_copy) == [0, 1, 2]


# ------------------------------------------------------------------ 2: settings must agree
def test_resume_refuses_different_settings_naming_each(run_copy, synthetic_paths, capsys):
    with pytest.raises(RunError) as info:
        train_run("lstm2_small", run_copy, resume=True, overrides={"units": 16}, seed=3,
                  data=synthetic_paths[:2], verbose=0)
    message = str(info.value)
    assert "model: the run trained 'lstm1_small', the command asks for 'lstm2_small'" in message
    assert "units: the run has 8, the command asks for 16" in message
    assert "seed: the run has 0, the command asks for 3" in message
    assert "data: the run was trained on 4 files" in message
    assert _epochs(run_copy) == [0, 1, 2]
    # the CLI: one line, non-zero exit
    rc = main(["train", "lstm1_small", "--out", str(run_copy), "--resume", "--cm-per-unit", "2.5"])
    err = capsys.readouterr().err
    assert rc == 1 and len(err.strip().splitlines()) == 1
    assert "cm_per_unit: the run has none, the command asks for 2.5" in err


def test_resume_refuses_different_training_fields(run_copy):
    # training-section overrides used to be looked up under data: both sides read None
    with pytest.raises(RunError) as info:
        train_run("lstm1_small", run_copy, resume=True, overrides={"bone_loss": 0.5, "input_noise": 0.1},
                  verbose=0)
    assert "bone_loss: the run has None, the command asks for 0.5" in str(info.value)
    assert "input_noise: the run has None, the command asks for 0.1" in str(info.value)
    assert _epochs(run_copy) == [0, 1, 2]


def test_resume_accepts_the_same_settings_and_a_longer_epochs(run_copy, synthetic_paths):
    run = train_run("lstm1_small", run_copy, resume=True, overrides=dict(TINY), seed=0,
                    data=synthetic_paths, epochs=4, patience=10, verbose=0)
    assert _epochs(run_copy) == [0, 1, 2, 3] and run.metrics["epochs"] == 4
    saved = yaml.safe_load((run_copy / "config.yaml").read_text())["training"]
    assert (saved["epochs"], saved["patience"]) == (4, 10)


# ------------------------------------------------------------------ 3: absolute data, fingerprint
def test_data_are_stored_absolute_with_a_fingerprint(tmp_path, synthetic_paths, monkeypatch):
    data = tmp_path / "work" / "syn"
    data.mkdir(parents=True)
    for p in synthetic_paths:
        shutil.copy(p, data)
    monkeypatch.chdir(tmp_path / "work")
    train_run("lstm1_small", "run", data="syn", epochs=1, overrides=TINY, verbose=0)
    saved = yaml.safe_load(Path("run/config.yaml").read_text())["training"]
    assert saved["source"] == str(data.resolve())
    assert saved["fingerprint"]["files"] == 4
    assert saved["fingerprint"]["bytes"] == sum(Path(p).stat().st_size for p in synthetic_paths)
    # another working directory, with a different syn/ there: the run's own data are used
    other = tmp_path / "elsewhere"
    (other / "syn").mkdir(parents=True)
    monkeypatch.chdir(other)
    run = load_run(tmp_path / "work" / "run")
    _, _, test = run_splits(run)
    assert test.n_windows > 0
    # the data change: refuse, saying so
    victim = sorted(data.glob("*.bvh"))[0]
    victim.write_bytes(victim.read_bytes() + b"\n")
    with pytest.raises(RunError, match="changed since it was trained: it had 4 files"):
        run_splits(run)
    with pytest.raises(RunError, match="changed since it was trained"):
        train_run("lstm1_small", tmp_path / "work" / "run", resume=True, epochs=2, verbose=0)


# ------------------------------------------------------------------ 4: one writer at a time
def test_a_second_writer_is_refused(run_copy, synthetic_paths):
    with RunLock(run_copy):
        assert (run_copy / ".lock").read_text().strip() == str(os.getpid())
        with pytest.raises(RunError, match=rf"is in use by another training \(pid {os.getpid()}, "
                                           rf"lock file .*\.lock\)"):
            train_run("lstm1_small", run_copy, resume=True, epochs=4, verbose=0)
    assert not (run_copy / ".lock").exists()
    assert _epochs(run_copy) == [0, 1, 2]


def test_a_stale_lock_of_a_dead_process_is_taken_over_and_released(run_copy):
    (run_copy / ".lock").write_text("999999999\n")
    train_run("lstm1_small", run_copy, resume=True, epochs=4, verbose=0)
    assert _epochs(run_copy) == [0, 1, 2, 3]
    assert not (run_copy / ".lock").exists()


def test_the_lock_is_released_when_training_fails(run_copy):
    with pytest.raises(RunError):
        train_run("lstm1_small", run_copy, resume=True, seed=5, verbose=0)
    with RunLock(run_copy):  # would raise if the failed training still held it
        pass


# ------------------------------------------------------------------ 5: write order
def test_state_json_is_written_after_the_checkpoint_it_describes(tmp_path, synthetic_paths,
                                                               monkeypatch):
    writes = []
    save, write = run_callbacks._save_model, run_callbacks._write_json

    def logged_save(model, path):
        save(model, path)
        writes.append(path.name)

    def logged_write(path, data):
        if path.name == "state.json" and len(writes) and writes.count("state.json") == 1:
            raise SystemExit("killed between last.keras and state.json")
        write(path, data)
        writes.append(path.name)

    monkeypatch.setattr(run_callbacks, "_save_model", logged_save)
    monkeypatch.setattr(run_callbacks, "_write_json", logged_write)
    out = tmp_path / "run"
    with pytest.raises(SystemExit):
        train_run("lstm1_small", out, data=synthetic_paths, epochs=3, overrides=TINY, verbose=0)
    assert writes[-1] == "last.keras" and writes.count("state.json") == 1
    assert writes.index("state.json") > writes.index("last.keras")
    assert json.loads((out / "state.json").read_text())["epochs_done"] == 1
    monkeypatch.setattr(run_callbacks, "_save_model", save)
    monkeypatch.setattr(run_callbacks, "_write_json", write)
    # last.keras and history.csv hold epoch 2, state.json does not: resume after epoch 2
    with pytest.warns(UserWarning, match="was not updated after epoch 2"):
        train_run("lstm1_small", out, resume=True, epochs=3, verbose=0)
    assert _epochs(out) == [0, 1, 2]
    assert json.loads((out / "state.json").read_text())["epochs_done"] == 3


def test_history_rows_of_an_unfinished_epoch_are_dropped_on_resume(run_copy):
    state = json.loads((run_copy / "state.json").read_text())
    state["epochs_done"] = 2  # as if killed after the history row of epoch 3, before last.keras
    state["iterations"] = None
    (run_copy / "state.json").write_text(json.dumps(state))
    train_run("lstm1_small", run_copy, resume=True, epochs=4, patience=10, verbose=0)
    assert _epochs(run_copy) == [0, 1, 2, 3]


# ------------------------------------------------------------------ 6: no silent overwrite
def test_train_refuses_to_overwrite_a_run_unless_asked(run_copy, synthetic_paths, capsys):
    rc = main(["train", "lstm1_small", "--data", *synthetic_paths, "--out", str(run_copy),
               "--epochs", "1", "--verbose", "0", *TINY_ARGS])
    err = capsys.readouterr().err
    assert rc == 1 and len(err.strip().splitlines()) == 1
    assert "already holds a trained run (model.keras, last.keras, state.json, metrics.json)" in err
    assert "--resume" in err and "--overwrite" in err
    assert _epochs(run_copy) == [0, 1, 2]
    assert main(["train", "lstm1_small", "--data", *synthetic_paths, "--out", str(run_copy),
                 "--epochs", "1", "--verbose", "0", "--overwrite", *TINY_ARGS]) == 0
    assert _epochs(run_copy) == [0]


# ------------------------------------------------------------------ 7: saved normaliser reused
def test_resume_reuses_the_saved_normalizer(run_copy, monkeypatch):
    from motionzoo.data import MotionSequence, Normalizer

    def refit(self, normalizer):
        raise AssertionError("the normaliser was refitted on resume")

    monkeypatch.setattr(MotionSequence, "_fit", refit)
    run = train_run("lstm1_small", run_copy, resume=True, epochs=4, patience=10, verbose=0)
    saved = Normalizer.load(run_copy / "normalizer.json")
    np.testing.assert_array_equal(run.normalizer.mean_, saved.mean_)
    np.testing.assert_array_equal(run.normalizer.scale_, saved.scale_)


# ------------------------------------------------------------------ 9: corrupt files are named
@pytest.mark.parametrize("name, content, message", [
    ("config.yaml", "config: [unclosed\n", r"config.yaml: not valid YAML: line 2, column 1"),
    ("config.yaml", "- just\n- a list\n", r"config.yaml: expected the mappings 'config' and "
                                          r"'training'"),
    ("config.yaml", None, r"config.yaml is missing"),
])
def test_a_corrupt_config_is_named(run_copy, name, content, message):
    if content is None:
        (run_copy / name).unlink()
    else:
        (run_copy / name).write_text(content)
    with pytest.raises(RunError, match=message):
        load_run(run_copy)


def test_a_config_without_a_data_section_is_an_error(run_copy):
    saved = yaml.safe_load((run_copy / "config.yaml").read_text())
    del saved["config"]["data"]
    (run_copy / "config.yaml").write_text(yaml.safe_dump(saved))
    with pytest.raises(RunError, match=r"config.yaml: expected a 'data:' section .*found no data "
                                       r"section"):
        load_run(run_copy)


@pytest.mark.parametrize("name, content, message", [
    ("state.json", "{not json", r"state.json: not valid JSON"),
    ("state.json", '{"epochs": 3}', r"state.json: expected \{\"epochs_done\""),
    ("state.json", None, r"state.json is missing, so the number of finished epochs is unknown"),
    ("history.csv", "epoch,loss,val_loss\n0,abc,1\n", r"history.csv: line 2: column 'loss': "
                                                      r"expected a number, found 'abc'"),
])
def test_corrupt_resume_files_are_named(run_copy, name, content, message):
    if content is None:
        (run_copy / name).unlink()
    else:
        (run_copy / name).write_text(content)
    with pytest.raises(RunError, match=message):
        train_run("lstm1_small", run_copy, resume=True, epochs=4, verbose=0)


def test_an_unreadable_model_falls_back_to_last_keras(run_copy):
    (run_copy / "model.keras").write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.warns(UserWarning, match=r"model.keras: cannot be read as a Keras model .*; using "
                                         r".*last.keras \(the latest epoch, not necessarily the best\)"):
        run = load_run(run_copy)
    last = keras.saving.load_model(run_copy / "last.keras")
    assert _weights_equal(run.model.get_weights(), last.get_weights())
    (run_copy / "last.keras").write_bytes(b"")
    with pytest.raises(RunError, match=r"last.keras: cannot be read as a Keras model"):
        with pytest.warns(UserWarning):
            load_run(run_copy)


def test_a_corrupt_metrics_json_does_not_block_generate(run_copy, synthetic_paths, tmp_path,
                                                        capsys):
    (run_copy / "metrics.json").write_text("{garbage")
    with pytest.warns(UserWarning, match=r"metrics.json is unreadable"):
        assert load_run(run_copy).metrics == {}
    assert main(["generate", str(run_copy), "--seed", synthetic_paths[0], "--frames", "3",
                 "--out", str(tmp_path / "g.npz")]) == 0


# ------------------------------------------------------------------ 10: --overwrite never destroys first
def _snapshot(directory: Path) -> dict[str, bytes]:
    return {str(p.relative_to(directory)): p.read_bytes()
            for p in sorted(directory.rglob("*")) if p.is_file()}


def _staging_left(directory: Path) -> list[str]:
    return sorted(p.name for p in [*directory.parent.iterdir(), *directory.iterdir()]
                  if ".new-" in p.name or ".old-" in p.name)


@pytest.mark.parametrize("args, message", [
    (["lstm1_smal"], "unknown model 'lstm1_smal'"),
    (["lstm1_small", "window=abc"], "window"),
    (["lstm1_small", "--split-by", "file", "--val", "40", "--test", "40"], "nothing is left for training"),
])
def test_overwrite_checks_the_command_before_touching_the_old_run(run_copy, synthetic_paths, capsys,
                                                                  args, message):
    # issue 21 #1: these deleted the trained run and then failed
    before = _snapshot(run_copy)
    rc = main(["train", *args, "--data", *synthetic_paths, "--out", str(run_copy), "--overwrite",
               "--epochs", "1", "--verbose", "0", *TINY_ARGS[:1]])
    err = capsys.readouterr().err
    assert rc == 1 and message in err and len(err.strip().splitlines()) == 1
    assert _snapshot(run_copy) == before
    assert _staging_left(run_copy) == []


class _FailInFirstEpoch(keras.callbacks.Callback):
    def __init__(self, error):
        super().__init__()
        self.error = error

    def on_train_batch_end(self, batch, logs=None):
        raise self.error


def test_overwrite_keeps_the_old_run_until_the_first_epoch_of_the_new_one_finished(
        run_copy, synthetic_paths, monkeypatch):
    before = _snapshot(run_copy)
    # an exception in the first epoch
    with pytest.raises(RuntimeError, match="boom"):
        train_run("lstm1_small", run_copy, data=synthetic_paths, overwrite=True, epochs=1,
                  overrides=TINY, callbacks=[_FailInFirstEpoch(RuntimeError("boom"))], verbose=0)
    assert _snapshot(run_copy) == before and _staging_left(run_copy) == []
    # Ctrl-C in the first epoch
    with pytest.raises(training.TrainingInterrupted,
                       match="still holds the previous run, unchanged") as info:
        train_run("lstm1_small", run_copy, data=synthetic_paths, overwrite=True, epochs=1,
                  overrides=TINY, callbacks=[_FailInFirstEpoch(KeyboardInterrupt())], verbose=0)
    assert not info.value.resumable
    assert _snapshot(run_copy) == before and _staging_left(run_copy) == []
    # Ctrl-C before training starts (reading the data)
    real = run_train._plan_splits

    def interrupted(*args, **kwargs):
        real(*args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(run_train, "_plan_splits", interrupted)
    with pytest.raises(training.TrainingInterrupted, match="still holds the previous run"):
        train_run("lstm1_small", run_copy, synthetic=True, overwrite=True, epochs=1,
                  overrides=TINY, verbose=0)
    assert _snapshot(run_copy) == before and _staging_left(run_copy) == []


def test_overwrite_swaps_the_new_run_in_and_keeps_other_files(run_copy, synthetic_paths):
    (run_copy / "notes.txt").write_text("mine")
    (run_copy / "eval").mkdir()
    (run_copy / "eval" / "table.md").write_text("| metric |")
    run = train_run("lstm1_small", run_copy, synthetic=True, overwrite=True, epochs=1,
                    overrides=TINY, quality_seeds=0, verbose=0)
    assert _epochs(run_copy) == [0] and run.metrics["epochs"] == 1
    assert (run_copy / "notes.txt").read_text() == "mine"
    assert (run_copy / "eval" / "table.md").read_text() == "| metric |"
    saved = yaml.safe_load((run_copy / "config.yaml").read_text())["training"]
    # the synthetic data are recorded (and found) in the run directory, not the staging folder
    assert saved["data"] == str((run_copy / "synthetic_data").resolve())
    assert all(Path(s).parent == (run_copy / "synthetic_data").resolve() for s in saved["source"])
    assert len(list((run_copy / "synthetic_data").glob("*.bvh"))) == len(saved["source"])
    assert _staging_left(run_copy) == [] and not (run_copy / ".lock").exists()
    _, _, test = run_splits(load_run(run_copy))
    assert test.n_windows > 0


# ------------------------------------------------------------------ 11: issue 18 s.4, own data
def test_the_split_is_recorded_and_info_prints_it(base_run, capsys):
    run = load_run(base_run)
    record = json.loads((base_run / "splits.json").read_text())
    train, val, test = run_splits(run)
    for part, seq in (("train", train), ("val", val), ("test", test)):
        assert record[part]["windows"] == seq.n_windows and record[part]["batches"] == len(seq)
        f, s = seq.index   # every window lies inside one of its file's recorded frame ranges
        ranges = {e["file"]: e["frames"] for e in record[part]["files"]}
        for fi, st in zip(f, s):
            assert any(a <= st and st + 31 <= b for a, b in ranges[seq.files[fi]])
    assert (record["by"], record["seed"], record["window"], record["step"]) == ("window", 0, 30, 15)
    assert all(len(e["digest"]) == 64 for e in record["train"]["files"])
    assert main(["info", str(base_run)]) == 0   # before: "unknown model" for a run directory
    out = capsys.readouterr().out
    assert f"train: {train.n_windows} windows, {len(train)} batches, " in out
    assert f"test: {test.n_windows} windows" in out and "frames " in out
    tests = "\n".join(line for line in out.split("test:")[1].splitlines()[1:])
    for entry in record["test"]["files"]:
        assert Path(entry["file"]).name in tests


def test_summary_metrics_and_state_describe_the_kept_epoch_and_the_last(run_copy, capsys):
    # make epoch 1 (0-based 0) the unbeatable best; the resume then stops after epoch 4
    _make_first_epoch_the_best(run_copy)
    assert main(["train", "lstm1_small", "--out", str(run_copy), "--resume", "--epochs", "20",
                 "--patience", "3", "--verbose", "0"]) == 0
    out = capsys.readouterr().out
    last_row = list(csv.DictReader(open(run_copy / "history.csv")))[-1]
    metrics = json.loads((run_copy / "metrics.json").read_text())
    assert (metrics["kept_epoch"], metrics["val_loss"], metrics["epochs"]) == (1, 1e-9, 4)
    assert metrics["last_epoch"]["epoch"] == 4
    assert metrics["last_epoch"]["val_loss"] == pytest.approx(float(last_row["val_loss"]))
    state = json.loads((run_copy / "state.json").read_text())
    assert (state["kept_epoch"], state["last_epoch"], state["best_epoch"]) == (1, 4, 0)
    assert state["files"]["model.keras"].startswith("epoch 1 ")
    assert state["files"]["last.keras"].startswith("epoch 4 ")
    assert "model.keras: epoch 1 (lowest val_loss): val_loss=1e-09" in out
    assert f"last.keras: epoch 4 (the last): val_loss={float(last_row['val_loss']):.4g}" in out


def test_small_data_warn_naming_the_split_and_what_the_recipe_needs(tmp_path, synthetic_paths):
    with pytest.warns(UserWarning) as caught:
        train_run("lstm1_small", tmp_path / "run", data=synthetic_paths[:3], epochs=1,
                  overrides=TINY, quality_seeds=0, verbose=0)
    lines = [str(w.message) for w in caught]
    # 3 files of 400 frames make 75 windows of 30 (step 15); 10 % each held out
    assert "the data are too small to train lstm1_small on: 3 files make 71 windows of 30 frames " \
           "(step 15), 55 for training: 2 batches of 32 per epoch; the recipe needs at least 4 " \
           "batches (128 training windows)" in "\n".join(lines)
    assert any(line.startswith("the validation split comes from one file (synthetic_")
               for line in lines)
    assert any(line.startswith("the test split has 1 batch (8 windows, batch_size 32) from 1 "
                               "file, fewer than 4") for line in lines)


def test_the_default_file_split_of_five_takes_trains(bvh_dir):
    from motionzoo.models.registry import resolve_config

    takes = sorted((bvh_dir / "bandai_namco_dataset1").glob("*.bvh"))
    # before: five takes split by file failed ("leaves none for training")
    train, val, test = training.make_splits(resolve_config("lstm3_long_small"),
                                            [str(p) for p in takes[40:45]], by="file", verbose=0)
    n = train.n_windows + val.n_windows + test.n_windows
    assert 2 * train.n_windows >= n and val.n_windows and test.n_windows
    assert len({*train.index[0].tolist()} & {*test.index[0].tolist()}) == 0
    # two takes long enough for lstm3_small's 200-frame window: say what to pass
    with pytest.raises(RunError, match=r"a split by file needs 3 files long enough for a window "
                                       r"\(201 frames.*2 are: split by window"):
        training.make_splits(resolve_config("lstm3_small"), [str(p) for p in takes[40:45]],
                             by="file", verbose=0)


def test_make_splits_says_once_which_files_are_too_short(bvh_dir):
    from motionzoo.models.registry import resolve_config

    takes = sorted((bvh_dir / "bandai_namco_dataset1").glob("*.bvh"))[40:44]
    short = sorted((bvh_dir / "xia_deep_motion_editing").glob("*.bvh"))[:1]   # 35 frames at 30 fps
    # before: the probe that sizes the default parts said it too, so every run printed it twice
    with pytest.warns(UserWarning) as caught:
        training.make_splits(resolve_config("lstm3_long_small"), [*map(str, takes), str(short[0])],
                             joint_map="auto", joints="shared", verbose=0)
    skipped = [str(w.message) for w in caught if str(w.message).startswith("skipped 1 file(s) shorter")]
    assert len(skipped) == 1 and short[0].name in skipped[0]


@pytest.mark.slow
def test_evaluate_refuses_a_run_trained_on_another_runs_test_files(base_run, synthetic_paths,
                                                                  tmp_path, capsys):
    other = tmp_path / "seed2"   # seed 2 trains on the take whose end is base_run's test split
    train_run("lstm1_small", other, data=synthetic_paths, epochs=1, overrides=TINY, seed=2,
              quality_seeds=0, verbose=0)
    args = ["evaluate", str(base_run), str(other), "--out", str(tmp_path / "eval"), "--n-frames",
            "3", "--n-seeds", "2"]
    assert main(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    test_file = json.loads((base_run / "splits.json").read_text())["test"]["files"][0]["file"]
    assert len(err) == 1 and f"{other} trained on 1 of the 1 file of the test split of " \
                             f"{base_run} ({Path(test_file).name} frames " in err[0]
    assert "--allow-overlap" in err[0] and not (tmp_path / "eval" / "table.md").exists()
    assert main([*args, "--allow-overlap"]) == 0
    assert "warning: " in capsys.readouterr().err
    table = (tmp_path / "eval" / "table.md").read_text()
    assert f"warning: not held out: {other} trained on 1 of the 1 file" in table
    saved = json.loads((tmp_path / "eval" / "table.json").read_text())
    assert saved["settings"]["overlap"][0].startswith(f"{other} trained on")
    # its own test split: no refusal
    assert main(["evaluate", str(base_run), "--out", str(tmp_path / "own"), "--n-frames", "3",
                 "--n-seeds", "2"]) == 0


def test_evaluate_refuses_a_preset_on_its_own_training_takes(bvh_dir, tmp_path, capsys):
    card = json.loads((Path(training.__file__).parents[1] / "presets" / "lstm3_small" /
                       "card.json").read_text())
    take = bvh_dir / "bandai_namco_dataset1" / card["training"]["train_files"][0]
    assert main(["evaluate", "--preset", "lstm3_small", "--data", str(take), "--out",
                 str(tmp_path / "e"), "--n-frames", "3", "--n-seeds", "1"]) == 1
    err = capsys.readouterr().err
    assert f"preset lstm3_small trained on 1 of the 1 file of the --data files ({take.name} " in err


def test_a_run_without_splits_json_gets_it_derived_and_written_on_resume(run_copy, capsys):
    recorded = json.loads((run_copy / "splits.json").read_text())
    (run_copy / "splits.json").unlink()   # a run trained before splits were recorded
    derived = training.read_splits(run_copy)
    assert derived["derived"].startswith("splits.json was not written by this run's training")
    assert {k: derived[k] for k in ("train", "val", "test")} == \
        {k: recorded[k] for k in ("train", "val", "test")}
    assert main(["info", str(run_copy)]) == 0 and "derived from its data" in capsys.readouterr().out
    train_run("lstm1_small", run_copy, resume=True, epochs=4, patience=10, verbose=0)
    assert json.loads((run_copy / "splits.json").read_text()) == recorded


def test_overwrite_of_the_current_directory(run_copy, monkeypatch):
    monkeypatch.chdir(run_copy)
    train_run("lstm1_small", ".", synthetic=True, overwrite=True, epochs=1, overrides=TINY,
              quality_seeds=0, verbose=0)
    assert _epochs(run_copy) == [0] and _staging_left(run_copy) == []


def test_the_run_keeps_the_whole_list_of_skipped_short_files(tmp_path, synthetic_paths):
    # issue 21 #23: the warning shows the first few names and says where the full list is
    short = []
    for i in range(5):
        lines = Path(synthetic_paths[0]).read_text().splitlines()
        at = next(k for k, line in enumerate(lines) if line.startswith("Frames:"))
        lines[at] = "Frames: 10"
        path = tmp_path / f"short_{i}.bvh"
        path.write_text("\n".join(lines[:at + 2 + 10]) + "\n")
        short.append(str(path))
    with pytest.warns(UserWarning, match=r"skipped 5 file\(s\) shorter than window \+ 1 = 31 frames: 10 "
                                         r"frames long: short_0.bvh \(10 frames\), .* and 2 more \(the "
                                         r"full list: .*skipped_files.txt in a run directory\)"):
        run = train_run("lstm1_small", tmp_path / "run", data=synthetic_paths + short, epochs=1,
                        overrides=TINY, quality_seeds=0, verbose=0)
    listed = (run.directory / "skipped_files.txt").read_text().splitlines()
    assert listed == [f"{p} (10 frames)" for p in short]
