"""On-disk cache of joint positions computed from BVH files.

Each entry is an ``.npz`` holding one file's float32 positions (F, J, 3), its
skeleton and frame time, keyed by the BLAKE2b hash of the file's bytes plus the
reading options. A changed file therefore hashes to a new key and is re-read.
Entries are written atomically (temporary file, then ``os.replace``) and carry a
checksum of the whole entry (positions, skeleton, frame time, shape and key): a
corrupt or truncated entry, or one whose metadata was changed, is detected,
removed and rebuilt, never returned.

The cache directory is ``cache_dir`` when given, else ``$MOTIONZOO_CACHE_DIR``,
else ``~/.cache/motionzoo``.

What an entry can and cannot do: entries are data only (``np.load`` with
``allow_pickle=False``: arrays and a JSON header, never code), and every entry is
validated whole before use (checksum, shape, dtype, finite positions, a skeleton
that matches them, a positive frame time); an entry failing any check is removed
and rebuilt from the BVH file. The checksum detects corruption, not tampering:
whoever can write the cache directory decides the positions motionzoo trains on,
so keep it private (it is created readable by its owner only) and do not share it
between users who do not trust each other.

Example:
    >>> cache = PositionCache("/tmp/mz-cache")               # doctest: +SKIP
    >>> key = cache.key(b"...file bytes...", {"scale": 1.0})  # doctest: +SKIP
"""
from __future__ import annotations

import hashlib
import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from motionzoo._io import atomic_open

CACHE_VERSION = 2   # 2: the checksum covers the metadata too


def default_cache_dir() -> Path:
    """``$MOTIONZOO_CACHE_DIR`` if set, else ``~/.cache/motionzoo``."""
    env = os.environ.get("MOTIONZOO_CACHE_DIR")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "motionzoo"


def file_digest(data: bytes) -> str:
    """BLAKE2b (32-byte) hex digest of a file's contents."""
    return hashlib.blake2b(data, digest_size=32).hexdigest()


def _entry_digest(positions: np.ndarray, meta: dict[str, Any]) -> str:
    """Checksum of the positions' bytes and of every metadata field but the checksum itself."""
    h = hashlib.blake2b(np.ascontiguousarray(positions).tobytes(), digest_size=16)
    fields = {k: v for k, v in meta.items() if k != "checksum"}
    h.update(json.dumps(fields, sort_keys=True).encode())
    return h.hexdigest()


def _check_entry(positions: np.ndarray, meta: dict[str, Any]) -> None:
    """The metadata must describe the positions: raises ValueError (or KeyError, TypeError)."""
    from motionzoo.bvh import Skeleton

    if positions.ndim != 3 or positions.shape[2] != 3:
        raise ValueError(f"positions of shape {positions.shape}, expected (F, J, 3)")
    if not np.isfinite(positions).all():
        raise ValueError("non-finite positions")
    frame_time = meta["frame_time"]
    if isinstance(frame_time, bool) or not isinstance(frame_time, (int, float)) \
            or not (np.isfinite(frame_time) and frame_time > 0):
        raise ValueError(f"frame_time {frame_time!r}, expected a positive number")
    skeleton = Skeleton.from_config(meta["skeleton"])
    if skeleton.n_joints != positions.shape[1]:
        raise ValueError(f"skeleton of {skeleton.n_joints} joints for positions of "
                         f"{positions.shape[1]}")


class PositionCache:
    """A directory of cached per-file positions.

    Args:
        directory: where entries live; ``None`` for :func:`default_cache_dir`.
    """

    def __init__(self, directory: str | os.PathLike | None = None) -> None:
        self.directory = Path(directory).expanduser() if directory is not None else default_cache_dir()

    def key(self, content_digest: str, options: dict[str, Any]) -> str:
        """The entry key for a file's content digest and the reading options."""
        blob = json.dumps({"v": CACHE_VERSION, "digest": content_digest, "options": options},
                          sort_keys=True).encode()
        return hashlib.blake2b(blob, digest_size=20).hexdigest()

    def path(self, key: str) -> Path:
        return self.directory / f"positions-{key}.npz"

    def load(self, key: str) -> dict[str, Any] | None:
        """The entry for ``key``, or None when absent or unreadable (then it is removed)."""
        path = self.path(key)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(bytes(z["meta"]).decode())
                positions = z["positions"]
            if meta.get("version") != CACHE_VERSION or meta.get("key") != key:
                raise ValueError("version or key mismatch")
            if list(positions.shape) != meta["shape"] or positions.dtype != np.float32:
                raise ValueError("shape or dtype mismatch")
            if _entry_digest(positions, meta) != meta["checksum"]:
                raise ValueError("checksum mismatch")
            _check_entry(positions, meta)
        except (OSError, ValueError, KeyError, TypeError, IndexError, EOFError,
                zipfile.BadZipFile, json.JSONDecodeError, UnicodeDecodeError):
            # corrupt, truncated or foreign: drop it so the caller rebuilds it
            try:
                path.unlink()
            except OSError:
                pass
            return None
        return {"positions": positions, "skeleton": meta["skeleton"], "frame_time": meta["frame_time"]}

    def store(self, key: str, positions: np.ndarray, skeleton: dict[str, Any],
              frame_time: float) -> Path | None:
        """Write an entry atomically; returns its path, or None if the directory is unwritable."""
        positions = np.ascontiguousarray(positions, dtype=np.float32)
        meta = {"version": CACHE_VERSION, "key": key, "shape": list(positions.shape),
                "skeleton": skeleton, "frame_time": frame_time}
        meta["checksum"] = _entry_digest(positions, meta)
        path = self.path(key)
        try:
            self.directory.mkdir(mode=0o700, parents=True, exist_ok=True)
            with atomic_open(path, "wb", suffix=".npz") as f:
                np.savez(f, positions=positions,
                         meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8))
        except OSError:
            return None  # a read-only cache must not stop training
        return path
