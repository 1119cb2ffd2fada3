"""Run errors: what :mod:`motionzoo.runs` raises."""
from __future__ import annotations

from pathlib import Path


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
