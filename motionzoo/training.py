"""Training runs: one directory per run, holding everything needed to resume, evaluate or generate.

A run directory contains:

    config.yaml       the resolved zoo config (overrides applied) and how the run was trained:
                      the data's absolute paths and fingerprint (files, bytes, content hash),
                      seed, split, cm_per_unit, the overrides and the split's window counts
    model.keras       the best model of the whole run (lowest validation loss), resumes included
    last.keras        the model after the latest finished epoch, optimizer state included
                      (what ``resume=True`` continues from)
    normalizer.json   the fitted Normalizer (reused, never refitted, on resume)
    skeleton.bvh      the skeleton (one rest frame), so output can be written back as BVH
    history.csv       one row per epoch, as Keras' CSVLogger writes it: loss, val_loss, val_ijv, ...
    state.json        epochs finished, the best value and epoch (0-based), EarlyStopping's wait
                      count; kept_epoch / last_epoch (1-based, as the console counts) and files
                      say which epoch model.keras and last.keras hold
    metrics.json      the validation figures of the kept epoch (kept_epoch), and of the last
                      epoch under last_epoch
    splits.json       the train / val / test files (content digests) and the frame ranges each
                      part's windows cover (:func:`read_splits`; ``motionzoo info RUN``)
    .lock             present while a training writes the directory (holds its pid)

Guarantees:

- Every file is written atomically. After each epoch the history row, the new best (when the
  epoch is the best) as ``.model.pending-<epoch>.keras`` and ``last.keras`` are written before
  ``state.json``, which names the pending file (``best_pending``); then it is renamed to
  ``model.keras``. So ``state.json`` only ever describes files already on disk and
  ``model.keras`` never holds an epoch it does not name; a crash between the writes resumes
  from the epoch ``state.json`` names (a resume renames or removes a pending file).
- Only one training writes a run directory at a time (an exclusive ``flock`` on ``.lock``,
  released on any exit; a lock left by a dead process is not held and is taken over).
- Training into a directory that already holds a trained run is refused unless
  ``resume=True`` (continue it) or ``overwrite=True`` (replace it). ``overwrite`` checks the
  model, config, overrides, data and options first, then builds the new run in a staging
  folder beside the old one (``.<name>.new-<pid>``) and swaps it in when its first epoch has
  finished; until then the old run is intact whatever fails (an error, Ctrl-C, a NaN loss).
  Other files in the directory (notes, evaluation outputs) are kept.
- ``resume=True`` continues with the run's own settings, normaliser and split, and refuses
  settings that differ from the run's (a different model, overrides, data, seed, split,
  cm_per_unit, quality_frames or quality_seeds), naming each difference; ``epochs``,
  ``patience`` and ``time_budget`` may change. New columns a resume logs are added to
  ``history.csv`` (its header becomes the union).
  EarlyStopping continues from the run's best value and wait count, and ``model.keras``
  stays the best over the whole run.
- Missing or corrupt files raise :class:`RunError` naming the file and what is wrong (a
  resume without ``history.csv`` too); an unreadable ``model.keras`` falls back to
  ``last.keras`` with a warning (a resume rewrites it from ``last.keras``, which becomes the
  kept epoch in ``state.json`` and ``metrics.json``), an unreadable ``metrics.json`` is
  ignored with a warning.
- ``time_budget`` stops between epochs only, never inside one (see :class:`_TimeBudget`).

Example:
    >>> from motionzoo.training import train_run, load_run
    >>> run = train_run("lstm3_small", "runs/lstm3", synthetic=True, epochs=2)   # doctest: +SKIP
    >>> run = load_run("runs/lstm3")                                               # doctest: +SKIP
    >>> run.model, run.normalizer, run.skeleton                                    # doctest: +SKIP
"""
from __future__ import annotations

import csv
import glob
import hashlib
import importlib.resources
import io
import json
import math
import os
import shutil
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import keras
import numpy as np
import yaml

from motionzoo import distributed
from motionzoo._io import atomic_open, atomic_path, dump_yaml, load_yaml, yaml_error_summary
from motionzoo._progress import resolve_verbose
from motionzoo.callbacks import TrainingSchedule
from motionzoo.models import build
from motionzoo.models.registry import apply_overrides, resolve_config

RUN_CONFIG = "config.yaml"
BEST_MODEL = "model.keras"
LAST_MODEL = "last.keras"
NORMALIZER = "normalizer.json"
SKELETON = "skeleton.bvh"
HISTORY = "history.csv"
STATE = "state.json"
METRICS = "metrics.json"
SPLITS = "splits.json"
LOCK = ".lock"
SYNTHETIC_DATA = "synthetic_data"
#: Files that make a directory a trained run (training into it needs resume or overwrite).
_TRAINED_FILES = (BEST_MODEL, LAST_MODEL, STATE, METRICS)
_RUN_FILES = (RUN_CONFIG, BEST_MODEL, LAST_MODEL, NORMALIZER, SKELETON, HISTORY, STATE, METRICS,
              SPLITS)
_DEFAULT_EPOCHS = 100
_DEFAULT_PATIENCE = 5
#: MotionQuality's generation per epoch: recorded in the run (``training.quality_frames`` /
#: ``quality_seeds``), since it decides what a training scheme may monitor. A run trained before
#: they were recorded had these.
_QUALITY_DEFAULTS = {"quality_frames": 60, "quality_seeds": 8}
#: An epoch's new best model until ``state.json`` names it (``{epoch}`` 1-based; see
#: :class:`_Checkpoint`).
PENDING_BEST = ".model.pending-{epoch}.keras"


class RunError(RuntimeError):
    """A run directory is missing, incomplete or cannot be written; the message says which file."""


class TrainingDiverged(RunError):
    """The loss became NaN or infinite; the run directory keeps the last good checkpoint."""


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`train_run`; the message says what the run directory really holds.

    Attributes:
        directory: the run directory.
        epochs_done: finished epochs that ``last.keras`` holds (0: none).
        resumable: whether ``resume=True`` can continue the run.
    """

    def __init__(self, message: str, directory: Path, epochs_done: int, resumable: bool):
        super().__init__(message)
        self.directory, self.epochs_done, self.resumable = directory, epochs_done, resumable

    def __str__(self) -> str:
        return str(self.args[0])


@dataclass
class Run:
    """A trained run loaded from its directory.

    Attributes:
        directory: the run directory.
        config: the resolved config (``config.yaml``).
        model: the best model (``model.keras``; ``last.keras`` when that is unreadable).
        normalizer: the fitted ``Normalizer`` or None.
        skeleton: the data's ``Skeleton`` or None (array data without one).
        metrics: the final validation figures (``metrics.json``), may be empty.
        training: how the run was trained (data source, seed, cm_per_unit, ...).
        trained_epochs: the epochs the :func:`train_run` call that returned this Run trained
            (0: nothing was left to train; None: loaded by :func:`load_run`).
    """

    directory: Path
    config: dict
    model: keras.Model
    normalizer: Any = None
    skeleton: Any = None
    metrics: dict = field(default_factory=dict)
    training: dict = field(default_factory=dict)
    trained_epochs: int | None = None

    @property
    def name(self) -> str:
        return str(self.config.get("name", self.directory.name))

    @property
    def cm_per_unit(self) -> float | None:
        """Centimetres per unit of the run's data; None when the scale is unknown."""
        value = self.training.get("cm_per_unit")
        return None if value is None else float(value)

    @property
    def representation(self) -> Any:
        """The model's frame representation (a ``LocalRepresentation``) or None for global
        positions; ``generate(..., representation=run.representation)`` undoes it."""
        from motionzoo.data.representation import make_representation

        name = self.config.get("data", {}).get("representation", "global")
        if name == "global":
            return None
        if self.skeleton is None:
            raise RunError(f"{self.directory}: representation {name!r} needs {SKELETON}, which is missing")
        return make_representation(name, self.skeleton.names, self.skeleton.parents)

    @property
    def window(self) -> int:
        """Frames per input window (the config's ``data.window``)."""
        return int(self.config["data"].get("window", 200))


