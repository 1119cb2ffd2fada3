"""Writing BVH files atomically (temporary file in the same folder, then rename)."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

import numpy as np

from motionzoo._io import atomic_open
from motionzoo.bvh.motion import Motion
from motionzoo.bvh.skeleton import Skeleton

__all__ = ["write_bvh", "write_bvh_chunks"]

# Indentation is cosmetic (readers go by braces); capping it keeps a file of a very deep
# hierarchy linear in its size instead of quadratic.
_MAX_INDENT = 32


def write_bvh(path: str | os.PathLike, motion: Motion, precision: int = 6) -> None:
    """Write a `Motion` as a BVH file that reads back to the same skeleton and channels.

    Offsets and channel values are written with ``precision`` decimals (so they read back
    within ``0.5 * 10**-precision``); the frame time is written exactly (shortest repr).
    The write is atomic: the text goes to a temporary file in the destination folder,
    which then replaces ``path``; on any failure no partial file is left behind.

    Args:
        path: destination file.
        motion: the motion to write.
        precision: decimals for offsets and channel values (0-15).

    Raises:
        ValueError: non-finite channels, joint names that cannot be written (empty, or
            containing whitespace or braces), or a bad ``precision``.

    Example:
        >>> write_bvh("copy.bvh", read_bvh("01_01.bvh"))   # doctest: +SKIP
    """
    if not isinstance(motion, Motion):
        raise TypeError(f"motion must be a Motion, got {type(motion).__name__}")
    precision = int(precision)
    if not 0 <= precision <= 15:
        raise ValueError(f"precision must be between 0 and 15 decimals, got {precision}")
    text = _format(motion, precision)
    path = Path(path)
    with atomic_open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(text)


def write_bvh_chunks(path: str | os.PathLike, skeleton: Skeleton, frame_time: float, n_frames: int,
                     chunks: Iterable[np.ndarray], precision: int = 6) -> None:
    """Write a BVH file whose motion comes in parts: the header first, then each part's lines.

    Only one part is held at a time, so a take of any length is written in the memory of one
    part. The write is atomic as :func:`write_bvh`'s: an exception (from a part or from the
    iterator) or a part count that does not add up to ``n_frames`` leaves no file behind.

    Args:
        path: destination file.
        skeleton: the skeleton written in the header.
        frame_time: seconds per frame (> 0).
        n_frames: the frame count the header announces; the parts must add up to it.
        chunks: (k, C) channel values per part, in file column order.
        precision: decimals for offsets and channel values (0-15).

    Raises:
        ValueError: as :func:`write_bvh`, naming the take's frame of a non-finite value, or
            parts that do not add up to ``n_frames``.

    Example:
        >>> write_bvh_chunks("long.bvh", skeleton, 1 / 30, 20000, parts)   # doctest: +SKIP
    """
    precision = int(precision)
    if not 0 <= precision <= 15:
        raise ValueError(f"precision must be between 0 and 15 decimals, got {precision}")
    if not float(frame_time) > 0:
        raise ValueError(f"frame_time must be > 0 seconds; found {frame_time!r}")
    n_frames, width = int(n_frames), int(skeleton.n_channels)
    head = _header(skeleton, n_frames, float(frame_time), precision)
    with atomic_open(Path(path), "w", encoding="utf-8", newline="\n") as fh:
        fh.write(head)
        done = 0
        for part in chunks:
            part = np.asarray(part, dtype=np.float64).reshape(-1, width)
            if done + len(part) > n_frames:
                raise ValueError(f"{path}: the parts hold more than the {n_frames} frames the "
                                 f"header announces")
            fh.write(_lines(part, precision, done))
            done += len(part)
        if done != n_frames:
            raise ValueError(f"{path}: the parts hold {done} frames, the header announces {n_frames}")


def _format(motion: Motion, precision: int) -> str:
    return (_header(motion.skeleton, motion.n_frames, motion.frame_time, precision)
            + _lines(motion.channels, precision))


def _lines(channels: np.ndarray, precision: int, first: int = 0) -> str:
    """Motion lines of (F, C) channel values; ``first`` is the take's frame of row 0 (for errors)."""
    if not np.all(np.isfinite(channels)):
        r, c = np.argwhere(~np.isfinite(channels))[0]
        raise ValueError(f"cannot write non-finite channel values: frame {first + r}, column {c} is "
                         f"{channels[r, c]}")
    F, C = channels.shape
    if F == 0 or C == 0:
        return "\n" * F if C == 0 else ""
    # One C-level %-format over all values: no Python loop over frames.
    row = " ".join([f"%.{precision}f"] * C) + "\n"
    return (row * F) % tuple(channels.ravel().tolist())


def _header(sk: Skeleton, n_frames: int, frame_time: float, precision: int) -> str:
    for jname in sk.names:
        if not jname or any(ch.isspace() for ch in jname) or any(ch in "{}" for ch in jname):
            raise ValueError(f"joint name {jname!r} cannot be written to BVH: expected a "
                             f"non-empty name without whitespace or braces")
    num = f"%.{precision}f"

    def vec(v: np.ndarray) -> str:
        return " ".join(num % x for x in v)

    children: list[list[int]] = [[] for _ in sk.names]
    for j, p in enumerate(sk.parents):
        if p >= 0:
            children[p].append(j)
    # Children are emitted depth-first in file order, which reproduces the joint order
    # only when every subtree is contiguous; `Skeleton` guarantees parents precede
    # children, and BVH joint order is depth-first by construction, so check it. Both walks
    # use an explicit stack: a hierarchy may be thousands of levels deep.
    roots = [int(r) for r in np.flatnonzero(sk.parents < 0)]
    order: list[int] = []
    stack = roots[::-1]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(children[j]))
    if order != list(range(sk.n_joints)):
        raise ValueError("skeleton joint order is not depth-first (each joint's subtree must "
                         "directly follow it), so BVH cannot store it in this order")
    depth = np.zeros(sk.n_joints, dtype=np.int64)
    for j in range(sk.n_joints):
        if sk.parents[j] >= 0:
            depth[j] = depth[sk.parents[j]] + 1
    lines = ["HIERARCHY"]
    # ("open", j): the joint's header and children follow; ("close", j): its End Site and '}'
    todo: list[tuple[str, int]] = [("open", r) for r in reversed(roots)]
    while todo:
        what, j = todo.pop()
        ind = "\t" * min(int(depth[j]), _MAX_INDENT)
        if what == "open":
            lines.append(f"{ind}{'ROOT' if sk.parents[j] < 0 else 'JOINT'} {sk.names[j]}")
            lines.append(ind + "{")
            lines.append(f"{ind}\tOFFSET {vec(sk.offsets[j])}")
            lines.append(f"{ind}\tCHANNELS {len(sk.channels[j])}"
                         + "".join(" " + c for c in sk.channels[j]))
            todo.append(("close", j))
            todo.extend(("open", c) for c in reversed(children[j]))
        else:
            if j in sk.end_sites:
                lines.extend([f"{ind}\tEnd Site", f"{ind}\t{{",
                              f"{ind}\t\tOFFSET {vec(sk.end_sites[j])}", f"{ind}\t}}"])
            lines.append(ind + "}")
    lines += ["MOTION", f"Frames: {n_frames}", f"Frame Time: {frame_time!r}"]
    return "\n".join(lines) + "\n"
