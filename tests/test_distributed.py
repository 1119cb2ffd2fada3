"""Data-parallel training on Keras' torch distribution: sharding, equivalence, the launcher.

The multi-process tests start real processes (gloo on CPU, 2 processes, loopback ports) with
torch's launcher, as ``torchrun`` and ``motionzoo train --devices N`` do.
"""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import keras
import numpy as np
import pytest

import motionzoo
from motionzoo import distributed
from motionzoo.cli import main
from motionzoo.data import MotionSequence
from motionzoo.runs import RunError, load_run

REPO = Path(__file__).resolve().parents[1]
TINY = ["units=8", "window=30", "step=15"]
QUALITY = ["--quality-frames", "10", "--quality-seeds", "2"]


def _env() -> dict:
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", MOTIONZOO_DIST_TIMEOUT="120")
    for name in ("RANK", "WORLD_SIZE", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT"):
        env.pop(name, None)
    return env


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _motionzoo(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "motionzoo", *args], cwd=REPO, env=_env(),
                          capture_output=True, text=True, timeout=timeout)


def _walk(n_frames: int, features: int = 9, seed: int = 7) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.standard_normal((n_frames, features)).astype(np.float32) * 0.1, axis=0)


# ------------------------------------------------------------------ sharding (one process)
@pytest.mark.parametrize("count", [2, 3, 4])
def test_shards_read_every_window_once_in_the_global_batch_order(count):
    # 73 windows, batch 12: 6 full batches and one of 1 (fewer windows than shards for 2+)
    ds = MotionSequence([_walk(5 * 72 + 11)], window=10, step=5, batch_size=12, seed=3)
    assert ds.n_windows == 73
    parts = [ds.sharded(i, count) for i in range(count)]
    assert all(len(p) == len(ds) for p in parts)   # equal step counts: no process waits alone
    for _ in range(2):                              # two epochs: the reshuffle agrees too
        for b in range(len(ds)):
            X, y = ds[b]
            got = [p[b] for p in parts]
            rows = {x.shape[0] for x, _, _ in got}
            assert len(rows) == 1                   # the same local batch on every process
            real = np.concatenate([x[w > 0] for x, _, w in got])
            np.testing.assert_array_equal(real, X)  # every window once, in the same order
            np.testing.assert_array_equal(np.concatenate([t[w > 0] for _, t, w in got]), y)
            # weights: the averaged per-process weighted means are the mean over the batch
            r = X.shape[0]
            for _, _, w in got:
                assert set(np.unique(w)) <= {0.0, np.float32(count * w.shape[0] / r)}
        ds.on_epoch_end()
        for p in parts:
            p.on_epoch_end()


def test_full_batches_have_unit_weights_and_the_local_batch_size():
    ds = MotionSequence([_walk(5 * 63 + 11)], window=10, step=5, batch_size=32, seed=0)
    part = ds.sharded(1, 2)
    X, y, w = part[0]
    assert part.local_batch_size == 16 and X.shape[0] == 16 and w.tolist() == [1.0] * 16
    assert "shard 1 of 2" in repr(part)


def test_a_batch_that_does_not_divide_is_refused_with_the_numbers():
    ds = MotionSequence([_walk(200)], window=10, step=5, batch_size=30, seed=0)
    with pytest.raises(ValueError, match="batch_size 30 is not divisible by 4 processes"):
        ds.sharded(0, 4)
    with pytest.raises(ValueError, match="0 <= index < count"):
        ds.sharded(2, 2)


def test_keras_weighted_loss_of_the_shards_averages_to_the_global_mean():
    # DDP averages the processes' gradients, so the mean of their (weighted) losses must be the
    # global batch's MSE; the weights make it so for a last batch of 9 split 5 + 4 (+1 padding)
    ds = MotionSequence([_walk(5 * 8 + 11)], window=10, step=5, batch_size=32, seed=1)
    assert ds.n_windows == 9 and len(ds) == 1
    rng = np.random.default_rng(0)
    X, y = ds[0]
    pred = y + rng.standard_normal(y.shape).astype(np.float32)
    by_window = {X[i].tobytes(): pred[i] for i in range(9)}
    mse = keras.losses.MeanSquaredError()
    whole = float(mse(y, pred))
    local = []
    for i in range(2):
        Xs, ys, w = ds.sharded(i, 2)[0]
        ps = np.stack([by_window[x.tobytes()] for x in Xs])
        local.append(float(mse(ys, ps, sample_weight=w)))
    assert np.mean(local) == pytest.approx(whole, rel=1e-6)