# ------------------------------------------------------------------ the lock
class RunLock:
    """An exclusive lock on a run directory: ``directory/.lock`` holding the owner's pid.

    Uses ``fcntl.flock``, which the kernel drops when the process exits however it exits
    (kill -9 included), so a lock file left by a dead process is simply taken over. Where
    ``fcntl`` does not exist the file is created with ``O_EXCL`` and a lock whose pid is no
    longer running is removed as stale.

    Example:
        >>> with RunLock(Path("runs/lstm3")):          # doctest: +SKIP
        ...     ...                                     # nobody else trains into runs/lstm3
    """

    def __init__(self, directory: str | os.PathLike):
        self.directory = Path(directory)
        self.path = self.directory / LOCK
        self._fd: int | None = None

    def _refuse(self, pid: str) -> RunError:
        who = f"pid {pid}" if pid else "another process"
        return RunError(f"run directory {self.directory} is in use by another training ({who}, "
                        f"lock file {self.path}); wait for it to finish or choose another --out")

    def acquire(self) -> "RunLock":
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return self._acquire_exclusive()
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except IsADirectoryError:
                raise RunError(f"{self.path} is a directory, where motionzoo keeps the run's lock "
                               f"file; remove it (rmdir {self.path}) if no training uses "
                               f"{self.directory}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                pid = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
                os.close(fd)
                raise self._refuse(pid) from None
            # a previous holder may have removed the file between our open and our flock
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            self._fd = fd
            return self

    def _acquire_exclusive(self) -> "RunLock":  # pragma: no cover - not POSIX
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                pid = self.path.read_text(errors="replace").strip()
                if pid.isdigit() and not _pid_alive(int(pid)):
                    self.path.unlink(missing_ok=True)  # stale: its owner is gone
                    continue
                raise self._refuse(pid) from None
            os.write(fd, f"{os.getpid()}\n".encode())
            self._fd = fd
            return self
        raise self._refuse("")

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            os.unlink(self.path)  # while still holding it, so nobody locks a removed file
        except OSError:
            pass
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> "RunLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def _pid_alive(pid: int) -> bool:  # pragma: no cover - used where fcntl is missing
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


# ------------------------------------------------------------------ callbacks
class _TimeBudget(keras.callbacks.Callback):
    """Stops training between epochs, never inside one: after an epoch, when the next would not
    finish within ``seconds`` of the start (judged by the slowest epoch so far).

    An epoch is never cut short, so every epoch that ``history.csv``, ``last.keras`` and
    ``state.json`` count is a whole one; the first epoch always runs to its end, whatever the
    budget.
    """

    def __init__(self, seconds: float):
        super().__init__()
        self.seconds = float(seconds)
        self._start = self._epoch_start = 0.0
        self.slowest = 0.0
        self.stopped_after: int | None = None   # the 1-based epoch after which the budget stopped

    def on_train_begin(self, logs=None):
        self._start = time.perf_counter()
        self.slowest, self.stopped_after = 0.0, None

    def on_epoch_begin(self, epoch, logs=None):
        self._epoch_start = time.perf_counter()

    def on_epoch_end(self, epoch, logs=None):
        now = time.perf_counter()
        self.slowest = max(self.slowest, now - self._epoch_start)
        if now - self._start + self.slowest > self.seconds:
            self.model.stop_training = True
            self.stopped_after = epoch + 1
            if distributed.world().rank == 0:
                print(f"motionzoo: time budget of {self.seconds:g} s: stopping after epoch "
                      f"{epoch + 1} ({now - self._start:.0f} s so far; an epoch takes up to "
                      f"{self.slowest:.0f} s)")


class _HistoryCSV(keras.callbacks.Callback):
    """``keras.callbacks.CSVLogger``'s file (``epoch``, then the logs' keys, sorted), rewritten
    whole and atomically after every epoch, so a crash never leaves a torn last row.

    The columns are the file's header when ``append`` finds one, else the first epoch's logs;
    a key an epoch logs that the header lacks is added (the header becomes the union, rows
    without it are left empty), and a value an epoch does not log is left empty (read back as
    NaN). No logged value is ever dropped.
    """

    def __init__(self, path: Path, append: bool = False, place: "_Place | None" = None):
        super().__init__()
        self.path = Path(path)
        self.append = bool(append)
        self.place = place   # while --overwrite stages the new run: write into the staging folder
        self._header: list[str] | None = None
        self._rows: list[dict[str, str]] = []

    def on_train_begin(self, logs=None):
        self._header, self._rows = None, []
        if self.append and self.path.is_file():
            with open(self.path, newline="", encoding="utf-8") as handle:
                table = [row for row in csv.reader(handle) if row]
            if table:
                self._header = table[0]
                self._rows = [dict(zip(self._header, row)) for row in table[1:]]

    def on_epoch_end(self, epoch, logs=None):
        logs = dict(logs or {})
        if self._header is None:
            self._header = ["epoch"] + sorted(logs)
        new = sorted(set(logs) - set(self._header))
        if new:   # e.g. a resume whose MotionQuality logs what the run's first epochs did not
            self._header = ["epoch"] + sorted({*self._header, *new} - {"epoch"})
        self._rows.append({key: str(_plain(value)) for key, value in {"epoch": epoch, **logs}.items()
                           if value is not None})
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(self._header)
        writer.writerows([row.get(key, "") for key in self._header] for row in self._rows)
        path = self.path if self.place is None else self.place.directory / self.path.name
        with atomic_open(path, "w", newline="", encoding="utf-8") as handle:
            handle.write(buffer.getvalue())


def _plain(value: Any) -> Any:
    """A log value as CSVLogger writes it: NumPy scalars and 0-d arrays as Python numbers."""
    if isinstance(value, np.generic) or (isinstance(value, np.ndarray) and value.ndim == 0):
        return value.item()
    return value


class _Checkpoint(keras.callbacks.Callback):
    """After every epoch: the new best (when ``monitor`` improves) under a pending name
    (``.model.pending-<epoch>.keras``), last.keras, state.json (naming the pending file), then
    the pending file renamed to model.keras.

    Runs after the history, so ``state.json`` only ever names an epoch whose checkpoint and
    history row are already on disk, and ``model.keras`` never holds an epoch ``state.json``
    does not name: a crash before ``state.json`` leaves a pending file nobody names (removed
    on resume), a crash after it one that ``state.json`` names (``best_pending``; renamed on
    resume, loaded by :func:`load_run`). Also stops training on a NaN loss.
    While ``--overwrite`` builds the new run in a staging folder (``place``), the first good
    epoch swaps it into the run directory before its checkpoints are written there.
    """

    def __init__(self, directory: Path, monitor: str, epochs_done: int, best: float,
                 best_epoch: int, place: "_Place | None" = None):
        super().__init__()
        self.directory, self.monitor, self.place = directory, monitor, place
        self.epochs_done, self.best, self.best_epoch = epochs_done, best, best_epoch
        self.first_epoch = epochs_done   # epochs already finished when this training began
        self.nan = False
        self.in_epoch = False

    def on_epoch_begin(self, epoch, logs=None):
        self.in_epoch = True

    def on_train_batch_end(self, batch, logs=None):
        loss = (logs or {}).get("loss")
        if loss is not None and not math.isfinite(float(loss)):
            self.nan = True
            self.model.stop_training = True

    def on_epoch_end(self, epoch, logs=None):
        self.in_epoch = False
        logs = logs or {}
        value = logs.get(self.monitor, logs.get("loss"))
        if self.nan or value is None or not math.isfinite(float(value)):
            return
        if self.place is not None and self.place.pending:
            self.place.swap_in()   # the first good epoch: the new run replaces the old one
        pending = None
        if float(value) < self.best:
            self.best, self.best_epoch = float(value), epoch
            pending = self.directory / PENDING_BEST.format(epoch=epoch + 1)
            _save_model(self.model, pending)
        _save_model(self.model, self.directory / LAST_MODEL)
        self.epochs_done = epoch + 1
        _write_json(self.directory / STATE, self.state(
            completed=False, pending=pending.name if pending is not None else None))
        if pending is not None:
            os.replace(pending, self.directory / BEST_MODEL)

    def state(self, *, completed: bool, stopped_early: bool = False,
              pending: str | None = None) -> dict:
        kept = self.best_epoch + 1 if math.isfinite(self.best) else self.epochs_done
        return {"epochs_done": self.epochs_done, "completed": completed,
                # the kept epoch's file until it is renamed to model.keras (see _Checkpoint)
                "best_pending": pending,
                # 1-based, as the console counts: the epoch each checkpoint file holds
                "kept_epoch": kept, "last_epoch": self.epochs_done,
                "files": {BEST_MODEL: f"epoch {kept} (kept_epoch: the lowest {self.monitor})",
                          LAST_MODEL: f"epoch {self.epochs_done} (last_epoch: the last finished)"},
                "epoch_numbering": "epochs_done, kept_epoch, last_epoch count from 1; best_epoch "
                                   "from 0, as Keras does",
                "stopped_early": stopped_early, "monitor": self.monitor,
                "best": self.best if math.isfinite(self.best) else None,
                "best_epoch": self.best_epoch if math.isfinite(self.best) else None,
                "wait": self.epochs_done - 1 - self.best_epoch if math.isfinite(self.best) else 0,
                "iterations": _iterations(self.model)}


class _ResumableEarlyStopping(keras.callbacks.EarlyStopping):
    """EarlyStopping that starts from a run's best value, best epoch, wait count and weights."""

    def __init__(self, *args, seed: Mapping[str, Any] | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self._seed = dict(seed or {})

    def on_train_begin(self, logs=None):
        super().on_train_begin(logs)
        if self._seed.get("best") is not None:
            self.best = float(self._seed["best"])
            self.best_epoch = int(self._seed["best_epoch"])
            self.wait = int(self._seed["wait"])
            self.best_weights = self._seed.get("weights")


def _iterations(model: keras.Model) -> int | None:
    try:
        return int(keras.ops.convert_to_numpy(model.optimizer.iterations.value))
    except Exception:  # noqa: BLE001 - no optimizer (zero_velocity) or not built
        return None


def _write_json(path: Path, data: Mapping) -> None:
    with atomic_open(path, "w") as handle:
        handle.write(json.dumps(data, indent=2, default=float))


def _save_model(model: keras.Model, path: Path) -> None:
    # Atomic: a crash or Ctrl-C mid-save must not destroy the previous checkpoint.
    with atomic_path(path, suffix=".keras") as tmp:
        model.save(tmp)


def check_writable(directory: Path) -> Path:
    """Create ``directory`` if needed and make sure files can be written there."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        probe = directory / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as error:
        raise RunError(f"cannot write to directory {directory}: {error.strerror or error}") from error
    return directory


# ------------------------------------------------------------------ where a run is written
class _Place:
    """Where a training writes its run files: the run directory itself, or, while
    ``overwrite=True`` replaces a run, a staging folder beside it.

    The staging folder (``.<name>.new-<pid>`` next to the run directory, or inside it when its
    parent is not writable) receives the new run's files (config, normaliser, skeleton,
    synthetic data, the first history row). :meth:`swap_in` moves them into the run directory
    when the first epoch has finished well, just before its checkpoints are written; until then
    the old run is untouched whatever fails (a bad option, Ctrl-C, an exception, a NaN loss), and
    :meth:`discard` removes the staging folder. Files of the directory that are not run files
    (notes, evaluation outputs, the lock) stay where they are.
    """

    def __init__(self, final: Path, staging: Path | None = None):
        self.final, self.staging = Path(final), staging

    @classmethod
    def for_new_run(cls, directory: Path, overwrite: bool) -> "_Place":
        """Stage the new run when ``overwrite`` would replace run files already in ``directory``."""
        directory = Path(directory)
        if not overwrite or not any(os.path.lexists(directory / n)
                                    for n in (*_RUN_FILES, SYNTHETIC_DATA)):
            return cls(directory)
        real = directory.resolve()   # "." and "runs/x/.." have a name and a parent too
        name = glob.escape(real.name)
        for stale in (*real.parent.glob(f".{name}.new-*"), *real.parent.glob(f".{name}.old-*"),
                      *real.glob(".new-run-*"), *real.glob(".old-run-*")):
            # a killed earlier overwrite: this process holds the directory's lock, so no one
            # else is staging into it
            shutil.rmtree(stale, ignore_errors=True)
        for staging in (real.parent / f".{real.name}.new-{os.getpid()}",
                        real / f".new-run-{os.getpid()}"):
            try:
                staging.mkdir()
                return cls(directory, staging)
            except OSError as error:
                failure = error
        raise RunError(f"cannot stage the new run beside {directory} ({failure.strerror or failure}); "
                       f"the previous run was left as it is")

    @property
    def directory(self) -> Path:
        """Where files are written now."""
        return self.staging if self.staging is not None else self.final

    @property
    def pending(self) -> bool:
        """True while the new run is staged and the old one still in place."""
        return self.staging is not None

    def swap_in(self) -> None:
        """Replace the old run's files by the staged ones (each move is an atomic rename)."""
        staging = self.staging
        if staging is None:
            return
        staged = sorted(p.name for p in staging.iterdir())
        trash = staging.with_name(staging.name.replace("new-", "old-", 1))
        trash.mkdir(exist_ok=True)
        pending = [p.name for p in self.final.glob(PENDING_BEST.format(epoch="*"))]
        for name in dict.fromkeys((*_RUN_FILES, SYNTHETIC_DATA, *pending, *staged)):
            if os.path.lexists(self.final / name):
                os.replace(self.final / name, trash / name)
        for name in staged:
            os.replace(staging / name, self.final / name)
        staging.rmdir()
        self.staging = None
        shutil.rmtree(trash, ignore_errors=True)

    def discard(self) -> None:
        """Remove the staged files: the old run stays as it was."""
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None


# ------------------------------------------------------------------ data and settings
def _absolute(item: Any) -> str:
    return str(Path(item).expanduser().resolve())


def data_fingerprint(source: Any, digests: dict | None = None) -> dict:
    """Files, total bytes and a BLAKE2b hash over each file's name, size and content hash.

    The content hash is the one the position cache keys entries by; moving the data to
    another folder keeps the fingerprint, renaming or editing a file changes it.

    Args:
        source: BVH paths or a directory.
        digests: a dict to fill with each file's content hash (by its path), for the split
            record (``splits.json``).
    """
    from motionzoo.data.cache import file_digest
    from motionzoo.data.sources import resolve_paths

    paths = resolve_paths(source) or []
    digest = hashlib.blake2b(digest_size=20)
    total = 0
    for path in paths:
        data = path.read_bytes()
        content = file_digest(data)
        if digests is not None:
            digests[str(path)] = content
        digest.update(f"{path.name}\0{len(data)}\0{content}\n".encode())
        total += len(data)
    return {"files": len(paths), "bytes": total, "blake2b": digest.hexdigest()}


def _describe(fp: Mapping) -> str:
    return f"{fp.get('files')} files, {fp.get('bytes')} bytes, hash {str(fp.get('blake2b'))[:12]}"


def _data_source(data: Any, synthetic: bool, place: _Place, seed: int,
                 digests: dict | None = None) -> tuple[Any, dict]:
    """``(source to read now, what config.yaml records)``: the recorded synthetic paths are the
    run directory's, also while the run is staged elsewhere."""
    if synthetic:
        from motionzoo.datasets import make_synthetic

        data_dir = place.directory / SYNTHETIC_DATA
        paths = sorted(data_dir.glob("*.bvh")) if data_dir.is_dir() else []
        if not paths:
            paths = make_synthetic(data_dir, seed=seed)
        source = [_absolute(p) for p in paths]
        final_dir = Path(_absolute(place.final)) / SYNTHETIC_DATA
        return source, {"synthetic": True, "data": str(final_dir),
                        "source": [str(final_dir / Path(p).name) for p in paths],
                        "fingerprint": data_fingerprint(source, digests)}
    if data is None:
        raise RunError("no training data: pass data= (BVH files or a directory) or synthetic=True")
    items = [data] if isinstance(data, (str, os.PathLike)) else list(data)
    for item in items:
        if isinstance(item, (str, os.PathLike)) and not Path(item).exists():
            raise RunError(f"training data {item} does not exist")
    items = [_absolute(i) for i in items]
    source = items if len(items) > 1 else items[0]
    return source, {"synthetic": False, "data": items, "source": source,
                    "fingerprint": data_fingerprint(source, digests)}


def _run_source(directory: Path, training: Mapping, digests: dict | None = None) -> Any:
    """The data a run was trained on, checked against its recorded fingerprint (``digests``:
    filled with each file's content hash)."""
    source = training.get("source")
    if source is None:
        raise RunError(f"{directory / RUN_CONFIG} does not record the run's training data "
                       f"(training.source); pass --data")
    if training.get("synthetic"):  # written into the run directory: follow the directory
        names = [Path(s).name for s in (source if isinstance(source, list) else [source])]
        source = [str(directory / SYNTHETIC_DATA / n) for n in names]
    for item in source if isinstance(source, list) else [source]:
        if not Path(item).exists():
            raise RunError(f"the training data {item} of run {directory} does not exist (moved "
                           f"or deleted?); pass --data to use other data")
    recorded = training.get("fingerprint")
    if recorded or digests is not None:
        found = data_fingerprint(source, digests)
        if recorded and found != recorded:
            raise RunError(f"the training data of run {directory} changed since it was trained: "
                           f"it had {_describe(recorded)}, it now has {_describe(found)}; its "
                           f"split and normaliser no longer match the data (pass --data to "
                           f"evaluate on other data, or train a new run)")
    return source


#: How a run's data were split; recorded in config.yaml so evaluation finds the same test windows.
SPLIT_FIELDS = ("seed", "val", "test", "by", "joints", "cm_per_unit", "joint_map", "min_shared")


def make_splits(config: Mapping, source: Any, *, seed: int = 0, val: Any = None, test: Any = None,
                cm_per_unit: float | None = None, by: str = "window", joints: Any = None,
                normalizer: Any = None, verbose: Any = "auto", joint_map: Any = None,
                min_shared: float | None = None):
    """Train / validation / test MotionSequences for ``config``'s data settings.

    Args:
        config: a resolved zoo config (its ``data`` field gives window, step, batch_size, targets).
        source: BVH paths, a directory, or position arrays.
        seed: file order and shuffling.
        val, test: held-out windows or fractions; default 500/500 for big data, else 10 % each
            (by file: one file each where 10 % would leave training less than half; see
            :func:`motionzoo.data.splits.default_parts`).
        cm_per_unit: centimetres per position unit, for the metrics (None: unknown).
        by: ``"window"`` or ``"file"``.
        joints: None, ``"shared"`` (the joints all files share by name) or a list of names.
        joint_map: rename the joints first (see :mod:`motionzoo.data.joint_map`).
        min_shared: the least share of joints ``joints="shared"`` keeps (default 0.5).
        normalizer: a fitted Normalizer to use instead of fitting one (a resumed run's).
        verbose: progress while reading the files (see :class:`motionzoo.data.MotionSequence`).
    """
    from motionzoo.data import MotionSequence, split
    from motionzoo.data.splits import default_parts

    data = dict(config.get("data", {}))
    kwargs = {k: data[k] for k in ("window", "step", "batch_size", "targets", "root", "representation",
                                   "fps", "augment", "up_axis") if k in data}
    if normalizer is not None:
        kwargs["normalizer"] = normalizer
    if val is None or test is None:
        probe = MotionSequence(source, window=kwargs.get("window", 200), step=kwargs.get("step", 100),
                               normalize=False, shuffle=False, joints=joints, fps=kwargs.get("fps"),
                               joint_map=joint_map, min_shared=0.5 if min_shared is None else min_shared,
                               verbose=verbose)
        try:
            default_val, default_test = default_parts(probe._store.lengths, probe.window,
                                                      probe.step, by=by, seed=seed)
        except ValueError as error:
            raise RunError(str(error)) from None
        val = default_val if val is None else val
        test = default_test if test is None else test
    return split(source, val=val, test=test, by=by, seed=seed, cm_per_unit=cm_per_unit,
                 joints=joints, verbose=verbose, joint_map=joint_map,
                 min_shared=0.5 if min_shared is None else min_shared, **kwargs)


def run_splits(run: "Run"):
    """The (train, val, test) MotionSequences a run was trained and is evaluated on.

    Raises:
        RunError: the run's data no longer exist or changed since training (fingerprint).
    """
    source = _run_source(run.directory, run.training)
    return make_splits(run.config, source, normalizer=run.normalizer,
                       **{k: run.training[k] for k in SPLIT_FIELDS if k in run.training})


def read_splits(directory: str | os.PathLike) -> dict:
    """A run's split record: ``splits.json``, or, for a run trained before splits were
    recorded, the same record derived from its data (which must still match its fingerprint).

    The record names, per part (``train``, ``val``, ``test``), its windows, batches and files,
    each with its content digest and the ``[start, stop)`` frame ranges the part's windows and
    their targets cover (:func:`motionzoo.data.splits.split_record`).

    Raises:
        RunError: ``splits.json`` is corrupt, or it is missing and the data cannot be read.

    Example:
        >>> [f["file"] for f in read_splits("runs/lstm3")["test"]["files"]]   # doctest: +SKIP
        ['/data/mocap/walk_07.bvh']
    """
    directory = Path(directory)
    path = directory / SPLITS
    if path.is_file():
        try:
            record = json.loads(path.read_text(encoding="utf-8"))
            if not isinstance(record, dict) or not isinstance(record.get("train"), dict):
                raise ValueError("expected a mapping with 'train', 'val' and 'test' parts")
        except (ValueError, UnicodeDecodeError) as error:
            raise RunError(f"{path}: not a motionzoo split record ({error})") from None
        return record
    config, training = _read_run_config(directory)
    digests: dict = {}
    source = _run_source(directory, training, digests)
    train, val, test = make_splits(config, source, verbose=0,
                                   **{k: training[k] for k in SPLIT_FIELDS if k in training})
    plan = _Plan(config, dict(training), source, 0, 0, digests=digests)
    return {**_split_file(plan, {"train": train, "val": val, "test": test}),
            "derived": f"{SPLITS} was not written by this run's training; derived from its data"}


def _short_list(names: Sequence[str], most: int = 3) -> str:
    shown = ", ".join(names[:most])
    return shown + (f" and {len(names) - most} more" if len(names) > most else "")


def overlap_lines(held_out: Mapping, held_label: str,
                  trainers: Sequence[tuple[str, Mapping]]) -> list[str]:
    """One line per model that trained on frames of the held-out data it is scored on.

    Args:
        held_out: a part of a split record (``read_splits(run)["test"]``, or the evaluation
            files' record).
        held_label: what the held-out data are, e.g. ``"the test split of runs/a"``.
        trainers: ``(label, training part)`` per model (a run's ``read_splits(...)["train"]``;
            a preset's training takes with ``"match": "name"``).

    Example:
        >>> overlap_lines(read_splits("runs/a")["test"], "the test split of runs/a",
        ...               [("runs/b", read_splits("runs/b")["train"])])        # doctest: +SKIP
        ['runs/b trained on 2 of the 3 files of the test split of runs/a (walk.bvh, run.bvh)']
    """
    from motionzoo.data.splits import split_overlap

    lines = []
    n_files = len(held_out.get("files", []))
    for label, part in trainers:
        found = split_overlap(part, held_out)
        if found:
            names = [f"{Path(f['file']).name} frames "
                     + ",".join(f"{a}:{b}" for a, b in f["frames"][:2])
                     + ("..." if len(f["frames"]) > 2 else "") for f in found]
            lines.append(f"{label} trained on {len(found)} of the {n_files} file"
                         f"{'s' if n_files != 1 else ''} of {held_label} ({_short_list(names)})")
    return lines


def describe_run(directory: str | os.PathLike) -> str:
    """What ``motionzoo info RUN`` prints: the run's model, data, epochs (the one kept in
    model.keras and the last), and its train / validation / test files with their frames.

    Example:
        >>> print(describe_run("runs/lstm3"))          # doctest: +SKIP
        run runs/lstm3: lstm3_small, trained on 4 files (...)
    """
    directory = Path(directory)
    config, training = _read_run_config(directory)
    state = _read_state(directory)
    fp = training.get("fingerprint") or {}
    data = "synthetic data" if training.get("synthetic") else ", ".join(map(str, training.get("data") or []))
    lines = [f"run {directory}: {config.get('name')}, trained on {data}"
             + (f" ({_describe(fp)})" if fp else "")]
    if state is not None:
        kept = state.get("kept_epoch")
        if kept is None and state.get("best_epoch") is not None:
            kept = int(state["best_epoch"]) + 1
        lines.append(f"epochs: {state['epochs_done']} finished"
                     + ("" if state.get("completed") else " (not completed)")
                     + (f"; model.keras holds epoch {kept} (lowest {state.get('monitor')}), "
                        f"last.keras epoch {state['epochs_done']}" if kept is not None else ""))
    try:
        record = read_splits(directory)
    except RunError as error:
        lines.append(f"splits: unknown ({error})")
        return "\n".join(lines)
    lines.append(f"split: by {record.get('by')}, seed {record.get('seed')}, window "
                 f"{record.get('window')}, step {record.get('step')}; frames as start:stop "
                 f"(stop exclusive)" + (f" [{record['derived']}]" if record.get("derived") else ""))
    files = [f["file"] for part in ("train", "val", "test") for f in record.get(part, {}).get("files", [])]
    root = os.path.commonpath([str(Path(f).parent) for f in files]) if files else ""
    if root:
        lines.append(f"files under {root}")
    for part, title in (("train", "train"), ("val", "val"), ("test", "test")):
        entry = record.get(part) or {}
        entries = entry.get("files", [])
        lines.append(f"{title}: {entry.get('windows', 0)} windows, {entry.get('batches', 0)} "
                     f"batches, {len(entries)} file{'s' if len(entries) != 1 else ''}")
        for f in entries:
            name = os.path.relpath(f["file"], root) if root else f["file"]
            ranges = ", ".join(f"{a}:{b}" for a, b in f.get("frames", []))
            lines.append(f"  {name}  frames {ranges}")
    return "\n".join(lines)


def _whole(value: Any) -> int | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, float) and math.isfinite(value) and value.is_integer():
        return int(value)
    return None


