"""The run directory's lock: one training writes a run at a time."""
from __future__ import annotations

import os
from pathlib import Path

from motionzoo.runs.directory import LOCK
from motionzoo.runs.errors import RunError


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