def test_one_process_world_and_no_op_helpers(monkeypatch):
    for name in ("RANK", "WORLD_SIZE", "LOCAL_RANK"):
        monkeypatch.delenv(name, raising=False)
    assert distributed.world() == distributed.World(0, 1, 0)
    assert distributed.setup() == distributed.World(0, 1, 0)
    assert keras.distribution.distribution() is None
    assert distributed.broadcast_object({"a": 1}) == {"a": 1} and distributed.any_true(True)
    monkeypatch.setenv("WORLD_SIZE", "2")
    monkeypatch.setenv("RANK", "2")
    with pytest.raises(distributed.DistributedError, match="0 <= RANK < WORLD_SIZE"):
        distributed.world()


def test_a_global_batch_the_processes_cannot_share_is_refused_before_any_write(monkeypatch,
                                                                               tmp_path):
    from motionzoo.runs import plan as training

    monkeypatch.setenv("WORLD_SIZE", "3")   # world() reads it; nothing is initialised
    monkeypatch.setenv("RANK", "0")
    plan = training._Plan(dict(motionzoo.models.get_config("lstm1_small"), name="x"),
                          {"seed": 0}, [_walk(400)], 1, 1)
    plan.config["data"] = dict(plan.config["data"], window=30, step=15, batch_size=32)
    with pytest.raises(RunError, match="batch_size 32 is not divisible by the 3 processes.*"
                                       "batch_size=33"):
        training._plan_splits(plan)


def test_devices_under_torchrun_is_a_usage_error(monkeypatch, capsys):
    monkeypatch.setenv("WORLD_SIZE", "2")
    assert main(["train", "lstm1_small", "--synthetic", "--out", "x", "--devices", "2"]) == 2
    assert "--devices starts its own processes" in capsys.readouterr().err


def test_devices_beyond_the_machine_are_refused_without_starting_processes(monkeypatch, capsys):
    # issue 21 #2: --devices 99 on 2 cores started 99 workers
    started = []
    monkeypatch.setattr(distributed, "available_devices", lambda: (2, "CPU cores"))
    monkeypatch.setattr(distributed, "launch", lambda args, n: started.append((list(args), n)) or 0)
    argv = ["train", "lstm1_small", "--synthetic", "--out", "x", "--devices", "99"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert started == [] and len(err) == 1
    assert "--devices 99: this machine has 2 CPU cores, one per process; pass --devices 2 or " \
           "less (or --oversubscribe" in err[0]
    assert main(["train", "lstm1_small", "--synthetic", "--out", "x", "--devices", "2"]) == 0
    assert started == [(["train", "lstm1_small", "--synthetic", "--out", "x"], 2)]
    # --oversubscribe: a warning, then the processes
    assert main([*argv, "--oversubscribe"]) == 0
    assert started[-1] == (["train", "lstm1_small", "--synthetic", "--out", "x"], 99)
    assert "warning: --devices 99 with --oversubscribe: 99 processes share 2 CPU cores" in \
        capsys.readouterr().err


def test_available_devices_are_the_cores_this_process_may_use_or_the_gpus(monkeypatch):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 3, 5})
    assert distributed.available_devices() == (3, "CPU cores")
    with pytest.raises(distributed.DistributedError, match="this machine has 3 CPU cores"):
        distributed.check_devices(4)
    assert distributed.check_devices(3) is None
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    monkeypatch.setattr(distributed, "_keras_device", lambda: "cuda:0")
    assert distributed.available_devices() == (1, "GPU")
    with pytest.raises(distributed.DistributedError, match="this machine has 1 GPU, one per"):
        distributed.check_devices(2)


def test_each_process_says_it_is_up_before_it_waits_for_the_others(monkeypatch, capsys):
    import torch.distributed as dist

    for name, value in (("WORLD_SIZE", "3"), ("RANK", "2"), ("LOCAL_RANK", "2"),
                        ("MASTER_ADDR", "127.0.0.1"), ("MASTER_PORT", "1")):
        monkeypatch.setenv(name, value)

    def refuse(**kwargs):
        raise RuntimeError("no group in this test")

    monkeypatch.setattr(dist, "init_process_group", refuse)
    with pytest.raises(distributed.DistributedError, match="rank 2 of 3 could not join"):
        distributed.setup()
    err = capsys.readouterr().err.strip().splitlines()
    device = distributed._keras_device()
    assert err == [f"motionzoo: process 2 of 3 is up (pid {os.getpid()}, {device}); joining the "
                   f"process group"]