def check_config(config: Mapping, where: str, overrides: Mapping[str, Any] | None = None) -> None:
    """Types the code relies on: string fields are strings, ``data`` is a mapping whose
    window, step and batch_size are whole numbers >= 1.

    Raises:
        RunError: naming ``where`` (or the override) and the field, expected and found.
    """
    overrides = overrides or {}
    _check_strings(config, where)
    data = config.get("data")
    if not isinstance(data, Mapping):
        found = "no data section" if data is None else type(data).__name__
        raise RunError(f"{where}: expected a 'data:' section (window, step, batch_size, ...), "
                       f"found {found}")
    for key in ("window", "step", "batch_size"):
        if key not in data:
            continue
        value = _whole(data[key])
        if value is None or value < 1:
            label = f"override {key}={overrides[key]!r}" if key in overrides else f"{where}: data.{key}"
            raise RunError(f"{label}: expected a whole number >= 1, found {data[key]!r}")


def _check_strings(config: Any, where: str) -> None:
    if not isinstance(config, Mapping):
        return  # the registry says what a config must be
    for key in ("name", "builder", "description", "reference", "loss"):
        if key in config and not isinstance(config[key], str) \
                and not (key == "loss" and isinstance(config[key], Mapping)):
            raise RunError(f"{where}: field {key!r} must be a string, found "
                           f"{type(config[key]).__name__}")


