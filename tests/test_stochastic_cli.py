"""The command line's --sample, --temperature and --random-state (issue 19 section 2)."""
from __future__ import annotations

import argparse

import numpy as np
import pytest

import motionzoo
from motionzoo.cli import CLIError, _sampling, main
from motionzoo.models.heads import GaussianHead


def test_cli_sampling_flags():
    args = argparse.Namespace(sample=True, temperature=0.7, random_state=3)
    assert _sampling(args) == {"sample": True, "temperature": 0.7, "random_state": 3}
    assert _sampling(argparse.Namespace(sample=False, temperature=None, random_state=None)) == {
        "sample": False, "temperature": None, "random_state": None}   # None: the model's own
    with pytest.raises(CLIError, match="add --sample"):
        _sampling(argparse.Namespace(sample=False, temperature=0.5, random_state=None))


def test_train_and_generate_on_the_command_line(tmp_path, synthetic_paths, capsys):
    run = tmp_path / "gauss"
    assert main(["train", "lstm1_small", "--data", *synthetic_paths, "--out", str(run), "--epochs", "1",
                 "--verbose", "0", "units=8", "window=30", "step=15", "output_head=gaussian"]) == 0
    assert isinstance(motionzoo.load(run).output_distribution, GaussianHead)
    seed = synthetic_paths[0]

    def positions(name, *flags):
        out = tmp_path / name
        assert main(["generate", str(run), "--seed", seed, "--frames", "8", "--no-seed",
                     "--out", str(out), *flags]) == 0
        return np.load(out)["positions"]

    a = positions("a.npz", "--sample", "--random-state", "0")
    b = positions("b.npz", "--sample", "--random-state", "0", "--temperature", "1.0")
    c = positions("c.npz", "--sample", "--random-state", "1")
    mean = positions("mean.npz")
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0 and np.abs(a - mean).max() > 0
    capsys.readouterr()
    assert main(["generate", str(run), "--seed", seed, "--frames", "8", "--out",
                 str(tmp_path / "d.npz"), "--sample", "--temperature", "0"]) != 0
    assert "temperature must be a finite number > 0" in capsys.readouterr().err
