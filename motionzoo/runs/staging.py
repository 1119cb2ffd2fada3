"""Where a training writes its run files: the run directory, or a staging folder beside it
while ``overwrite=True`` replaces a run (:class:`_Place`)."""
from __future__ import annotations

import glob
import os
import shutil
from pathlib import Path

from motionzoo.runs.directory import _RUN_FILES, PENDING_BEST, SYNTHETIC_DATA
from motionzoo.runs.errors import RunError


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
