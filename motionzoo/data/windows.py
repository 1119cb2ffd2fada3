"""The window index and batch assembly.

A window is ``(file, start)``: frames ``start .. start + window - 1`` of one
file, whose target frame ``start + window`` must exist in the same file. The
index holds only these two integers per window; frames are copied out of each
file's float32 array into a fresh batch buffer when a batch is asked for (one
memcpy per window, no Python loop over frames), so the dataset never holds
more than the positions themselves.

Example:
    >>> import numpy as np
    >>> f, s = window_index(np.array([10, 3, 7]), window=4, step=2)
    >>> list(zip(f.tolist(), s.tolist()))
    [(0, 0), (0, 2), (0, 4), (2, 0), (2, 2)]
"""
from __future__ import annotations

import numpy as np


def window_index(lengths: np.ndarray, window: int, step: int) -> tuple[np.ndarray, np.ndarray]:
    """All windows of ``window`` frames every ``step`` frames whose next frame exists.

    Args:
        lengths: (n_files,) frame counts.
        window: frames per window (>= 1).
        step: frames between window starts (>= 1).

    Returns:
        ``(file_idx, start)``: int64 arrays, in file order then by start.
    """
    if window < 1 or step < 1:
        raise ValueError(f"window and step must be >= 1; got window={window}, step={step}")
    lengths = np.asarray(lengths, dtype=np.int64)
    # starts s = 0, step, ... with s + window <= F - 1 (the target frame exists)
    counts = np.where(lengths >= window + 1, (lengths - window - 1) // step + 1, 0)
    total = int(counts.sum())
    file_idx = np.repeat(np.arange(len(lengths), dtype=np.int64), counts)
    first = np.repeat(np.cumsum(counts) - counts, counts)
    start = (np.arange(total, dtype=np.int64) - first) * step
    return file_idx, start


def gather(arrays: list[np.ndarray], file_idx: np.ndarray, start: np.ndarray, length: int,
           offset: int = 0, out: np.ndarray | None = None) -> np.ndarray:
    """Copy frames ``start + offset .. + length`` of each window into a (B, length, D) array.

    Args:
        arrays: per-file (F, D) arrays.
        file_idx, start: (B,) window index entries.
        length: frames per window to copy.
        offset: frame offset from each start (1 for "sequence" targets).
        out: optional preallocated (B, length, D) float32 buffer.
    """
    B = len(file_idx)
    D = arrays[0].shape[1]
    if out is None:
        out = np.empty((B, length, D), dtype=np.float32)
    for k in range(B):  # one contiguous block copy per window
        s = int(start[k]) + offset
        out[k] = arrays[int(file_idx[k])][s:s + length]
    return out


def gather_frames(arrays: list[np.ndarray], file_idx: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """Single frames ``arrays[file_idx[k]][frame[k]]`` as (B, D) float32."""
    out = np.empty((len(file_idx), arrays[0].shape[1]), dtype=np.float32)
    for k in range(len(file_idx)):
        out[k] = arrays[int(file_idx[k])][int(frame[k])]
    return out
