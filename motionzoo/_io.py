"""Atomic file writes: a failure or Ctrl-C never leaves a half-written file behind.

Everything motionzoo writes (BVH, npz, JSON, models, GIFs, tables) goes through a temporary file
in the destination folder that is renamed over the target only once it is complete.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import IO, Iterator


def _default_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it over ``path`` when the block succeeds.

    Args:
        path: the destination file.
        suffix: the temporary file's suffix, for writers that look at it (``.keras``, ``.gif``).

    Example:
        >>> with atomic_path("model.keras", suffix=".keras") as tmp:   # doctest: +SKIP
        ...     model.save(tmp)
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent or ".")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, _default_mode())  # mkstemp's 0600 would make the result private
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "wb", *, suffix: str = ".tmp",
                **open_kwargs) -> Iterator[IO]:
    """Open a temporary file beside ``path`` for writing; it replaces ``path`` on success.

    Example:
        >>> with atomic_open("table.md", "w") as handle:                # doctest: +SKIP
        ...     handle.write(report.to_markdown())
    """
    with atomic_path(path, suffix=suffix) as tmp:
        with open(tmp, mode, **open_kwargs) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