# ------------------------------------------------------------------ real processes
@pytest.mark.slow
def test_two_processes_reach_the_weights_of_one_with_the_whole_batch(tmp_path):
    """(a) 2 processes x batch 16 == 1 process x batch 32, over 6 steps (2 epochs of 3).

    Tolerance: the processes compute the same sums in another grouping (16 + 16 rows, then
    gloo's average) than one process (32 rows), so gradients agree to float32 rounding
    (~1e-7 relative); RMSprop (lr 1e-3) turns that into weight differences far below
    1e-6 after 6 steps, while one step moves the weights by ~3e-3 (lr * sqrt(1 / (1 - rho))):
    a missed or doubled window, a wrong weight of the padded last batch or an un-averaged
    gradient would show at that scale. Measured: max difference 3e-8.
    """
    worker = str(REPO / "tests" / "_ddp_worker.py")
    one = subprocess.run([sys.executable, worker, str(tmp_path / "one.npz")], env=_env(),
                         capture_output=True, text=True, timeout=300)
    assert one.returncode == 0, one.stderr[-2000:]
    def run_two():
        return subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nnodes", "1",
                               "--nproc-per-node", "2", "--master-addr", "127.0.0.1",
                               "--master-port", str(_free_port()), worker, str(tmp_path / "two.npz")],
                              env=_env(), capture_output=True, text=True, timeout=300)

    two = run_two()
    if two.returncode != 0 and "terminate called without an active exception" in two.stderr:
        # a rank aborting in C++ (std::terminate, no Python error) in 3 of about 75 launches on
        # a 2-core machine (2026-12-24, once in CI), cause not pinned (not reproduced with
        # torchrun alone in 55); a second launch tells it from a failure of the training
        # itself, which fails both
        two = run_two()
    # the ranks' own output comes first, torchrun's summary of the failed rank last
    assert two.returncode == 0, two.stderr[:4000] + "\n...\n" + two.stderr[-1500:]
    a, b = np.load(tmp_path / "one.npz"), np.load(tmp_path / "two.npz")
    assert int(a["iterations"]) == int(b["iterations"]) == 6
    moved = 0.0
    for name in a.files:
        if name != "iterations":
            np.testing.assert_allclose(b[name], a[name], rtol=0, atol=1e-6, err_msg=name)
            moved = max(moved, float(np.abs(a[name]).max()))
    assert moved > 1e-3


@pytest.fixture(scope="module")
def ddp_run(tmp_path_factory):
    base = tmp_path_factory.mktemp("ddp")
    out = base / "run"
    done = _motionzoo("train", "lstm3_small", "--synthetic", "--out", str(out), "--epochs", "1",
                      "--devices", "2", "--verbose", "0", *QUALITY, *TINY)
    if done.returncode != 0 and "terminate called without an active exception" in done.stderr:
        # the rare rank abort of the test above (once more in CI on 2026-12-24, 0 of 10 launches
        # of this command alone): a second launch, into a fresh directory, tells it from a failure
        out = base / "run_again"
        done = _motionzoo("train", "lstm3_small", "--synthetic", "--out", str(out), "--epochs", "1",
                          "--devices", "2", "--verbose", "0", *QUALITY, *TINY)
    assert done.returncode == 0, done.stderr[-3000:]
    return out, done


@pytest.mark.slow
def test_two_process_run_directory_is_complete_and_written_once(ddp_run):
    """(b) part 1: the run directory of `motionzoo train --devices 2`."""
    out, done = ddp_run
    assert done.stdout.count("trained lstm3_small for 1 epochs") == 1   # rank 0 reports
    for name in ("config.yaml", "model.keras", "last.keras", "normalizer.json", "skeleton.bvh",
                 "history.csv", "state.json", "metrics.json"):
        assert (out / name).is_file(), name
    assert not (out / ".lock").exists()
    rows = (out / "history.csv").read_text().strip().splitlines()
    assert len(rows) == 2 and "val_ijv" in rows[0]
    run = load_run(out)
    train_windows = run.training["windows"]["train"]
    steps = -(-train_windows // 32)            # global batches of the config's batch_size
    assert json.loads((out / "state.json").read_text())["iterations"] == steps


@pytest.mark.slow
def test_two_process_run_evaluates_generates_and_resumes(ddp_run, tmp_path):
    """(b) part 2: evaluate, generate and --resume (again on 2 processes) accept it."""
    out, _ = ddp_run
    seed = sorted((out / "synthetic_data").glob("*.bvh"))[0]
    assert main(["evaluate", str(out), "--out", str(tmp_path / "eval"), "--n-frames", "10",
                 "--n-seeds", "2"]) == 0
    assert (tmp_path / "eval" / "table.md").is_file()
    assert main(["generate", str(out), "--seed", str(seed), "--frames", "5",
                 "--out", str(tmp_path / "g.npz")]) == 0
    assert np.load(tmp_path / "g.npz")["positions"].shape[0] == 30 + 5
    before = json.loads((out / "state.json").read_text())["iterations"]
    done = _motionzoo("train", "lstm3_small", "--out", str(out), "--resume", "--epochs", "2",
                      "--devices", "2", "--verbose", "0", *QUALITY)
    assert done.returncode == 0, done.stderr[-3000:]
    state = json.loads((out / "state.json").read_text())
    assert state["epochs_done"] == 2 and state["iterations"] == 2 * before
    assert len((out / "history.csv").read_text().strip().splitlines()) == 3


def _children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry.name))
    return found


