"""Data-parallel training on Keras' torch distribution (DistributedDataParallel).

Keras 3 runs ``fit`` through ``torch.nn.parallel.DistributedDataParallel`` when a torch process
group is initialised and ``keras.distribution.DataParallel`` is set (see
``keras/src/backend/torch/trainer.py``): it wraps the model once, the backward pass all-reduces
(averages) every trainable weight's gradient, and the compiled metrics (the loss tracker too)
are summed over the processes at every step. This module adds what motionzoo needs around it:

- :func:`setup` initialises the process group from the launcher's environment (``RANK``,
  ``WORLD_SIZE``, ``LOCAL_RANK``, ``MASTER_ADDR``, ``MASTER_PORT``, as ``torchrun`` sets them)
  with a timeout (``MOTIONZOO_DIST_TIMEOUT`` seconds, default 600), so a lost peer ends the run
  with an error instead of a hang; gloo on CPU, NCCL on CUDA, as Keras chooses. It sets
  ``DataParallel(auto_shard_dataset=False)``: Keras' own PyDataset sharding deals out whole
  batches round-robin, which gives the processes unequal step counts (a hang) and a global
  batch of N x batch_size. motionzoo shards instead *inside* every global batch
  (:meth:`motionzoo.data.MotionSequence.shard`), so N processes take the same optimizer steps
  on the same windows as one process would.
- :class:`SyncLogs` and :class:`SyncStop`: callbacks that keep the processes' decisions equal
  (epoch logs from rank 0, ``stop_training`` if any process stops).
- :func:`launch`: ``motionzoo train ... --devices N`` starts N local processes through torch's
  elastic launcher (what ``torchrun`` runs), which stops the others when one fails.

Example:
    Two processes on this machine, or 2 machines x 4 processes with torchrun::

        motionzoo train lstm3_small --synthetic --out runs/ddp --devices 2
        torchrun --nnodes 2 --nproc-per-node 4 --node-rank 0 --master-addr 10.0.0.1 \\
            --master-port 29500 -m motionzoo train lstm3 --data mocap/ --out /shared/runs/lstm3

    In Python::

        >>> from motionzoo import distributed
        >>> distributed.world()             # outside a launcher: one process
        World(rank=0, size=1, local_rank=0)
"""
from __future__ import annotations

import contextlib
import os
import socket
import sys
import uuid
from dataclasses import dataclass
from datetime import timedelta
from typing import Any, Iterator, Sequence

import keras

__all__ = ["World", "DistributedError", "PeerStopped", "peer_errors", "world", "is_distributed",
           "is_main", "setup", "teardown",
           "broadcast_object", "any_true", "barrier", "SyncLogs", "SyncStop", "launch",
           "available_devices", "check_devices", "TIMEOUT_ENV", "DEFAULT_TIMEOUT_S"]

TIMEOUT_ENV = "MOTIONZOO_DIST_TIMEOUT"
#: set by :func:`launch` for its processes: how many ``--devices`` started them
DEVICES_ENV = "MOTIONZOO_DEVICES"
DEFAULT_TIMEOUT_S = 600.0


class DistributedError(RuntimeError):
    """A data-parallel run cannot start or lost one of its processes; the message says which."""


class PeerStopped(DistributedError):
    """Another process (rank 0) stopped the run and reported why itself."""


@dataclass(frozen=True)
class World:
    """This process's place in the run: ``rank`` of ``size`` processes, ``local_rank`` on its
    machine."""

    rank: int
    size: int
    local_rank: int


def _env_int(name: str, default: int) -> int:
    value = os.environ.get(name)
    if value is None or value == "":
        return default
    try:
        return int(value)
    except ValueError:
        raise DistributedError(f"environment variable {name}: expected a whole number, found "
                               f"{value!r}") from None


