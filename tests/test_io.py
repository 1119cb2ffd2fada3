"""Atomic writes: complete files with normal permissions, nothing left behind on failure."""
from __future__ import annotations

import os
import stat

import pytest

from motionzoo._io import atomic_open, atomic_path


def test_atomic_open_writes_a_file_with_umask_permissions(tmp_path):
    target = tmp_path / "table.md"
    with atomic_open(target, "w") as handle:
        handle.write("| a |")
    assert target.read_text() == "| a |"
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask
    assert os.listdir(tmp_path) == ["table.md"]


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "model.keras"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(target, suffix=".keras") as tmp:
            assert tmp.suffix == ".keras" and tmp.parent == tmp_path
            tmp.write_text("half")
            raise RuntimeError("disk full")
    assert target.read_text() == "old"
    assert os.listdir(tmp_path) == ["model.keras"]


@pytest.mark.slow
def test_every_file_of_a_run_its_evaluation_and_figures_goes_through_a_temporary(tmp_path,
                                                                                monkeypatch):
    """config.yaml, history.csv, the models, tables, PNGs and GIFs: nothing is opened for
    writing under its final name (a crash there would leave a torn file)."""
    import builtins
    import io
    from pathlib import Path

    import motionzoo
    from motionzoo import plots
    from motionzoo.evaluation import evaluate_models
    from motionzoo.runs import run_splits, train_run

    written = []
    real_open = io.open

    def recording_open(file, mode="r", *args, **kwargs):
        if isinstance(file, (str, os.PathLike)) and any(c in mode for c in "wax+"):
            written.append(Path(file))
        return real_open(file, mode, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", recording_open)
    monkeypatch.setattr(io, "open", recording_open)
    monkeypatch.setenv("MOTIONZOO_CACHE_DIR", str(tmp_path / "cache"))
    paths = motionzoo.datasets.make_synthetic(tmp_path / "data", n_files=3, n_frames=240, seed=0)
    run = train_run("lstm1_small", tmp_path / "run", data=[str(p) for p in paths], epochs=2,
                    overrides={"units": 4, "window": 20, "step": 20}, quality_seeds=0, verbose=0)
    train_run("lstm1_small", tmp_path / "run", resume=True, epochs=3, quality_seeds=0, verbose=0)
    _, _, test = run_splits(run)
    report = evaluate_models({"lstm1": run.model}, test, n_frames=4, n_seeds=2, verbose=0)
    report.save(tmp_path / "eval")
    figures = plots.save_figures(report, tmp_path / "eval")
    seed, _ = test.seeds(1, 4)
    plots.animate_skeleton(seed[0], test.parents, tmp_path / "eval" / "walk.gif", fps=30)

    final = {p.name for p in (tmp_path / "run").iterdir()} | {p.name for p in (tmp_path / "eval").iterdir()}
    assert {"config.yaml", "history.csv", "model.keras", "last.keras", "state.json",
            "table.md", "walk.gif"} <= final and all(p.is_file() for p in figures.values())
    assert len((tmp_path / "run" / "history.csv").read_text().splitlines()) == 1 + 3
    ours = [p for p in written if tmp_path in p.parents]
    assert ours   # the recording saw the writes
    direct = [str(p.relative_to(tmp_path)) for p in ours
              if not p.name.startswith(".")]   # atomic_path's temporaries are ".<name>.*"
    assert direct == []
