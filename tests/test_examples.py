"""Every example script runs on tiny settings, and the demo runs end to end."""
from __future__ import annotations

import runpy
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import motionzoo
from motionzoo.demo import DEMO_MODELS, run_demo
from motionzoo.runs import train_run

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def example_main(name: str):
    return runpy.run_path(str(EXAMPLES / name), run_name="example")["main"]


@pytest.mark.parametrize("name", ["train_lstm3.py", "reproduce_table1.py", "generate_gif.py",
                                  "custom_model.py"])
def test_every_example_has_help(name, capsys):
    with pytest.raises(SystemExit) as exit_info:
        example_main(name)(["--help"])
    assert exit_info.value.code == 0
    assert "usage:" in capsys.readouterr().out


def test_train_lstm3_example(tmp_path, capsys):
    rc = example_main("train_lstm3.py")(["--synthetic", "--model", "lstm3_small", "--units", "8",
                                         "--window", "30", "--epochs", "1", "--n-files", "3",
                                         "--n-frames", "300", "--quality-frames", "10",
                                         "--out", str(tmp_path / "run")])
    assert rc == 0
    assert (tmp_path / "run" / "model.keras").is_file()
    assert "val_ijv" in (tmp_path / "run" / "history.csv").read_text().splitlines()[0]
    assert "test MSE" in capsys.readouterr().out


@pytest.mark.slow
def test_reproduce_table1_example(tmp_path, capsys):
    rc = example_main("reproduce_table1.py")(["--size", "tiny", "--minutes", "0.05", "--n-frames", "20",
                                              "--n-seeds", "4", "--out", str(tmp_path)])
    assert rc == 0
    table = (tmp_path / "table.md").read_text()
    for column in ("LSTM1", "LSTM2", "LSTM3", "ground truth"):
        assert column in table
    assert (tmp_path / "fig3_ijv_vs_energy.png").is_file()


@pytest.mark.slow
def test_generate_gif_example(tmp_path):
    paths = motionzoo.datasets.make_synthetic(tmp_path / "data", n_files=3, n_frames=300)
    train_run("lstm1_small", tmp_path / "run", data=[str(p) for p in paths], epochs=1, verbose=0,
              overrides={"units": 8, "window": 30, "step": 15})
    rc = example_main("generate_gif.py")([str(tmp_path / "run"), "--seed", str(paths[0]), "--frames", "10",
                                          "--out", str(tmp_path / "g.gif"), "--bvh", str(tmp_path / "g.bvh")])
    assert rc == 0
    assert Image.open(tmp_path / "g.gif").n_frames > 1
    assert motionzoo.read_bvh(tmp_path / "g.bvh").n_frames == 40


def test_custom_model_example(capsys):
    assert example_main("custom_model.py")(["--epochs", "1", "--units", "8"]) == 0
    out = capsys.readouterr().out
    assert "lstm_wide_shallow" in out and "mean IJV" in out
    assert "lstm_wide_shallow" in motionzoo.list_models()


@pytest.mark.slow
def test_demo_runs_end_to_end_on_tiny_settings(tmp_path):
    tiny = [(name, entry, {**overrides, "window": 30, "step": 15,
                           **({} if entry == "zero_velocity" else {"units": 8})})
            for name, entry, overrides in DEMO_MODELS]
    written = run_demo(tmp_path, minutes=0.1, n_files=4, n_frames=960, eval_frames=20, eval_seeds=4,
                       models=tiny, verbose=0)   # a 50-frame GIF
    table = written["table"].read_text()
    for name, _, _ in DEMO_MODELS:
        assert name in table
    for key in ("csv", "fig1", "fig2", "fig3", "gif", "bvh", "preset_gif", "strip"):
        assert written[key].is_file(), key
    if "lstm3_long_small_cond" in motionzoo.presets.list_presets():   # one label schedule
        assert written["schedule_gif"].is_file() and written["schedule_strip"].is_file()
    # the preset continues its shipped seed clip next to the demo's own training
    from PIL import Image

    with Image.open(written["preset_gif"]) as gif:
        assert gif.n_frames >= 30
    with Image.open(written["strip"]) as strip:
        assert strip.size[0] > strip.size[1] > 100   # two rows of poses
    motion = motionzoo.read_bvh(written["bvh"])
    assert motion.skeleton.n_joints == 64 and motion.n_frames == 30 + 20   # window + generated
    assert np.isfinite(motion.positions()).all()