def world() -> World:
    """Rank, world size and local rank: from the process group once it is initialised, else from
    the launcher's environment (``RANK``, ``WORLD_SIZE``, ``LOCAL_RANK``; one process without)."""
    import torch.distributed as dist

    if dist.is_available() and dist.is_initialized():
        return World(dist.get_rank(), dist.get_world_size(), _env_int("LOCAL_RANK", 0))
    size = _env_int("WORLD_SIZE", 1)
    rank = _env_int("RANK", 0)
    if size < 1 or not 0 <= rank < size:
        raise DistributedError(f"RANK={rank} and WORLD_SIZE={size}: expected 0 <= RANK < "
                               f"WORLD_SIZE")
    return World(rank, size, _env_int("LOCAL_RANK", 0))


def is_distributed() -> bool:
    """True when this process is one of several (a launcher set ``WORLD_SIZE`` > 1)."""
    return world().size > 1


def is_main() -> bool:
    """True on rank 0, the process that writes files and prints progress."""
    return world().rank == 0


def _timeout() -> timedelta:
    text = os.environ.get(TIMEOUT_ENV)
    if text is None:
        return timedelta(seconds=DEFAULT_TIMEOUT_S)
    try:
        seconds = float(text)
    except ValueError:
        seconds = float("nan")
    if not seconds > 0:
        raise DistributedError(f"{TIMEOUT_ENV}={text!r}: expected a positive number of seconds")
    return timedelta(seconds=seconds)


def setup() -> World:
    """Join the run's process group and set Keras' ``DataParallel`` distribution.

    Does nothing (and returns a one-process :class:`World`) outside a launcher. Idempotent.
    The collectives time out after ``MOTIONZOO_DIST_TIMEOUT`` seconds (default 600): a peer
    that is lost without closing its connection then fails the run instead of hanging it.

    Returns:
        This process's :class:`World`.

    Raises:
        DistributedError: the launcher's environment is incomplete or the group cannot form.

    Example:
        >>> setup()   # one process here; under torchrun e.g. World(rank=1, size=2, local_rank=1)
        World(rank=0, size=1, local_rank=0)
    """
    import torch
    import torch.distributed as dist

    here = world()
    if here.size == 1:
        return here
    if not dist.is_initialized():
        missing = [n for n in ("MASTER_ADDR", "MASTER_PORT") if not os.environ.get(n)]
        if missing:
            raise DistributedError(f"WORLD_SIZE={here.size} but {' and '.join(missing)} "
                                   f"{'is' if len(missing) == 1 else 'are'} not set; start the "
                                   f"processes with torchrun or motionzoo train --devices N")
        device = _keras_device()
        if device.startswith("cuda"):
            torch.cuda.set_device(here.local_rank)   # as Keras' own initialize() does
            backend = "nccl"
        else:
            backend = "gloo"
        # one line per process as it comes up (importing torch and Keras takes a while each;
        # the group forms only once every process is here)
        print(f"motionzoo: process {here.rank} of {here.size} is up (pid {os.getpid()}, "
              f"{device}); joining the process group", file=sys.stderr, flush=True)
        try:
            dist.init_process_group(backend=backend, rank=here.rank, world_size=here.size,
                                    timeout=_timeout())
        except Exception as error:  # noqa: BLE001 - torch raises several kinds
            raise DistributedError(
                f"rank {here.rank} of {here.size} could not join the process group at "
                f"{os.environ['MASTER_ADDR']}:{os.environ['MASTER_PORT']} ({backend}): "
                f"{' '.join(str(error).split())[:300]}") from None
    current = keras.distribution.distribution()
    if not isinstance(current, keras.distribution.DataParallel):
        keras.distribution.set_distribution(keras.distribution.DataParallel(auto_shard_dataset=False))
    return world()


def _keras_device() -> str:
    """The device Keras puts tensors on ("cpu", "cuda", ...)."""
    try:
        from keras.src.backend.torch.ops.core import get_device
    except ImportError:  # pragma: no cover - other Keras layouts
        from keras.src.backend.torch.core import get_device
    return str(get_device())


def teardown() -> None:
    """Leave the process group (if any) and clear Keras' distribution."""
    import torch.distributed as dist

    if keras.distribution.distribution() is not None:
        keras.distribution.set_distribution(None)
    if dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()


def _active() -> bool:
    import torch.distributed as dist

    return dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1