def _check_positive(name: str, value: Any) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, bool) or not (math.isfinite(number) and number > 0):
        raise RunError(f"{name} must be a positive finite number, found {value!r}")
    return number


def _read_run_config(directory: Path) -> tuple[dict, dict]:
    path = directory / RUN_CONFIG
    if not path.is_file():
        raise RunError(f"{path} is missing: {directory} is not a complete motionzoo run")
    try:
        saved = load_yaml(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as error:
        raise RunError(f"{path}: not a text file ({error.reason} at byte {error.start})") from None
    except yaml.YAMLError as error:
        raise RunError(f"{path}: not valid YAML: {yaml_error_summary(error)}") from None
    if not isinstance(saved, dict) or not isinstance(saved.get("config"), dict) \
            or not isinstance(saved.get("training"), dict):
        found = sorted(saved) if isinstance(saved, dict) else type(saved).__name__
        raise RunError(f"{path}: expected the mappings 'config' and 'training' that motionzoo "
                       f"train writes, found {found}")
    check_config(saved["config"], str(path))
    return saved["config"], saved["training"]


def _read_state(directory: Path) -> dict | None:
    path = directory / STATE
    if not path.is_file():
        return None
    try:
        text = path.read_text(encoding="utf-8")
        state = json.loads(text)
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise RunError(f"{path}: not valid JSON ({error}); delete the run or restore the "
                       f"file") from None
    done = state.get("epochs_done") if isinstance(state, dict) else None
    if _whole(done) is None or done < 0:
        raise RunError(f"{path}: expected {{\"epochs_done\": <whole number >= 0>, ...}}, found "
                       f"{text.strip()[:80]!r}")
    return state


def _pending_best(directory: Path, state: Mapping | None) -> Path | None:
    """The pending best model that ``state.json`` names and that is not yet renamed to
    model.keras (a crash fell between the two; see :class:`_Checkpoint`), or None."""
    name = state.get("best_pending") if isinstance(state, Mapping) else None
    if not isinstance(name, str) or Path(name).name != name:
        return None
    path = directory / name
    return path if path.is_file() else None


def _settle_pending_best(directory: Path, state: Mapping | None, recovered: int | None = None) -> None:
    """Finish the commit a crash interrupted: rename the pending best that ``state.json``
    names (or, ``recovered``, that of the 1-based epoch a resume adopts because ``last.keras``
    and ``history.csv`` hold it) to model.keras, and remove the other pending files (their
    epoch never reached ``state.json``)."""
    named = _pending_best(directory, state)
    if recovered is not None and (directory / PENDING_BEST.format(epoch=recovered)).is_file():
        named = directory / PENDING_BEST.format(epoch=recovered)
    if named is not None:
        os.replace(named, directory / BEST_MODEL)
    for stale in directory.glob(PENDING_BEST.format(epoch="*")):
        stale.unlink(missing_ok=True)


def _read_history(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    rows = []
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            for line, row in enumerate(csv.DictReader(handle), start=2):
                parsed = {}
                for key, value in row.items():
                    if key is None or value is None:
                        raise RunError(f"{path}: line {line}: expected one value per column of "
                                       f"the header, found a row of a different length")
                    try:
                        parsed[key] = float(value) if value != "" else math.nan
                    except ValueError:
                        raise RunError(f"{path}: line {line}: column {key!r}: expected a "
                                       f"number, found {value[:40]!r}") from None
                rows.append(parsed)
    except UnicodeDecodeError as error:
        raise RunError(f"{path}: not a text file ({error.reason} at byte {error.start})") from None
    except csv.Error as error:
        raise RunError(f"{path}: not a valid CSV file ({error})") from None
    return rows


def _truncate_history(path: Path, epochs_done: int) -> list[dict]:
    """Drop history rows of epochs that ``state.json`` does not count as finished."""
    rows = _read_history(path)
    keep = [r for r in rows if r.get("epoch", -1) < epochs_done]
    if len(keep) != len(rows):
        with open(path, newline="", encoding="utf-8") as handle:
            reader = csv.reader(handle)
            header = next(reader)
            raw = [r for r in reader if r and float(r[header.index("epoch")]) < epochs_done]
        buffer = io.StringIO()
        writer = csv.writer(buffer)
        writer.writerow(header)
        writer.writerows(raw)
        with atomic_open(path, "w", newline="") as handle:
            handle.write(buffer.getvalue())
    return keep


def _progress(state: Mapping | None, history: list[dict], epochs_done: int, monitor: str) -> dict:
    """Best value, best epoch and wait count: from state.json, else from the history."""
    if state and state.get("best") is not None and state.get("monitor", monitor) == monitor:
        return {"best": float(state["best"]), "best_epoch": int(state["best_epoch"]),
                "wait": int(state.get("wait", epochs_done - 1 - int(state["best_epoch"])))}
    values = [(row.get(monitor, math.nan), int(row.get("epoch", i))) for i, row in enumerate(history)]
    finite = [(v, e) for v, e in values if math.isfinite(v)]
    if not finite:
        return {"best": None, "best_epoch": None, "wait": 0}
    best, best_epoch = min(finite, key=lambda ve: (ve[0], ve[1]))
    return {"best": best, "best_epoch": best_epoch, "wait": epochs_done - 1 - best_epoch}


def _load_model(path: Path) -> keras.Model:
    import zipfile

    if path.is_file() and not zipfile.is_zipfile(path):
        # Keras says "File not found" for a file that is there but is no zip archive
        size = path.stat().st_size
        what = "empty" if size == 0 else "truncated or corrupt"
        raise RunError(f"{path}: cannot be read as a Keras model (the file is there, {size} bytes, "
                       f"but is not a .keras zip archive: {what})")
    try:
        return keras.saving.load_model(path)
    except Exception as error:  # noqa: BLE001 - Keras raises many kinds; name the file
        detail = " ".join(str(error).split())[:200] or type(error).__name__
        raise RunError(f"{path}: cannot be read as a Keras model ({type(error).__name__}: "
                       f"{detail})") from None


def _load_normalizer(path: Path):
    from motionzoo.data import Normalizer

    try:
        return Normalizer.load(path)
    except Exception as error:  # noqa: BLE001 - name the file whatever is wrong
        detail = " ".join(str(error).split())[:200] or type(error).__name__
        raise RunError(f"{path}: cannot be read as a motionzoo Normalizer ({detail})") from None


def _override_value(config: Mapping, key: str) -> Any:
    if key == "learning_rate":
        opt = config.get("optimizer")
        return opt.get("config", {}).get("learning_rate") if isinstance(opt, Mapping) else None
    if key in ("optimizer", "loss"):
        return config.get(key)
    if key in config.get("architecture", {}):
        return config["architecture"][key]
    return config.get("data", {}).get(key)


def _resume_differences(directory: Path, config: Mapping, training: Mapping, *, model: Any,
                        overrides: Mapping, data: Any, synthetic: bool,
                        settings: Mapping[str, Any]) -> list[str]:
    diffs = []
    if model is not None:
        if isinstance(model, (str, os.PathLike)) and str(model).endswith((".yaml", ".yml")) \
                and Path(model).is_file():
            try:  # before the registry's plain safe_load, which would expand an alias bomb
                load_yaml(Path(model).read_text(encoding="utf-8"))
            except yaml.YAMLError as error:
                raise RunError(f"{model}: not a valid config: {yaml_error_summary(error)}") from None
        name = model if isinstance(model, str) and not model.endswith((".yaml", ".yml")) \
            else resolve_config(model)["name"]
        if name != config.get("name"):
            diffs.append(f"model: the run trained {config.get('name')!r}, the command asks for {name!r}")
    if overrides:
        changed = apply_overrides(dict(config), dict(overrides))
        for key in overrides:
            old, new = _override_value(config, key), _override_value(changed, key)
            if old != new:
                diffs.append(f"{key}: the run has {old!r}, the command asks for {new!r}")
    if synthetic and not training.get("synthetic"):
        diffs.append("data: the run was trained on --data, the command asks for --synthetic")
    if data is not None:
        items = [data] if isinstance(data, (str, os.PathLike)) else list(data)
        missing = [str(i) for i in items if not Path(i).exists()]
        if missing:
            diffs.append(f"data: {missing[0]} does not exist")
        else:
            items = [_absolute(i) for i in items]
            asked = data_fingerprint(items if len(items) > 1 else items[0])
            recorded = training.get("fingerprint")
            if recorded is None:
                recorded_items = training.get("data")
                if recorded_items != items:
                    diffs.append(f"data: the run was trained on {recorded_items}, the command "
                                 f"asks for {items}")
            elif asked != recorded:
                diffs.append(f"data: the run was trained on {_describe(recorded)}, the command's "
                             f"--data has {_describe(asked)}")
    for key, value in settings.items():
        if value is not None and value != training.get(key):
            had = training.get(key)
            diffs.append(f"{key}: the run has {'none' if had is None else repr(had)}, the command "
                         f"asks for {value!r}")
    return diffs


def _interrupted(directory: Path, epochs_done: int, best_epoch: int | None, *, started: bool,
                 in_epoch: bool, previous_kept: bool = False) -> TrainingInterrupted:
    if previous_kept:   # --overwrite had not swapped the new run in yet
        return TrainingInterrupted(f"interrupted before the first epoch of the new run finished: "
                                   f"{directory} still holds the previous run, unchanged",
                                   directory, epochs_done, False)
    if not started:
        return TrainingInterrupted(f"interrupted before training started: nothing new was saved "
                                   f"in {directory}", directory, epochs_done,
                                   (directory / LAST_MODEL).is_file())
    if epochs_done == 0 or not (directory / LAST_MODEL).is_file():
        return TrainingInterrupted(f"interrupted during epoch 1, before any epoch finished: no "
                                   f"checkpoint was saved in {directory}; run the command again "
                                   f"to start over", directory, 0, False)
    where = f"during epoch {epochs_done + 1}" if in_epoch else f"after epoch {epochs_done}"
    best = f", {directory / BEST_MODEL} the best (epoch {best_epoch + 1})" \
        if best_epoch is not None else ""
    return TrainingInterrupted(f"interrupted {where}: {directory / LAST_MODEL} holds epoch "
                               f"{epochs_done} (the last finished){best}", directory, epochs_done,
                               True)


# ------------------------------------------------------------------ training
def train_run(model: str | os.PathLike | Mapping | None, out: str | os.PathLike, *,
              data: Any = None, synthetic: bool = False, epochs: int | None = None,
              patience: int | None = None, resume: bool = False, overwrite: bool = False,
              overrides: Mapping[str, Any] | None = None, seed: int | None = None,
              cm_per_unit: float | None = None, quality_frames: int | None = None,
              quality_seeds: int | None = None,
              time_budget: float | None = None, val: Any = None, test: Any = None,
              by: str | None = None, joints: Any = None, joint_map: Any = None,
              min_shared: float | None = None, callbacks: Sequence[Any] = (),
              verbose: Any = "auto") -> Run:
    """Train a zoo entry into a run directory with the paper's training protocol.

    Early stopping on validation MSE with the best weights restored (the paper trains "until the
    performance stopped showing any improvement"), the MotionQuality callback (``val_ijv``,
    ``val_mid``, ``val_energy`` in the history), atomic checkpoints every epoch, CSV history.

    Args:
        model: a zoo name, a YAML path or a config dict (None with ``resume``: the run's).
        out: the run directory (created).
        data: BVH files or a directory; or ``synthetic=True`` for the embedded synthetic data.
            Stored as absolute paths with a fingerprint of the files.
        synthetic: train on ``motionzoo.datasets.make_synthetic`` data written into the run.
        epochs: the most epochs to train in all (default 100; on resume the run's).
        patience: EarlyStopping patience (epochs without a lower ``val_loss``; default 5, on
            resume the run's).
        resume: continue the run in ``out`` from ``last.keras``, with its settings, normaliser
            and split. Settings given here must agree with the run's (``epochs``,
            ``patience`` and ``time_budget`` may change); differences raise RunError.
        overwrite: replace a trained run already in ``out`` (default: refuse).
        overrides: config overrides, e.g. ``{"units": 256}``.
        seed: data split and shuffling seed (default 0).
        cm_per_unit: centimetres per position unit of the data (default: unknown, metrics in the
            data's units; synthetic data: 1; CMU BVH: see docs).
        quality_frames, quality_seeds: size of the MotionQuality generation per epoch
            (default 60 frames from 8 seeds; on resume the run's: they are recorded in the run,
            and a different value is refused like any other setting).
        time_budget: stop once this many seconds have passed, between epochs only: after an
            epoch, training stops when the next epoch would not finish within the budget (judged
            by the slowest epoch so far), so no epoch is ever cut short and every epoch in
            ``history.csv`` is a whole one (the first epoch always runs to its end).
        val, test: held-out sizes (see :func:`make_splits`).
        by: split ``"window"`` (default) or ``"file"``.
        joints: ``"shared"`` to keep the joints all files share by name, or a list of names.
        joint_map: rename each file's joints first: ``"auto"``, a built-in family, a YAML file
            or a dict (see :mod:`motionzoo.data.joint_map`); the run records the map itself.
        min_shared: ``joints="shared"`` refuses to keep fewer than this fraction of the largest
            skeleton's joints (default 0.5).
        callbacks: extra Keras callbacks, run after motionzoo's own.
        verbose: Keras' meaning: 0 silent, 1 progress bars (reading the files, each epoch),
            2 one line per stage and epoch; ``"auto"`` (default) 1, with a bar for the files
            only when reading takes a while. Bars are drawn only on a terminal: with stdout
            redirected, 1 is 2.

    Returns:
        The trained :class:`Run`; its model is the best of the whole run.

    Raises:
        RunError: the directory is unwritable or in use, holds a run (without ``resume`` or
            ``overwrite``), data are missing or changed, settings differ on resume, or a run
            file is missing or corrupt.
        TrainingDiverged: the loss became NaN; ``last.keras`` keeps the last good epoch.
        TrainingInterrupted: Ctrl-C; the message says what the directory holds.
        motionzoo.distributed.DistributedError: data-parallel only: another process of the run
            failed or was lost.

    Data-parallel training: started by ``torchrun`` (or ``motionzoo train --devices N``), every
    process calls this function with the same arguments; it joins the process group
    (:func:`motionzoo.distributed.setup`). Rank 0 plans the run, reads the data, writes the
    run directory (it alone) and sends the plan, the normaliser and the weights to the others;
    each process then trains on its shard of every batch (``batch_size`` is the global batch
    and must be divisible by the number of processes). Validation runs on every process over
    all the validation windows (Keras sums the metrics over the processes, so ``val_loss`` is
    the same mean); MotionQuality runs on rank 0 and its figures are sent to the others, so
    EarlyStopping decides alike everywhere. The data must be at the same path on every
    machine; the run directory only on rank 0's (other processes read nothing from it, except
    the synthetic data, which they find there or write into their own copy of ``out``).
    On processes other than rank 0 the returned Run has the trained model but no metrics.
    """
    directory = Path(out)
    if resume and overwrite:
        raise RunError("pass either resume (continue the run) or overwrite (replace it), not both")
    for name, value, least in (("epochs", epochs, 1), ("patience", patience, 0),
                               ("quality_frames", quality_frames, 2),
                               ("quality_seeds", quality_seeds, 0)):
        if value is not None and (_whole(value) is None or value < least):
            raise RunError(f"{name} must be a whole number >= {least}, found {value!r}")
    if cm_per_unit is not None:
        cm_per_unit = _check_positive("cm_per_unit", cm_per_unit)
    if time_budget is not None:
        _check_positive("time_budget", time_budget)
    try:
        resolve_verbose(verbose)
    except ValueError as error:
        raise RunError(str(error)) from None
    here = distributed.setup()
    if here.rank > 0:   # rank 0 writes the run; this process trains its shard
        return _train_follower(directory, here, time_budget=time_budget, callbacks=callbacks)
    handshake = _Handshake()
    try:
        check_writable(directory)
        lock = RunLock(directory).acquire()
    except BaseException as error:
        handshake.fail(error)
        raise
    try:
        return _train_locked(model, directory, handshake, data=data, synthetic=synthetic,
                             epochs=epochs, patience=patience, resume=resume, overwrite=overwrite,
                             overrides=dict(overrides or {}), seed=seed, cm_per_unit=cm_per_unit,
                             quality_frames=None if quality_frames is None else int(quality_frames),
                             quality_seeds=None if quality_seeds is None else int(quality_seeds),
                             time_budget=time_budget, val=val, test=test, by=by, joints=joints,
                             joint_map=_joint_map_config(joint_map), min_shared=min_shared,
                             callbacks=callbacks, verbose=verbose)
    finally:
        lock.release()


def _joint_map_config(joint_map: Any) -> Any:
    """What a run records of ``joint_map``: a built-in map's name, or the mapping itself (a
    YAML file is read now, so the run does not depend on it later)."""
    from motionzoo.data.joint_map import resolve_joint_map

    resolved = resolve_joint_map(joint_map)
    return None if resolved is None else resolved.config


def _motion_quality(val_ds, n_frames: int, n_seeds: int):
    """MotionQuality on the validation windows, with a shorter real continuation when the
    validation takes are too short for ``n_frames`` of it; None when even that is impossible."""
    from motionzoo.callbacks import MotionQuality

    if val_ds is None or not val_ds.n_windows or n_seeds <= 0:
        return None
    error = None
    for truth in dict.fromkeys((n_frames, min(n_frames, 30))):
        try:
            quality = MotionQuality(val_ds, n_frames=n_frames, n_seeds=n_seeds, truth_frames=truth)
            quality._prepare()   # draws the seeds now: fails here, not mid-training
            return quality
        except ValueError as err:  # validation takes shorter than the horizon
            error = err
    print(f"motionzoo: MotionQuality disabled: {error}")
    return None


@dataclass
class _Plan:
    """What a training does, settled before the data are read: step 1 of :func:`train_run`.

    Attributes:
        config: the resolved zoo config (overrides applied).
        training: how the run is trained (what ``config.yaml`` records under ``training``).
        source: the data (absolute paths).
        epochs, patience: the most epochs in all, EarlyStopping's patience.
        normalizer: a resumed run's fitted Normalizer (None: fit one on the training split).
        epochs_done: epochs already finished (resume).
        state: the resumed run's ``state.json`` (None for a new run).
        place: where the run's files are written (a staging folder while ``overwrite``
            replaces a run; see :class:`_Place`).
    """

    config: dict
    training: dict
    source: Any
    epochs: int
    patience: int
    normalizer: Any = None
    epochs_done: int = 0
    state: dict | None = None
    place: _Place | None = None
    digests: dict = field(default_factory=dict)   # content hash per data file (splits.json)
    splits: dict | None = None                      # the split record (splits.json)


def _check_model_argument(model: Any) -> None:
    """Refuse YAML alias bombs and mistyped string fields before the registry reads ``model``."""
    if isinstance(model, (str, os.PathLike)) and str(model).endswith((".yaml", ".yml")) \
            and Path(model).is_file():
        try:  # aliases first: the registry's plain safe_load would expand a bomb
            _check_strings(load_yaml(Path(model).read_text(encoding="utf-8")), str(model))
        except yaml.YAMLError as error:
            raise RunError(f"{model}: not a valid config: {yaml_error_summary(error)}") from None
    elif isinstance(model, Mapping):
        _check_strings(model, "config dict")


def _plan_new(model: Any, directory: Path, *, data, synthetic, epochs, patience, overwrite,
              overrides, seed, cm_per_unit, val, test, by, joints, joint_map=None,
              min_shared=None, quality_frames=None, quality_seeds=None) -> _Plan:
    """Resolve the config and settings of a new run.

    Everything is checked before anything is written: with ``overwrite`` the new run is staged
    beside the old one (:class:`_Place`), which stays intact until the first epoch finishes.
    """
    found = [n for n in _TRAINED_FILES if (directory / n).exists()]
    if found and not overwrite:
        raise RunError(f"{directory} already holds a trained run ({', '.join(found)}); "
                       f"pass --resume to continue it or --overwrite to replace it")
    if model is None:
        raise RunError("train_run: pass the model (a zoo name, YAML path or config)")
    _check_model_argument(model)
    base = resolve_config(model)
    check_config(base, str(model) if not isinstance(model, Mapping) else "config dict")
    config = apply_overrides(base, overrides)
    check_config(config, f"config {config['name']!r}", overrides)
    epochs = int(epochs if epochs is not None else _DEFAULT_EPOCHS)
    patience = int(patience if patience is not None else _DEFAULT_PATIENCE)
    seed = int(seed if seed is not None else 0)
    if by not in (None, "window", "file"):
        raise RunError(f"by (--split-by) must be 'window' or 'file', found {by!r}")
    digests: dict = {}
    if not synthetic:   # checks the data (and writes nothing) before the run is staged
        source, data_info = _data_source(data, False, _Place(directory), seed, digests)
    place = _Place.for_new_run(directory, overwrite)
    if synthetic:
        try:
            source, data_info = _data_source(data, True, place, seed, digests)
        except BaseException:
            place.discard()
            raise
    training = {"source": source, "seed": seed, "val": val, "test": test,
                "by": by or "window", "joints": joints, "joint_map": joint_map,
                "min_shared": min_shared,
                # unknown unless given; the synthetic data are in cm
                "cm_per_unit": 1.0 if cm_per_unit is None and synthetic else cm_per_unit,
                "epochs": epochs, "patience": patience, "overrides": overrides,
                "quality_frames": _QUALITY_DEFAULTS["quality_frames"] if quality_frames is None
                else quality_frames,
                "quality_seeds": _QUALITY_DEFAULTS["quality_seeds"] if quality_seeds is None
                else quality_seeds, **data_info}
    return _Plan(config, training, source, epochs, patience, place=place, digests=digests)


def _plan_resume(model: Any, directory: Path, *, data, synthetic, epochs, patience, overrides,
                 seed, cm_per_unit, val, test, by, joints, joint_map=None,
                 min_shared=None, quality_frames=None, quality_seeds=None) -> _Plan:
    """Read a run's settings back and refuse a resume that asks for different ones."""
    if not (directory / RUN_CONFIG).is_file():
        raise RunError(f"cannot resume {directory}: it holds no run ({RUN_CONFIG} is "
                       f"missing); train without --resume first")
    config, training = _read_run_config(directory)
    training = {**_QUALITY_DEFAULTS, **training}   # a run from before they were recorded
    diffs = _resume_differences(
        directory, config, training, model=model, overrides=overrides, data=data,
        synthetic=synthetic,
        settings={"seed": seed, "cm_per_unit": cm_per_unit, "val": val, "test": test,
                  "by": by, "joints": joints, "joint_map": joint_map, "min_shared": min_shared,
                  "quality_frames": quality_frames, "quality_seeds": quality_seeds})
    if diffs:
        raise RunError(f"cannot resume {directory} with different settings: "
                       + "; ".join(diffs) + ". Resume with the run's own settings "
                       "(leave them out), or train a new run (another --out, or "
                       "--overwrite)")
    if not (directory / LAST_MODEL).is_file():
        raise RunError(f"cannot resume {directory}: no epoch finished, so there is no "
                       f"{LAST_MODEL}; train again without --resume")
    state = _read_state(directory)
    if state is None:
        raise RunError(f"cannot resume {directory}: {directory / STATE} is missing, so the "
                       f"number of finished epochs is unknown")
    if not (directory / HISTORY).is_file():
        raise RunError(f"cannot resume {directory}: {directory / HISTORY} is missing, so the "
                       f"figures of the finished epochs (EarlyStopping's best, metrics.json) are "
                       f"unknown; restore the file, or train a new run (--overwrite)")
    training = dict(training)
    epochs = int(epochs if epochs is not None else training.get("epochs", _DEFAULT_EPOCHS))
    patience = int(patience if patience is not None
                   else training.get("patience", _DEFAULT_PATIENCE))
    training["epochs"], training["patience"] = epochs, patience
    digests: dict = {}
    source = _run_source(directory, training, digests)
    if not (directory / NORMALIZER).is_file():
        raise RunError(f"cannot resume {directory}: {directory / NORMALIZER} is missing "
                       f"(refitting it would change the units the model was trained in)")
    normalizer = _load_normalizer(directory / NORMALIZER)
    return _Plan(config, training, source, epochs, patience, normalizer,
                 int(state["epochs_done"]), state, _Place(directory), digests)


def _plan_splits(plan: _Plan, verbose: Any = "auto"):
    """Step 2: the train / validation / test MotionSequences and their window counts."""
    train_ds, val_ds, test_ds = make_splits(
        plan.config, plan.source, normalizer=plan.normalizer, verbose=verbose,
        **{k: plan.training[k] for k in SPLIT_FIELDS if k in plan.training})
    if train_ds.n_windows == 0:
        raise RunError(f"no training windows: the data have fewer than window+1 = "
                       f"{train_ds.window + 1} frames per file")
    processes = distributed.world().size
    if train_ds.batch_size % processes:
        b = train_ds.batch_size
        raise RunError(f"data.batch_size {b} is not divisible by the {processes} processes of the "
                       f"run: each process reads batch_size / {processes} windows of every batch; "
                       f"pass batch_size={processes * max(1, round(b / processes))} (or another "
                       f"multiple of {processes})")
    windows = {"train": train_ds.n_windows, "val": val_ds.n_windows if val_ds else 0,
               "test": test_ds.n_windows if test_ds else 0}
    if distributed.world().rank == 0:   # rank 0 records and reports the split
        parts = {"train": train_ds, "val": val_ds, "test": test_ds}
        plan.splits = _split_file(plan, parts)
        for line in _small_data_warnings(plan, parts):
            warnings.warn(line, stacklevel=5)
    return train_ds, val_ds, test_ds, windows


def _split_file(plan: _Plan, parts: Mapping[str, Any]) -> dict:
    """``splits.json``: how the run's data were split, file by file (see
    :func:`motionzoo.data.splits.split_record`), with the files named as ``config.yaml``
    records them (the run directory's synthetic data, also while the run is staged)."""
    from motionzoo.data.splits import split_record

    read, recorded = plan.source, plan.training.get("source")
    labels = {}
    if isinstance(read, list) and isinstance(recorded, list) and len(read) == len(recorded):
        labels = {str(Path(a)): str(b) for a, b in zip(read, recorded)}
    first = next((s for s in parts.values() if s is not None), None)
    return {"format": "motionzoo.splits/1", "by": plan.training.get("by") or "window",
            "seed": plan.training.get("seed"), "window": getattr(first, "window", None),
            "step": getattr(first, "step", None),
            "frames": "[start, stop) frame ranges per file that the part's windows and their "
                      "targets cover",
            **split_record(parts, labels=labels, digests=plan.digests)}


def _small_data_warnings(plan: _Plan, parts: Mapping[str, Any]) -> list[str]:
    """A corpus too small for the recipe (its training split has fewer than
    ``MIN_BATCHES`` batches), then the held-out parts that are small or from one file."""
    from motionzoo.data.splits import MIN_BATCHES, split_warnings

    train = parts["train"]
    lines = []
    if len(train) < MIN_BATCHES:
        name, bs = plan.config.get("name"), train.batch_size
        total = sum(s.n_windows for s in parts.values() if s is not None)
        n_files = len(train.files)
        lines.append(
            f"the data are too small to train {name} on: {n_files} file{'s' if n_files != 1 else ''} "
            f"make {total} windows of {train.window} frames (step {train.step}), {train.n_windows} "
            f"for training: {len(train)} batch{'es' if len(train) != 1 else ''} of {bs} per epoch; "
            f"the recipe needs at least {MIN_BATCHES} batches ({MIN_BATCHES * bs} training windows)"
            f"{_recipe_reference(name)}. Add takes, or pass step= (smaller: more windows) or "
            f"batch_size= (smaller batches)")
    lines += [line for line in split_warnings(parts) if not line.startswith("the training split has")]
    return lines


def _recipe_reference(name: Any) -> str:
    """What the entry's shipped preset was trained on, when there is one."""
    try:
        # the card read as package data: importing motionzoo.presets here would be a cycle
        # (presets loads runs)
        card = importlib.resources.files("motionzoo") / "presets" / str(name) / "card.json"
        if not card.is_file():
            return ""
        training = json.loads(card.read_text(encoding="utf-8")).get("training", {})
        windows, files = (training.get("windows") or {}).get("train"), \
            (training.get("fingerprint") or {}).get("files")
    except Exception:  # noqa: BLE001 - a reference only; never stop a training for it
        return ""
    if not windows:
        return ""
    return f"; its preset was trained on {windows:,} windows" + (f" from {files} takes" if files else "")


def _start_run(directory: Path, plan: _Plan, train_ds: Any,
               windows: dict) -> tuple[keras.Model, list[dict]]:
    """Step 3 of a new run: build the model and write the run's artefacts (normaliser,
    skeleton, config.yaml, splits.json) before the first epoch, into the run's place (the
    staging folder while ``overwrite`` replaces a run)."""
    directory = plan.place.directory if plan.place is not None else directory
    # the run's seed also fixes the initial weights and the training schemes' noise
    keras.utils.set_random_seed(int(plan.training.get("seed") or 0))
    net = build(plan.config, dataset=train_ds)
    # model.keras / last.keras carry what generation needs (normaliser, skeleton, ...)
    _attach_conventions(net, train_ds, plan.config)
    normalizer = train_ds.normalizer
    if normalizer is not None:
        if not (np.isfinite(normalizer.mean_).all() and np.isfinite(normalizer.scale_).all()):
            raise RunError("the fitted normaliser is not finite: the data hold values "
                           "too large for float32")
        normalizer.save(directory / NORMALIZER)
    if train_ds.skeleton is not None:
        _write_skeleton(directory / SKELETON, train_ds.skeleton, train_ds.fps)
    plan.training["windows"] = windows
    if plan.splits is not None:
        _write_json(directory / SPLITS, plan.splits)
    with atomic_open(directory / RUN_CONFIG, "w") as handle:
        handle.write(dump_yaml({"config": plan.config, "training": plan.training}))
    return net, []


def _continue_run(directory: Path, plan: _Plan, train_ds: Any,
                  windows: dict) -> tuple[keras.Model, list[dict]]:
    """Step 3 of a resume: load ``last.keras``, check it against ``state.json`` and drop the
    history rows of unfinished epochs (``plan.epochs_done`` and ``plan.state`` may move on by
    one epoch when a crash fell between the checkpoint's writes).

    Returns:
        ``(model, history rows kept)``.
    """
    if plan.training.get("windows") not in (None, windows):
        raise RunError(f"cannot resume {directory}: the split has {windows} windows where "
                       f"the run recorded {plan.training['windows']}")
    if plan.splits is not None and not (directory / SPLITS).is_file():
        _write_json(directory / SPLITS, plan.splits)   # a run from before splits were recorded
    net = _load_model(directory / LAST_MODEL)
    _attach_conventions(net, train_ds, plan.config)   # runs saved before models carried them
    saved_iterations, loaded = plan.state.get("iterations"), _iterations(net)
    if saved_iterations is not None and loaded is not None and loaded != saved_iterations:
        # last.keras was written, state.json not (a crash between the two writes): the
        # history row of that epoch came first, so last.keras holds epoch epochs_done + 1
        done, state_path = plan.epochs_done, directory / STATE
        rows = _read_history(directory / HISTORY)
        if loaded > saved_iterations and any(r.get("epoch") == done for r in rows):
            warnings.warn(f"{state_path} was not updated after epoch {done + 1} "
                          f"(interrupted between writes); {LAST_MODEL} and {HISTORY} "
                          f"hold it, so the run resumes after epoch {done + 1}",
                          stacklevel=4)
            plan.epochs_done, plan.state = done + 1, {"stopped_early": False}
            _settle_pending_best(directory, None, recovered=done + 1)
        else:
            raise RunError(f"cannot resume {directory}: {LAST_MODEL} has {loaded} "
                           f"optimizer steps but {state_path} records {saved_iterations}; "
                           f"the checkpoint and the state are out of step")
    else:   # a crash between state.json and the rename, or before state.json
        _settle_pending_best(directory, plan.state)
    return net, _truncate_history(directory / HISTORY, plan.epochs_done)


def _choose_monitor(net: Any, val_ds: Any, quality: Any) -> str:
    """``val_loss`` (``loss`` without validation windows), or the quantity the model's
    training scheme asks to monitor when MotionQuality can give it."""
    monitor = "val_loss" if val_ds is not None and val_ds.n_windows else "loss"
    wanted = getattr(getattr(net, "training_scheme", None), "monitor", "val_loss")
    if wanted != "val_loss" and monitor == "val_loss" and net.trainable_weights:
        if quality is None:
            print(f"motionzoo: cannot monitor {wanted} without MotionQuality; monitoring val_loss")
        else:
            monitor = wanted
    return monitor


def _nothing_to_train(plan: _Plan, progress: Mapping, monitor: str) -> str | None:
    """Why a resumed run has nothing left to train, or None."""
    done, epochs = plan.epochs_done, plan.epochs
    if done >= epochs:
        return (f"it already finished {done} of {epochs} epochs (pass a larger epochs to train "
                f"longer)")
    if plan.state.get("stopped_early") and progress["wait"] >= plan.patience:
        return (f"it stopped early: {monitor} has not improved for {progress['wait']} epochs "
                f"(pass a larger patience to train on)")
    return None


def _repair_best(directory: Path, plan: _Plan, net: keras.Model, history: list[dict],
                 progress: Mapping, monitor: str) -> tuple[dict, list | None]:
    """A resumed run's best model: its weights, for EarlyStopping to restore.

    When ``state.json`` names a best epoch but ``model.keras`` is missing or unreadable, the
    state is made true instead: ``model.keras`` is rewritten from ``last.keras`` (``net``),
    which becomes the run's best (its epoch, its ``monitor`` value, wait 0), and ``state.json``
    and ``metrics.json`` say so, with a warning naming the lost epoch.

    Returns:
        ``(progress, best weights or None)``.
    """
    progress = dict(progress)
    if progress.get("best") is None:
        return progress, None
    best = directory / BEST_MODEL
    try:
        if not best.is_file():
            raise RunError(f"{best} is missing")
        return progress, _load_model(best).get_weights()
    except RunError as error:
        problem = str(error)
    done = plan.epochs_done
    row = next((r for r in history if r.get("epoch") == done - 1), {})
    value = float(row.get(monitor, math.nan))
    with atomic_path(best, suffix=".keras") as tmp:
        shutil.copyfile(directory / LAST_MODEL, tmp)
    lost = progress["best_epoch"]
    progress = {"best": value, "best_epoch": done - 1, "wait": 0} if math.isfinite(value) else \
        {"best": None, "best_epoch": None, "wait": 0}
    checkpoint = _Checkpoint(directory, monitor, done, value if math.isfinite(value) else math.inf,
                             done - 1)
    checkpoint.set_model(net)
    plan.state = checkpoint.state(completed=bool(plan.state.get("completed")))
    _write_json(directory / STATE, plan.state)
    _write_json(directory / METRICS, _kept_metrics(history, done - 1, done, monitor))
    warnings.warn(f"{problem}; rewrote it from {LAST_MODEL} (epoch {done}), which is now the run's "
                  f"best (kept_epoch {done} in {STATE}); the previous best, epoch {int(lost) + 1}, "
                  f"is lost", stacklevel=4)
    return progress, net.get_weights()


def _fit_callbacks(directory: Path, plan: _Plan, *, resume: bool, monitor: str, progress: Mapping,
                   quality: Any, time_budget: float | None, callbacks: Sequence[Any],
                   seed_weights: list | None = None):
    """Step 4: motionzoo's callbacks in their order, then the caller's (``seed_weights``: the
    resumed run's best weights, for EarlyStopping to restore).

    Returns:
        ``(callbacks, stopper, checkpoint)``.
    """
    fit_callbacks: list[keras.callbacks.Callback] = [quality] if quality is not None else []
    stopper = _ResumableEarlyStopping(monitor=monitor, patience=plan.patience, mode="min",
                                      restore_best_weights=True,
                                      seed={**progress, "weights": seed_weights})
    checkpoint = _Checkpoint(directory, monitor, plan.epochs_done,
                             progress["best"] if progress["best"] is not None else math.inf,
                             progress["best_epoch"] if progress["best_epoch"] is not None else -1,
                             place=plan.place)
    fit_callbacks += [
        TrainingSchedule(),
        stopper,
        _HistoryCSV(directory / HISTORY, append=resume, place=plan.place),
        checkpoint,  # after the history: state.json is the last write of an epoch
    ]
    if time_budget is not None:
        fit_callbacks.append(_TimeBudget(time_budget))
    fit_callbacks += list(callbacks)
    if distributed.world().size > 1:
        # rank 0's epoch logs (MotionQuality's figures) reach the others before EarlyStopping
        # reads them; any process's stop_training stops all of them at the same step
        fit_callbacks.insert(1 if quality is not None else 0, distributed.SyncLogs())
        fit_callbacks.append(distributed.SyncStop())
    return fit_callbacks, stopper, checkpoint


def _finish_run(directory: Path, plan: _Plan, net: keras.Model, train_ds: Any, *, resume: bool,
                stopper: Any, checkpoint: _Checkpoint) -> Run:
    """Step 6: refuse a diverged run, else write metrics.json and the final state.json."""
    epochs_done = checkpoint.epochs_done
    kept_previous = plan.place is not None and plan.place.pending
    if checkpoint.nan:
        if kept_previous:
            saved = f"no epoch finished, so {directory} still holds the previous run, unchanged"
        elif epochs_done and (directory / LAST_MODEL).is_file():
            saved = (f"the last good checkpoint is {directory / LAST_MODEL} (epoch "
                     f"{epochs_done})")
        else:
            saved = "no epoch finished, so no checkpoint was saved"
        raise TrainingDiverged(f"training of {plan.config['name']} stopped: the loss became NaN "
                               f"or infinite in epoch {epochs_done + 1}. Lower the learning "
                               f"rate (learning_rate=...) or check the data for huge values; "
                               f"{saved}")
    if kept_previous:
        raise RunError(f"training of {plan.config['name']} stopped before its first epoch finished: "
                       f"nothing was saved, and {directory} still holds the previous run, unchanged")
    # model.keras was written by the checkpoint whenever the monitor improved, so it already is
    # the best of the whole run; the weights EarlyStopping restored into `net` are the same.
    metrics = _kept_metrics(_read_history(directory / HISTORY), checkpoint.best_epoch,
                            epochs_done, checkpoint.monitor)
    _write_json(directory / METRICS, metrics)
    _write_json(directory / STATE, checkpoint.state(completed=True,
                                                    stopped_early=bool(stopper.stopped_epoch)))
    if resume:
        _rewrite_training(directory, plan.config, plan.training)
    return Run(directory, plan.config, net, train_ds.normalizer, train_ds.skeleton, metrics,
               plan.training, trained_epochs=epochs_done - checkpoint.first_epoch)


def _kept_metrics(history: list[dict], best_epoch: int, epochs_done: int, monitor: str) -> dict:
    """metrics.json: the validation figures of the epoch kept in model.keras (1-based, as the
    console counts), and those of the last epoch (last.keras) separately."""
    rows = {int(r["epoch"]): r for r in history if math.isfinite(r.get("epoch", math.nan))}

    def figures(epoch: int) -> dict:
        return {k: v for k, v in rows.get(epoch, {}).items() if k.startswith("val_")}

    kept = best_epoch if best_epoch is not None and best_epoch >= 0 else epochs_done - 1
    return {**figures(kept), "epochs": epochs_done, "kept_epoch": kept + 1, "monitor": monitor,
            "last_epoch": {"epoch": epochs_done, **figures(epochs_done - 1)}}


def _train_locked(model, directory: Path, handshake: "_Handshake", *, resume, overwrite,
                  time_budget, callbacks, verbose, **settings) -> Run:
    """The steps of :func:`train_run` once the directory is locked: plan (resolve the config
    and settings), splits, run artefacts (or the resumed checkpoint), callbacks, fit, finish."""
    plan: _Plan | None = None
    started, checkpoint, progress = False, None, {"best": None, "best_epoch": None}
    here = distributed.world()
    try:
        try:
            if resume:
                plan = _plan_resume(model, directory, **settings)
            else:
                plan = _plan_new(model, directory, overwrite=overwrite, **settings)
            # Keras' meaning (0 silent, 1 bars, 2 a line per epoch); never bars into a file
            fit_verbose = resolve_verbose(verbose)
            train_ds, val_ds, _, windows = _plan_splits(
                plan, verbose if verbose == "auto" else fit_verbose)   # "auto": a bar for long reads
            net, history = (_continue_run if resume else _start_run)(directory, plan, train_ds, windows)
            quality = _motion_quality(val_ds, int(plan.training["quality_frames"]),
                                      int(plan.training["quality_seeds"]))
            monitor = _choose_monitor(net, val_ds, quality)
            progress = _progress(plan.state, history, plan.epochs_done, monitor) if resume else \
                {"best": None, "best_epoch": None, "wait": 0}
            best_weights = None
            if resume:
                progress, best_weights = _repair_best(directory, plan, net, history, progress,
                                                      monitor)
            if not net.trainable_weights:
                # nothing to learn (zero_velocity); one epoch records the figures
                plan.epochs = plan.epochs_done + 1
            if resume:
                reason = _nothing_to_train(plan, progress, monitor)
                if reason is not None:
                    print(f"motionzoo: nothing to train in {directory}: {reason}")
                    handshake.send({"done": reason})
                    run = load_run(directory)
                    run.trained_epochs = 0
                    return run
            if here.size > 1 and not net.trainable_weights:
                raise RunError(f"{plan.config['name']} has no weights to train; run it in one process "
                               f"(without --devices / torchrun)")
            fit_callbacks, stopper, checkpoint = _fit_callbacks(
                directory, plan, resume=resume, monitor=monitor, progress=progress, quality=quality,
                time_budget=time_budget, callbacks=callbacks, seed_weights=best_weights)
            if here.size > 1:
                handshake.send(_plan_message(plan, net, train_ds, windows, monitor, progress, stopper))
                _reseed_for_rank(plan, here)
                train_ds = train_ds.sharded(here.rank, here.size)
            started = True
            with distributed.peer_errors(f"{directory / LAST_MODEL} holds the last finished epoch; "
                                         f"continue with --resume"):
                net.fit(train_ds, validation_data=val_ds if val_ds is not None and val_ds.n_windows
                        else None, epochs=plan.epochs, initial_epoch=plan.epochs_done,
                        callbacks=fit_callbacks, verbose=fit_verbose)
        except BaseException as error:
            handshake.fail(error)   # the other processes wait for the plan: tell them why not
            if not isinstance(error, KeyboardInterrupt):
                raise
            interrupt = error
            if isinstance(interrupt, TrainingInterrupted):
                raise
            if checkpoint is not None:
                done, best_epoch = checkpoint.epochs_done, checkpoint.best_epoch
            else:
                done, best_epoch = (plan.epochs_done if plan is not None else 0), progress.get("best_epoch")
            raise _interrupted(directory, done, best_epoch if best_epoch is not None and best_epoch >= 0
                               else None, started=started,
                               in_epoch=checkpoint is not None and checkpoint.in_epoch,
                               previous_kept=plan is not None and plan.place is not None
                               and plan.place.pending) from None
        return _finish_run(directory, plan, net, train_ds, resume=resume, stopper=stopper,
                           checkpoint=checkpoint)
    finally:
        if plan is not None and plan.place is not None:
            plan.place.discard()   # a staged run that never replaced the old one


class _Handshake:
    """Rank 0's one message to the other processes before training: the plan, or why not."""

    def __init__(self):
        self.sent = distributed.world().size == 1   # one process: nobody to tell

    def send(self, message: dict) -> None:
        if not self.sent:
            self.sent = True
            distributed.broadcast_object(message)

    def fail(self, error: BaseException) -> None:
        if not self.sent:
            detail = str(error) or type(error).__name__
            if isinstance(error, KeyboardInterrupt):
                detail = "interrupted (Ctrl-C)"
            try:
                self.send({"error": " ".join(detail.split())[:500]})
            except Exception:  # noqa: BLE001 - the group itself may be gone; the error stands
                pass


def _plan_message(plan: _Plan, net: keras.Model, train_ds: Any, windows: dict, monitor: str,
                  progress: Mapping, stopper: Any) -> dict:
    """What the other processes need to train exactly like rank 0: no file is read there."""
    optimizer = getattr(net, "optimizer", None)
    staged = plan.place.staging if plan.place is not None else None
    return {"config": plan.config, "training": plan.training, "epochs": plan.epochs,
            # where rank 0 wrote the synthetic data while --overwrite stages the run
            "files_dir": None if staged is None else str(staged),
            "patience": plan.patience, "epochs_done": plan.epochs_done, "state": plan.state,
            "windows": windows, "monitor": monitor, "progress": dict(progress),
            "normalizer": train_ds.normalizer, "weights": net.get_weights(),
            "optimizer": [np.asarray(v.numpy()) for v in optimizer.variables] if optimizer else [],
            "best_weights": stopper._seed.get("weights")}


def _reseed_for_rank(plan: _Plan, here: Any) -> None:
    """Per-process noise (training schemes' input noise, dropout) once the weights are equal:
    with one seed every process would draw the same noise for different windows."""
    keras.utils.set_random_seed(int(plan.training.get("seed") or 0) + 7919 * here.rank)


def _train_follower(directory: Path, here: Any, *, time_budget: float | None,
                    callbacks: Sequence[Any]) -> Run | None:
    """A data-parallel process other than rank 0: train its shard with rank 0's plan.

    Writes nothing into ``directory``; returns None when rank 0 found nothing to train.
    """
    message = distributed.broadcast_object(None)
    if "error" in message:
        raise distributed.PeerStopped(f"process {here.rank} of {here.size}: rank 0 stopped before "
                                      f"training: {message['error']}")
    if "done" in message:
        return None
    plan = _Plan(message["config"], dict(message["training"]), None, message["epochs"],
                 message["patience"], message["normalizer"], message["epochs_done"],
                 message["state"])
    staged = message.get("files_dir")
    files = Path(staged) if staged and (Path(staged) / SYNTHETIC_DATA).is_dir() else directory
    if plan.training.get("synthetic") and not (files / SYNTHETIC_DATA).is_dir():
        # another machine, without rank 0's run directory: the same takes (deterministic from
        # the seed; _run_source checks their fingerprint against rank 0's)
        from motionzoo.datasets import make_synthetic

        make_synthetic(files / SYNTHETIC_DATA, seed=int(plan.training.get("seed") or 0))
    plan.source = _run_source(files, plan.training)
    train_ds, val_ds, _, windows = _plan_splits(plan, 0)   # rank 0 reports the reading
    if windows != message["windows"]:
        raise distributed.DistributedError(
            f"process {here.rank} of {here.size}: the data split here has {windows} windows, rank "
            f"0's has {message['windows']}: the data differ between the machines")
    keras.utils.set_random_seed(int(plan.training.get("seed") or 0))
    net = build(plan.config, dataset=train_ds)
    _attach_conventions(net, train_ds, plan.config)
    _receive_state(net, message, here)
    _reseed_for_rank(plan, here)
    progress = message["progress"]
    stopper = _ResumableEarlyStopping(monitor=message["monitor"], patience=plan.patience,
                                      mode="min", restore_best_weights=True,
                                      seed={**progress, "weights": message["best_weights"]})
    fit_callbacks: list[keras.callbacks.Callback] = [distributed.SyncLogs(), TrainingSchedule(),
                                                      stopper]
    if time_budget is not None:
        fit_callbacks.append(_TimeBudget(time_budget))
    fit_callbacks += [*callbacks, distributed.SyncStop()]
    with distributed.peer_errors("rank 0's run directory holds the last finished epoch"):
        net.fit(train_ds.sharded(here.rank, here.size),
                validation_data=val_ds if val_ds is not None and val_ds.n_windows else None,
                epochs=plan.epochs, initial_epoch=plan.epochs_done, callbacks=fit_callbacks,
                verbose=0)
    return Run(directory, plan.config, net, train_ds.normalizer, train_ds.skeleton, {},
               plan.training)


def _receive_state(net: keras.Model, message: Mapping, here: Any) -> None:
    """Rank 0's weights and optimizer state (a resumed run's included) into ``net``."""
    weights, slots = message["weights"], message["optimizer"]
    optimizer = getattr(net, "optimizer", None)
    variables = list(optimizer.variables) if optimizer is not None else []
    if len(weights) != len(net.get_weights()) or len(slots) != len(variables):
        raise distributed.DistributedError(
            f"process {here.rank} of {here.size}: the model built here has "
            f"{len(net.get_weights())} weights and {len(variables)} optimizer variables, rank "
            f"0's has {len(weights)} and {len(slots)}")
    net.set_weights(weights)
    for variable, value in zip(variables, slots):
        variable.assign(value)


def _attach_conventions(net: Any, dataset: Any, config: Mapping) -> None:
    """Give a zoo model the conventions of the data it is trained on (saved with it)."""
    from motionzoo.conventions import Conventions

    if hasattr(type(net), "conventions"):
        net.conventions = Conventions.from_dataset(dataset, config)


def _run_conventions(directory: Path, config: Mapping, training: Mapping, normalizer: Any,
                     skeleton: Any, skeleton_fps: float | None) -> Any:
    """Conventions rebuilt from a run directory's files (for models saved without them)."""
    from motionzoo.conventions import Conventions

    data = config.get("data", {})
    name = data.get("representation", "global")
    if name != "global" and skeleton is None:
        raise RunError(f"{directory}: representation {name!r} needs {SKELETON}, which is missing")
    return Conventions(normalizer=normalizer, skeleton=skeleton,
                       fps=data.get("fps") or skeleton_fps, window=data.get("window", 200),
                       representation=name, cm_per_unit=training.get("cm_per_unit"))


def _rewrite_training(directory: Path, config: Mapping, training: Mapping) -> None:
    """Record the epochs and patience a resume trained with."""
    with atomic_open(directory / RUN_CONFIG, "w") as handle:
        handle.write(dump_yaml({"config": dict(config), "training": dict(training)}))


def _write_skeleton(path: Path, skeleton: Any, fps: float) -> None:
    from motionzoo.bvh import Motion, write_bvh

    rest = np.zeros((1, skeleton.n_channels))
    write_bvh(path, Motion(skeleton, rest, 1.0 / float(fps or 120.0)))


def load_run(directory: str | os.PathLike) -> Run:
    """Load a run directory written by :func:`train_run`.

    ``model.keras`` (the best) is loaded; when it is missing or unreadable ``last.keras`` is,
    with a warning saying so. The model carries its conventions (``run.model.conventions``:
    normaliser, skeleton, fps, window, representation, cm per unit); for a run saved before
    models carried them they are rebuilt from the run's files. An unreadable ``metrics.json`` is
    ignored with a warning.

    Raises:
        RunError: the directory, its config or both models are missing or corrupt (the
            message names the file).
    """
    from motionzoo.bvh import read_bvh

    directory = Path(directory)
    if not directory.is_dir():
        raise RunError(f"run directory {directory} does not exist")
    best, last = directory / BEST_MODEL, directory / LAST_MODEL
    try:
        # a crash between state.json and the rename left the kept epoch under its pending name
        best = _pending_best(directory, _read_state(directory)) or best
    except RunError:
        pass   # a corrupt state.json does not block loading the model
    if not best.is_file() and not last.is_file():
        raise RunError(f"{directory} is not a trained run: no {BEST_MODEL} or {LAST_MODEL} in it")
    config, training = _read_run_config(directory)
    normalizer = _load_normalizer(directory / NORMALIZER) if (directory / NORMALIZER).is_file() \
        else None
    skeleton_motion = read_bvh(directory / SKELETON) if (directory / SKELETON).is_file() else None
    skeleton = skeleton_motion.skeleton if skeleton_motion is not None else None
    metrics: dict = {}
    if (directory / METRICS).is_file():
        try:
            metrics = json.loads((directory / METRICS).read_text(encoding="utf-8"))
            if not isinstance(metrics, dict):
                raise ValueError(f"expected a mapping, found {type(metrics).__name__}")
        except (ValueError, UnicodeDecodeError) as error:
            warnings.warn(f"{directory / METRICS} is unreadable ({error}); ignoring it",
                          stacklevel=2)
            metrics = {}
    try:
        model = _load_model(best) if best.is_file() else None
    except RunError as error:
        if not last.is_file():
            raise
        warnings.warn(f"{error}; using {last} (the latest epoch, not necessarily the best)",
                      stacklevel=2)
        model = None
    if model is None:
        if not best.is_file():
            warnings.warn(f"{best} is missing; using {last} (the latest epoch, not necessarily "
                          f"the best)", stacklevel=2)
        model = _load_model(last)
    if hasattr(type(model), "conventions") and model.conventions is None:
        # a run trained before models carried their conventions: rebuild them from its files
        model.conventions = _run_conventions(
            directory, config, training, normalizer, skeleton,
            skeleton_motion.fps if skeleton_motion is not None else None)
    return Run(directory, config, model, normalizer, skeleton, metrics, training)
