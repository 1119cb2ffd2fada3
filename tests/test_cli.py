"""The command line and run directories, end to end on tiny synthetic runs."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import keras
import numpy as np
import pytest

import motionzoo
from motionzoo.cli import main, parse_overrides
from motionzoo.runs import TrainingInterrupted, load_run, train_run

TINY = ["units=8", "window=30", "step=15"]


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory, synthetic_paths):
    out = tmp_path_factory.mktemp("run") / "lstm1"
    rc = main(["train", "lstm1_small", "--data", *synthetic_paths, "--out", str(out),
               "--epochs", "2", "--verbose", "0", *TINY])
    assert rc == 0
    return out


def test_parse_overrides_reads_yaml_values():
    assert parse_overrides(["units=256", "learning_rate=1e-4", "targets=next"]) == {
        "units": 256, "learning_rate": 1e-4, "targets": "next"}


def test_train_writes_a_complete_run_directory(trained_run):
    for name in ("config.yaml", "model.keras", "last.keras", "normalizer.json", "skeleton.bvh",
                 "history.csv", "state.json", "metrics.json"):
        assert (trained_run / name).is_file(), name
    with open(trained_run / "history.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2
    for key in ("loss", "val_loss", "val_ijv", "val_mid", "val_energy"):
        assert np.isfinite(float(rows[-1][key])), key
    state = json.loads((trained_run / "state.json").read_text())
    best_epoch = int(np.argmin([float(r["val_loss"]) for r in rows]))
    assert {k: state[k] for k in ("epochs_done", "completed", "stopped_early", "monitor",
                                  "best_epoch", "wait")} == {
        "epochs_done": 2, "completed": True, "stopped_early": False, "monitor": "val_loss",
        "best_epoch": best_epoch, "wait": 1 - best_epoch}
    assert state["best"] == pytest.approx(min(float(r["val_loss"]) for r in rows))
    assert not (trained_run / ".lock").exists()
    run = load_run(trained_run)
    assert run.config["architecture"]["units"] == 8
    assert run.skeleton.n_joints == 64
    assert run.model.count_params() > 0


@pytest.mark.slow
def test_resume_continues_from_the_last_epoch(tmp_path, synthetic_paths):
    out = tmp_path / "run"
    train_run("lstm1_small", out, data=synthetic_paths, epochs=1, overrides=dict(units=8, window=30, step=15),
              verbose=0)
    before = load_run(out).model.get_weights()
    run = train_run("lstm1_small", out, resume=True, epochs=3, verbose=0)
    with open(out / "history.csv") as handle:
        epochs = [int(row["epoch"]) for row in csv.DictReader(handle)]
    assert epochs == [0, 1, 2]
    assert run.metrics["epochs"] == 3
    assert any(not np.allclose(a, b) for a, b in zip(before, run.model.get_weights()))


class _Interrupt(keras.callbacks.Callback):
    """Ctrl-C at batch 1 of epoch ``epoch``; remembers the weights after each finished epoch."""

    def __init__(self, epoch):
        super().__init__()
        self.epoch, self.finished = epoch, []

    def on_epoch_begin(self, epoch, logs=None):
        self.current = epoch

    def on_epoch_end(self, epoch, logs=None):
        self.finished.append(self.model.get_weights())

    def on_train_batch_end(self, batch, logs=None):
        if self.current == self.epoch and batch == 1:
            raise KeyboardInterrupt


def test_interrupt_leaves_a_usable_checkpoint_and_says_what_it_holds(tmp_path, synthetic_paths):
    out = tmp_path / "run"
    stop = _Interrupt(epoch=1)
    with pytest.raises(TrainingInterrupted) as info:
        train_run("lstm1_small", out, data=synthetic_paths, epochs=3, verbose=0,
                  overrides=dict(units=8, window=30, step=15), callbacks=[stop])
    assert str(info.value) == (f"interrupted during epoch 2: {out / 'last.keras'} holds epoch 1 "
                               f"(the last finished), {out / 'model.keras'} the best (epoch 1)")
    assert info.value.resumable and info.value.epochs_done == 1
    # last.keras holds the finished epoch, not the mid-epoch weights
    model = keras.saving.load_model(out / "last.keras")
    assert len(stop.finished) == 1
    for saved, finished in zip(model.get_weights(), stop.finished[0]):
        np.testing.assert_array_equal(saved, finished)
    assert json.loads((out / "state.json").read_text())["epochs_done"] == 1
    run = train_run("lstm1_small", out, resume=True, epochs=2, verbose=0)
    assert run.metrics["epochs"] == 2


def test_interrupt_before_the_first_epoch_promises_nothing(tmp_path, synthetic_paths, capsys):
    out = tmp_path / "run"
    with pytest.raises(TrainingInterrupted) as info:
        train_run("lstm1_small", out, data=synthetic_paths, epochs=3, verbose=0,
                  overrides=dict(units=8, window=30, step=15), callbacks=[_Interrupt(epoch=0)])
    assert not info.value.resumable and not (out / "last.keras").exists()
    assert "before any epoch finished: no checkpoint was saved" in str(info.value)
    # the aborted directory holds no trained run, so the same command starts over
    run = train_run("lstm1_small", out, data=synthetic_paths, epochs=1, verbose=0,
                    overrides=dict(units=8, window=30, step=15))
    assert run.metrics["epochs"] == 1


def test_interrupt_while_loading_data_says_nothing_was_saved(tmp_path, synthetic_paths,
                                                              monkeypatch, capsys):
    import motionzoo.runs.plan as training

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(training, "make_splits", interrupted)
    rc = main(["train", "lstm1_small", "--data", *synthetic_paths, "--out", str(tmp_path / "r"),
               "--epochs", "2", "--verbose", "0", *TINY])
    err = capsys.readouterr().err
    assert rc == 130
    assert err.strip() == ("motionzoo: interrupted before training started: nothing new was saved "
                           f"in {tmp_path / 'r'}")


def test_nan_loss_stops_with_a_clear_message(tmp_path, synthetic_paths, capsys):
    rc = main(["train", "lstm1_small", "--data", *synthetic_paths, "--out", str(tmp_path / "nan"),
               "--epochs", "2", "--verbose", "0", *TINY, "learning_rate=1e30"])
    err = capsys.readouterr().err
    assert rc == 1
    assert "NaN" in err and "learning rate" in err and "Traceback" not in err
    # the message only names a checkpoint that exists
    assert not (tmp_path / "nan" / "last.keras").exists()
    assert "no epoch finished, so no checkpoint was saved" in err and "last.keras" not in err


@pytest.mark.slow
def test_generate_writes_bvh_npz_and_gif(trained_run, synthetic_paths, tmp_path):
    seed = synthetic_paths[0]
    for name in ("out.bvh", "out.npz", "out.gif"):
        assert main(["generate", str(trained_run), "--seed", seed, "--frames", "12",
                     "--out", str(tmp_path / name)]) == 0
    motion = motionzoo.read_bvh(tmp_path / "out.bvh")
    assert motion.n_frames == 30 + 12 and motion.skeleton.n_joints == 64
    data = np.load(tmp_path / "out.npz")
    assert data["positions"].shape[0] == 42


def test_evaluate_writes_table_and_figures(trained_run, tmp_path, capsys):
    out = tmp_path / "eval"
    assert main(["evaluate", str(trained_run), "--out", str(out), "--n-frames", "20",
                 "--n-seeds", "4"]) == 0
    text = capsys.readouterr().out
    assert "ground truth" in text and "IJV" in text
    # trained with --data and no --cm-per-unit: the scale is unknown, so no "cm" in the table
    assert load_run(trained_run).cm_per_unit is None
    assert " cm" not in text and "| MID_avg |" in text and " units |" in text
    for name in ("table.md", "table.csv", "table.json", "fig1_ijv_per_frame.png",
                 "fig2_ijv_per_joint.png", "fig3_ijv_vs_energy.png"):
        assert (out / name).is_file(), name


@pytest.mark.parametrize("argv, message", [
    (["train", "lstm9", "--synthetic", "--out", "{tmp}/x"], "did you mean"),
    (["train", "lstm1_small", "--data", "{tmp}/missing", "--out", "{tmp}/x"], "does not exist"),
    (["train", "lstm1_small", "--out", "{tmp}/x"], "--data"),
    (["train", "lstm1_small", "--synthetic", "--out", "{tmp}/x", "unitz=3"], "unknown override 'unitz'"),
    (["train", "lstm1_small", "--synthetic", "--out", "{tmp}/file/x"], "cannot write"),
    (["generate", "{tmp}/norun", "--seed", "{tmp}/a.bvh", "--out", "{tmp}/o.bvh"], "does not exist"),
    (["info", "lstm33"], "unknown model"),
])
def test_bad_arguments_get_one_clear_line(argv, message, tmp_path, capsys):
    (tmp_path / "file").write_text("not a directory")
    rc = main([a.replace("{tmp}", str(tmp_path)) for a in argv])
    err = capsys.readouterr().err
    assert rc != 0
    assert message in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_generate_refuses_a_seed_with_another_skeleton(trained_run, bvh_dir, tmp_path, capsys):
    rc = main(["generate", str(trained_run), "--seed", str(bvh_dir / "cmu_fairmotion" / "01_01.bvh"),
               "--frames", "5", "--out", str(tmp_path / "new" / "o.bvh")])
    err = capsys.readouterr().err
    assert rc == 1 and "different skeleton" in err
    assert not (tmp_path / "new").exists()   # the folder is made when there is something to write


def test_list_shows_every_entry_with_its_parameter_count(capsys):
    assert main(["list", "lstm?"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split()[0] for line in lines[1:]] == ["lstm1", "lstm2", "lstm3"]
    assert "20,972,192" in lines[3]


def test_help_of_every_command_has_examples(capsys):
    for command in ("list", "info", "train", "evaluate", "generate", "demo"):
        with pytest.raises(SystemExit) as exit_info:
            main([command, "--help"])
        assert exit_info.value.code == 0
        text = capsys.readouterr().out
        assert "examples:" in text
        if command == "demo":   # the models it really runs, not a stale count ("five")
            assert "3 models (lstm3_long_small, lstm3_small, zero_velocity)" in " ".join(text.split())


def _config_file(tmp_path, **fields):
    import yaml

    config = motionzoo.model_config("lstm1_small")
    config.update(fields)
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


def test_a_yaml_alias_bomb_is_refused_at_once(tmp_path, capsys):
    import time

    path = _config_file(tmp_path, description="PLACEHOLDER")
    levels = ["  - &l0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"] + [
        f"  - &l{i} [{', '.join([f'*l{i - 1}'] * 9)}]" for i in range(1, 10)]
    path.write_text(path.read_text().replace("description: PLACEHOLDER",
                                             "description:\n" + "\n".join(levels)))
    assert path.stat().st_size < 1500
    started = time.perf_counter()
    rc = main(["train", str(path), "--synthetic", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert time.perf_counter() - started < 10
    assert rc == 1 and len(err.strip().splitlines()) == 1
    assert f"{path}: not a valid config: line 5: YAML aliases (*l0) are not allowed" in err


def test_config_fields_that_must_be_strings_are_checked(tmp_path, capsys):
    path = _config_file(tmp_path, description=[1, 2])
    rc = main(["train", str(path), "--synthetic", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert rc == 1 and f"{path}: field 'description' must be a string, found list" in err


@pytest.mark.parametrize("argv, message", [
    (["train", "lstm1_small", "--synthetic", "--out", "{tmp}/x", "--cm-per-unit", "-2"],
     "argument --cm-per-unit: expected a positive number, found '-2'"),
    (["train", "lstm1_small", "--synthetic", "--out", "{tmp}/x", "--cm-per-unit", "nan"],
     "argument --cm-per-unit: expected a positive number, found 'nan'"),
    (["train", "lstm1_small", "--synthetic", "--out", "{tmp}/x", "--epochs", "-3"],
     "argument --epochs: expected a whole number >= 1, found '-3'"),
    (["train", "lstm1_small", "--synthetic", "--out", "{tmp}/x", "--seed", "{tmp}"],
     "argument --seed: expected a whole number in [0, 4294967295], found '{tmp}'"),
    (["generate", "{tmp}", "--seed", "a.bvh", "--frames", "0", "--out", "o.bvh"],
     "argument --frames: expected a whole number >= 1, found '0'"),
])
def test_bad_option_values_get_one_line_naming_option_and_value(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main([a.replace("{tmp}", str(tmp_path)) for a in argv])
    err = capsys.readouterr().err
    assert info.value.code == 2 and len(err.strip().splitlines()) == 1
    assert message.replace("{tmp}", str(tmp_path)) in err


@pytest.mark.parametrize("override, message", [
    ("window=20.5", "override window=20.5: expected a whole number >= 1, found 20.5"),
    ("window=abc", "override window='abc': expected a whole number >= 1, found 'abc'"),
    ("batch_size=0", "override batch_size=0: expected a whole number >= 1, found 0"),
])
def test_bad_override_values_are_named(override, message, tmp_path, synthetic_paths, capsys):
    rc = main(["train", "lstm1_small", "--data", *synthetic_paths, "--out", str(tmp_path / "r"),
               override])
    err = capsys.readouterr().err
    assert rc == 1 and len(err.strip().splitlines()) == 1 and message in err
    assert not (tmp_path / "r" / "config.yaml").exists()


def test_cm_per_unit_is_checked_in_python_too(tmp_path, synthetic_paths):
    from motionzoo.runs import RunError

    with pytest.raises(RunError, match=r"cm_per_unit must be a positive finite number, found nan"):
        train_run("lstm1_small", tmp_path / "r", data=synthetic_paths, cm_per_unit=float("nan"))
    with pytest.raises(RunError, match=r"epochs must be a whole number >= 1, found -3"):
        train_run("lstm1_small", tmp_path / "r", data=synthetic_paths, epochs=-3)


def test_overrides_right_after_data_paths_are_overrides(tmp_path, synthetic_paths):
    out = tmp_path / "r"
    assert main(["train", "lstm1_small", "--data", *synthetic_paths, *TINY, "--out", str(out),
                 "--epochs", "1", "--verbose", "0"]) == 0
    run = load_run(out)
    assert run.config["architecture"]["units"] == 8 and run.window == 30
    assert run.training["data"] == [str(Path(p).resolve()) for p in synthetic_paths]


def test_generate_seed_that_is_a_directory(trained_run, tmp_path, capsys):
    rc = main(["generate", str(trained_run), "--seed", str(tmp_path), "--out", str(tmp_path / "o.bvh")])
    err = capsys.readouterr().err
    assert rc == 1 and f"--seed {tmp_path}: expected a BVH file, found a directory" in err


def test_generate_without_seed_continues_a_take_the_run_held_out(trained_run, tmp_path, capsys):
    from motionzoo.runs import read_splits

    test = read_splits(trained_run)["test"]["files"][0]
    first = test["frames"][0][0]
    out = tmp_path / "o.npz"
    assert main(["generate", str(trained_run), "--frames", "4", "--start", "2", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert f"no --seed: continuing {test['file']} from frame {first + 2}" in text
    # the seed written before the generated frames is that take's frames from there
    seed_frames = load_run(trained_run).window
    got = np.load(out)["positions"][:seed_frames]
    assert np.allclose(got, motionzoo.read_bvh(test["file"]).positions()[first + 2:first + 2 + seed_frames],
                       atol=1e-3)


def test_generate_without_seed_names_the_held_out_files_that_are_gone(trained_run, tmp_path, capsys):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(trained_run, run)
    record = json.loads((run / "splits.json").read_text())
    for part in ("test", "val"):
        for entry in record[part]["files"]:
            entry["file"] = str(tmp_path / "moved" / Path(entry["file"]).name)
    (run / "splits.json").write_text(json.dumps(record))
    rc = main(["generate", str(run), "--frames", "4", "--out", str(tmp_path / "o.bvh")])
    err = capsys.readouterr().err
    assert rc == 1 and "no held-out clip to continue; tried " in err and "(no longer there)" in err
    assert "pass --seed FILE.bvh" in err and not (tmp_path / "o.bvh").exists()
    keras_file = run / "model.keras"
    rc = main(["generate", str(keras_file), "--frames", "4", "--out", str(tmp_path / "o.bvh")])
    assert rc == 1 and "--seed FILE.bvh is needed with a .keras file" in capsys.readouterr().err


@pytest.mark.slow
def test_verbose_2_into_a_file_writes_lines_not_progress_bars(tmp_path, synthetic_paths):
    """``motionzoo train ... --verbose 2 > log``: one line for the files read and one per
    epoch; no carriage returns, backspaces or ANSI colours (Keras' bars redraw with them)."""
    import os
    import subprocess
    import sys

    log = tmp_path / "log"
    # a fresh cache, so the files are parsed; the fused LSTM op off, as it would be built again
    # there (about 30 s) and this test is about the log's lines
    env = {**os.environ, "MOTIONZOO_CACHE_DIR": str(tmp_path / "cache"), "MOTIONZOO_FUSED": "0"}
    with open(log, "wb") as out:
        rc = subprocess.run([sys.executable, "-m", "motionzoo", "train", "lstm1_small", "--data",
                             *synthetic_paths, "--out", str(tmp_path / "r"), "--epochs", "2",
                             "--verbose", "2", "--quality-seeds", "0", *TINY],
                            stdout=out, stderr=subprocess.STDOUT, env=env, timeout=300).returncode
    text = log.read_text()
    assert rc == 0, text
    assert not any(c in text for c in "\r\b\x1b"), repr(text[:300])
    lines = text.splitlines()
    # parsed once (then cached), said in one line
    assert sum(ln.startswith("motionzoo: read 4 BVH file(s)") for ln in lines) == 1
    assert sum(ln.startswith("Epoch ") for ln in lines) == 2
    assert sum(" - loss: " in ln for ln in lines) == 2


def test_verbose_1_draws_no_bar_when_the_output_is_not_a_terminal(tmp_path, synthetic_paths,
                                                                  capsys, monkeypatch):
    monkeypatch.setenv("MOTIONZOO_CACHE_DIR", str(tmp_path / "cache"))
    assert main(["train", "lstm1_small", "--data", *synthetic_paths, "--out", str(tmp_path / "r"),
                 "--epochs", "1", "--verbose", "1", "--quality-seeds", "0", *TINY]) == 0
    text = capsys.readouterr().out
    assert not any(c in text for c in "\r\b\x1b") and " - loss: " in text