def broadcast_object(obj: Any = None, src: int = 0) -> Any:
    """``obj`` of rank ``src`` on every process (picklable objects; one process: ``obj``)."""
    import torch.distributed as dist

    if not _active():
        return obj
    box = [obj]
    dist.broadcast_object_list(box, src=src)
    return box[0]


def any_true(flag: bool) -> bool:
    """True on every process when ``flag`` is true on any of them."""
    import torch
    import torch.distributed as dist

    if not _active():
        return bool(flag)
    value = torch.tensor([1 if flag else 0], dtype=torch.int32)
    if dist.get_backend() == "nccl":
        value = value.cuda()
    dist.all_reduce(value, op=dist.ReduceOp.MAX)
    return bool(value.item())


def barrier() -> None:
    """Wait until every process gets here (no-op for one process)."""
    import torch.distributed as dist

    if _active():
        dist.barrier()


def _is_peer_error(error: BaseException) -> bool:
    """A failed collective: a peer closed its connection, crashed or timed out."""
    import torch.distributed as dist

    if isinstance(error, getattr(dist, "DistError", ())):
        return True
    if not isinstance(error, RuntimeError):
        return False
    text = str(error).lower()
    return any(word in text for word in ("gloo", "nccl", "connection", "peer", "timed out",
                                         "timeout", "broken pipe", "socket"))


@contextlib.contextmanager
def peer_errors(holds: str) -> Iterator[None]:
    """Turn a failed collective inside the block into a :class:`DistributedError` that says
    which process saw it, that another process of the run stopped or was lost, and ``holds``
    (what the run directory keeps). Other errors pass unchanged; no-op for one process."""
    try:
        yield
    except RuntimeError as error:
        if not _active() or not _is_peer_error(error):
            raise
        here = world()
        detail = " ".join(str(error).split())[:300]
        raise DistributedError(f"process {here.rank} of {here.size}: another process of the run "
                               f"stopped or was lost ({detail}); {holds}") from None


class SyncLogs(keras.callbacks.Callback):
    """Gives every process rank 0's epoch logs, so EarlyStopping and checkpoints decide alike.

    Put it after the callbacks that fill the logs (``MotionQuality``, which runs on rank 0 only)
    and before those that read them. Values Keras already reduced (``loss``, ``val_loss``) are
    the same on every rank; this makes the rest (``val_ijv``, ...) the same too.
    """

    def on_epoch_end(self, epoch: int, logs: dict | None = None) -> None:
        if logs is None or not _active():
            return
        shared = broadcast_object({k: float(v) for k, v in logs.items()} if is_main() else None)
        logs.clear()
        logs.update(shared)


class SyncStop(keras.callbacks.Callback):
    """Stops every process when any sets ``model.stop_training`` (time budget, NaN loss, ...).

    One tiny all-reduce per batch and per epoch; put it last, after every callback that may
    stop training, so all processes leave the epoch loop at the same step (a process that
    stopped alone would leave the others waiting in the next gradient all-reduce).
    """

    def _sync(self) -> None:
        if _active():
            self.model.stop_training = any_true(bool(self.model.stop_training))

    def on_train_batch_end(self, batch: int, logs: dict | None = None) -> None:
        self._sync()

    def on_epoch_end(self, epoch: int, logs: dict | None = None) -> None:
        self._sync()


# ------------------------------------------------------------------ the local launcher
def available_devices() -> tuple[int, str]:
    """How many devices this machine can give data-parallel processes, and what they are.

    GPUs where Keras computes on CUDA (``torch.cuda.device_count()``), otherwise the CPU cores
    this process may run on (``os.sched_getaffinity``, so a container's or ``taskset``'s limit
    counts; ``os.cpu_count()`` where that does not exist).

    Returns:
        ``(count, "GPU(s)" or "CPU core(s)")``.

    Example:
        >>> count, kind = available_devices()    # doctest: +SKIP
        >>> count, kind                          # doctest: +SKIP
        (2, 'CPU cores')
    """
    import torch

    if torch.cuda.is_available() and _keras_device().startswith("cuda"):
        count = int(torch.cuda.device_count())
        return count, "GPU" if count == 1 else "GPUs"
    try:
        count = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        count = os.cpu_count() or 1
    return count, "CPU core" if count == 1 else "CPU cores"