def _rank_of(pid: int) -> int | None:
    try:
        env = (Path("/proc") / str(pid) / "environ").read_bytes().split(b"\0")
    except OSError:
        return None
    for item in env:
        if item.startswith(b"RANK="):
            return int(item[5:])
    return None


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds the worker processes in /proc")
def test_a_killed_process_ends_the_run_with_a_clear_error(tmp_path):
    """(c) kill -9 rank 1 mid-training: the launcher stops rank 0 and says which process died,
    within a bounded time (no hang), and the run directory stays resumable."""
    out = tmp_path / "run"
    launcher = subprocess.Popen(
        [sys.executable, "-m", "motionzoo", "train", "lstm3_small", "--synthetic", "--out",
         str(out), "--epochs", "200", "--patience", "200", "--devices", "2", "--verbose", "0",
         *QUALITY, *TINY], cwd=REPO, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True)
    try:
        deadline = time.monotonic() + 240
        while not (out / "state.json").exists():   # an epoch finished: training is under way
            assert launcher.poll() is None, launcher.communicate()[1][-3000:]
            assert time.monotonic() < deadline, "training did not start"
            time.sleep(0.5)
        victims = [p for p in _children(launcher.pid) if _rank_of(p) == 1]
        assert len(victims) == 1
        killed = time.monotonic()
        os.kill(victims[0], signal.SIGKILL)
        _, err = launcher.communicate(timeout=90)
        elapsed = time.monotonic() - killed
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.communicate()
    assert launcher.returncode == 1
    assert f"process 1 of 2 (pid {victims[0]}) was killed by SIGKILL" in err
    assert "the other processes were stopped" in err
    assert elapsed < 60
    state = json.loads((out / "state.json").read_text())
    assert state["epochs_done"] >= 1 and (out / "last.keras").is_file()


@pytest.mark.slow
def test_torchrun_across_two_nodes_writes_only_rank_0s_run_directory(tmp_path):
    """`torchrun --nnodes 2 -m motionzoo train` (two "machines" on loopback, each with its own
    --out, as without a shared filesystem): rank 0's directory holds the run; the other node's
    holds only the synthetic takes it regenerated (fingerprint-checked against rank 0's)."""
    port = str(_free_port())
    args = ["lstm3_small", "--synthetic", "--epochs", "1", "--verbose", "0", *QUALITY, *TINY]
    nodes = [subprocess.Popen([sys.executable, "-m", "torch.distributed.run", "--nnodes", "2",
                               "--nproc-per-node", "1", "--node-rank", str(rank),
                               "--master-addr", "127.0.0.1", "--master-port", port, "-m",
                               "motionzoo", "train", *args, "--out", str(tmp_path / f"node{rank}")],
                              cwd=REPO, env=_env(), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for rank in (0, 1)]
    try:
        outputs = [node.communicate(timeout=300) for node in nodes]
    finally:
        for node in nodes:
            if node.poll() is None:
                node.kill()
                node.communicate()
    assert [n.returncode for n in nodes] == [0, 0], outputs[0][1][-2000:] + outputs[1][1][-2000:]
    assert "trained lstm3_small for 1 epochs" in outputs[0][0] and "trained" not in outputs[1][0]
    assert (tmp_path / "node0" / "model.keras").is_file()
    assert sorted(p.name for p in (tmp_path / "node1").iterdir()) == ["synthetic_data"]
