"""The run's Keras callbacks: time budget, history, checkpoint, resumable early stopping."""
from __future__ import annotations

import csv
import io
import math
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import keras
import numpy as np

from motionzoo import distributed
from motionzoo._io import atomic_open
from motionzoo.runs.directory import (
    BEST_MODEL,
    LAST_MODEL,
    PENDING_BEST,
    STATE,
    _save_model,
    _write_json,
)

if TYPE_CHECKING:
    from motionzoo.runs.staging import _Place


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