def check_devices(nproc: int, *, oversubscribe: bool = False) -> str | None:
    """Refuse more processes than :func:`available_devices` (one process per device).

    Args:
        nproc: processes asked for (``--devices N``).
        oversubscribe: allow more processes than devices; a warning is returned instead.

    Returns:
        None, or the warning to print when ``oversubscribe`` lets ``nproc`` exceed the devices.

    Raises:
        DistributedError: ``nproc`` exceeds the devices and ``oversubscribe`` is false.

    Example:
        >>> check_devices(1)     # one process always fits
    """
    count, kind = available_devices()
    if int(nproc) <= count:
        return None
    if not oversubscribe:
        raise DistributedError(f"--devices {nproc}: this machine has {count} {kind}, one per "
                               f"process; pass --devices {count} or less (or --oversubscribe to "
                               f"start {nproc} processes anyway, each far slower)")
    return (f"--devices {nproc} with --oversubscribe: {nproc} processes share {count} {kind}; "
            f"each runs at about {count}/{nproc} of the speed of one alone")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _signal_name(exitcode: int) -> str:
    import signal

    if exitcode < 0:
        try:
            return f"was killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"was killed by signal {-exitcode}"
    return f"exited with code {exitcode}"


def launch(args: Sequence[str], nproc: int, *, module: str = "motionzoo",
           shutdown_timeout: int = 10) -> int:
    """Run ``python -m motionzoo ARGS`` in ``nproc`` processes on this machine and wait.

    Uses torch's elastic launcher (what ``torchrun --standalone`` runs) with a static
    rendezvous on a free loopback port: each process gets ``RANK``, ``LOCAL_RANK``,
    ``WORLD_SIZE``, ``MASTER_ADDR=127.0.0.1`` and ``MASTER_PORT``. When one process fails or is
    killed, the launcher stops the others (SIGTERM, then SIGKILL after ``shutdown_timeout``
    seconds) and this returns 1 after printing which rank failed and how.

    Args:
        args: the command line after ``python -m motionzoo`` (without ``--devices``).
        nproc: processes to start (>= 1).
        module: the module to run.
        shutdown_timeout: seconds the others get to exit after a failure before SIGKILL.

    Returns:
        0 when every process succeeded, 130 on Ctrl-C, else 1.

    Example:
        >>> launch(["train", "lstm3_small", "--synthetic", "--out", "runs/x"], 2)  # doctest: +SKIP
        0
    """
    from torch.distributed.elastic.multiprocessing import SignalException
    from torch.distributed.elastic.multiprocessing.errors import ChildFailedError
    from torch.distributed.launcher.api import LaunchConfig, elastic_launch

    if int(nproc) < 1:
        raise DistributedError(f"--devices: expected a whole number >= 1, found {nproc!r}")
    port = _free_port()
    config = LaunchConfig(min_nodes=1, max_nodes=1, nproc_per_node=int(nproc),
                          rdzv_backend="static", rdzv_endpoint=f"127.0.0.1:{port}",
                          rdzv_configs={"rank": 0, "timeout": 120}, run_id=str(uuid.uuid4()),
                          max_restarts=0, monitor_interval=0.5,
                          shutdown_timeout=int(shutdown_timeout))
    previous = os.environ.get(DEVICES_ENV)
    os.environ[DEVICES_ENV] = str(int(nproc))   # the processes inherit it (resume hints)
    try:
        elastic_launch(config, sys.executable)("-u", "-m", module, *args)
    except ChildFailedError as error:
        rank, failure = error.get_first_failure()
        print(f"motionzoo: process {rank} of {nproc} (pid {failure.pid}) "
              f"{_signal_name(int(failure.exitcode))}; the other processes were stopped",
              file=sys.stderr)
        return 1
    except SignalException as error:
        import signal

        if error.sigval == signal.SIGINT:
            return 130
        print(f"motionzoo: the launcher got {error.sigval.name}; the processes were stopped",
              file=sys.stderr)
        return 1
    finally:
        if previous is None:
            os.environ.pop(DEVICES_ENV, None)
        else:
            os.environ[DEVICES_ENV] = previous
    return 0
