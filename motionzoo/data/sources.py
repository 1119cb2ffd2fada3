"""Resolve a dataset ``source`` into per-file float32 position arrays.

A source is a BVH path, a directory (searched recursively for ``*.bvh``), a
list of paths, or position arrays ((F, J, 3) or (F, 3J)) with an optional
skeleton. Files are read through the position cache, checked for one shared
skeleton (same joint names and hierarchy; bone lengths may differ between
subjects), optionally reduced to a set of joints, and files too short for one
window plus its target are skipped with a warning naming them.

Example:
    >>> store = load_source("data/bvh", window=200)        # doctest: +SKIP
    >>> store.arrays[0].shape                               # doctest: +SKIP
    (2752, 93)
"""
from __future__ import annotations

import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from motionzoo._progress import resolve_verbose
from motionzoo.bvh.ik import consensus_skeleton
from motionzoo.bvh.skeleton import Skeleton
from motionzoo.data.cache import PositionCache, file_digest
from motionzoo.data.framerate import resample
from motionzoo.data.joint_map import KNOWN_FAMILIES
from motionzoo.layout import to_features

# reading options that change the positions; part of every cache key
READ_OPTIONS = {"position_channels": "replace", "include_end_sites": False, "scale": 1.0}
# show a progress bar when at least this many bytes of BVH must be parsed
_PROGRESS_BYTES = 8 * 2 ** 20


@dataclass
class MotionStore:
    """Per-file position arrays shared (never copied) by the sequences built on them.

    Attributes:
        arrays: one C-contiguous float32 (F_i, 3J) array per file, joint-major xyz.
        names: a label per file (its path, or ``"array[i]"``).
        skeleton: the (possibly joint-reduced) skeleton of the first file, or None.
        joint_names: J names (``joint_0`` ... when no skeleton is known).
        parents: (J,) int array (-1 for the root), or None without a skeleton.
        fps: frames per second.
    """

    arrays: list[np.ndarray]
    names: list[str]
    skeleton: Any
    joint_names: list[str]
    parents: np.ndarray | None
    fps: float
    skipped: list[str] = field(default_factory=list)
    derived: dict = field(default_factory=dict, repr=False)  # per-representation features

    @property
    def n_features(self) -> int:
        return int(self.arrays[0].shape[1])

    @property
    def lengths(self) -> np.ndarray:
        return np.array([a.shape[0] for a in self.arrays], dtype=np.int64)

    @property
    def nbytes(self) -> int:
        return int(sum(a.nbytes for a in self.arrays))


# ------------------------------------------------------------------ skeletons
def _topology(sk: Any) -> tuple[list[str], list[int]]:
    return list(sk.names), [int(p) for p in np.asarray(sk.parents)]


def first_difference(a: Any, b: Any) -> str | None:
    """Describe the first difference in joint names or hierarchy between two skeletons."""
    na, pa = _topology(a)
    nb, pb = _topology(b)
    for j in range(min(len(na), len(nb))):
        if na[j] != nb[j]:
            return f"joint {j} is {nb[j]!r} where the first file has {na[j]!r}"
        if pa[j] != pb[j]:
            pna = na[pa[j]] if pa[j] >= 0 else None
            pnb = nb[pb[j]] if pb[j] >= 0 else None
            return f"joint {j} ({nb[j]!r}) has parent {pnb!r} where the first file has {pna!r}"
    if len(na) != len(nb):
        return f"{len(nb)} joints where the first file has {len(na)}"
    return None


# ------------------------------------------------------------------- sources
def resolve_paths(source: Any) -> list[Path] | None:
    """Paths named by ``source`` (sorted files of a directory), or None for array sources."""
    if isinstance(source, (str, os.PathLike)):
        p = Path(source)
        if p.is_dir():
            paths = sorted(p.rglob("*.bvh"))
            if not paths:
                raise ValueError(f"no .bvh files found under directory {p}")
            return paths
        if not p.exists():
            raise FileNotFoundError(f"dataset source {p} does not exist")
        return [p]
    if isinstance(source, np.ndarray):
        return None
    if isinstance(source, Sequence) and len(source) == 0:
        raise ValueError("dataset source is empty: pass BVH paths, a directory or position arrays")
    if isinstance(source, Sequence) and all(isinstance(s, (str, os.PathLike)) for s in source):
        out: list[Path] = []
        for s in source:
            sub = resolve_paths(s)
            out.extend(sub or [])
        return out
    if isinstance(source, Sequence) and all(isinstance(s, np.ndarray) or hasattr(s, "__array__")
                                            for s in source):
        return None
    raise TypeError("dataset source must be a BVH path, a directory, a list of paths or a list of "
                    f"position arrays; got {type(source).__name__}")


def _as_frames(a: Any, label: str, n_joints: int | None) -> np.ndarray:
    """(F, J, 3) or (F, 3J) -> C-contiguous float32 (F, 3J); a view when already so."""
    a = np.asarray(a)
    if a.ndim == 3 and a.shape[2] == 3:
        a = to_features(a)
    if a.ndim != 2 or a.shape[1] % 3 != 0 or a.shape[1] == 0:
        raise ValueError(f"{label}: position arrays must be (F, J, 3) or (F, 3J); got shape {a.shape}")
    if n_joints is not None and a.shape[1] != 3 * n_joints:
        raise ValueError(f"{label}: expected {n_joints} joints ({3 * n_joints} values per frame) "
                         f"to match the skeleton; got {a.shape[1] // 3}")
    with np.errstate(over="ignore", invalid="ignore"):
        out = np.ascontiguousarray(a, dtype=np.float32)
    if not np.isfinite(out).all():  # after the cast: 1e39 is finite in float64, inf in float32
        f, c = np.argwhere(~np.isfinite(out))[0]
        raise ValueError(f"{label}: frame {f}, value {c} (joint {c // 3}, {'xyz'[c % 3]}): "
                         f"expected a finite float32 position (no NaN or infinity, |x| <= 3.4e38), "
                         f"found {float(a[f, c]):g}")
    return out


def _overflow_message(path: Path, motion: Any, pos: np.ndarray) -> str:
    """Name the frame and channel whose value makes a position non-finite in float32."""
    limit = float(np.finfo(np.float32).max)
    big = np.argwhere(np.abs(motion.channels) > limit)
    if big.size:
        r, c = (int(v) for v in big[0])
        sk = motion.skeleton
        starts = sk.channel_offsets
        j = int(np.searchsorted(starts, c, side="right") - 1)
        return (f"{path}: frame {r + 1}, channel {sk.names[j]} {sk.channels[j][c - starts[j]]}: "
                f"expected a value within float32's range (|x| <= 3.4e38), found "
                f"{motion.channels[r, c]:g}")
    f, j = (int(v) for v in np.argwhere(~np.isfinite(pos).all(axis=2))[0])
    return (f"{path}: frame {f + 1}, joint {motion.skeleton.names[j]}: the position overflows "
            f"float32 (|x| <= 3.4e38); check the OFFSETs and position channels")


def _read_one(path: Path) -> tuple[np.ndarray, Any, float]:
    """One file's (F, J, 3) float32 positions, skeleton and frame time (also run in workers)."""
    from motionzoo.bvh import read_bvh

    motion = read_bvh(path, position_channels=READ_OPTIONS["position_channels"])
    with np.errstate(over="ignore", invalid="ignore"):
        pos = np.asarray(motion.positions(scale=READ_OPTIONS["scale"],
                                          include_end_sites=READ_OPTIONS["include_end_sites"]),
                         dtype=np.float32)
    if not np.isfinite(pos).all():  # checked after the cast: float64 can hold 1e39
        from motionzoo.bvh import BVHError

        raise BVHError(_overflow_message(path, motion, pos))
    return pos, motion.skeleton, float(motion.frame_time)


def _read_many(paths: list[Path]) -> list[tuple[np.ndarray, Any, float]]:
    return [_read_one(p) for p in paths]


def _balanced_chunks(sizes: Sequence[int], k: int) -> list[list[int]]:
    """Indices split into ``k`` chunks of about equal total size (largest first, to the
    lightest chunk): parse time follows file size."""
    chunks: list[list[int]] = [[] for _ in range(k)]
    loads = [0] * k
    for n in sorted(range(len(sizes)), key=lambda n: -sizes[n]):
        j = loads.index(min(loads))
        chunks[j].append(n)
        loads[j] += sizes[n]
    return [c for c in chunks if c]


def _parallel_reads(paths: list[Path], workers: int) -> Any:
    """Yield ``(n, result)`` of :func:`_read_one` for every path, ``n`` indexing ``paths``.

    The files are split into ``workers`` chunks of equal bytes; ``workers - 1`` forked
    processes parse one chunk each while this process parses the first, so each process
    costs one fork and one transfer of its results, not one round trip per file. Fork is
    used where the platform has it: a spawned worker would re-import Keras and torch first.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    chunks = _balanced_chunks([p.stat().st_size for p in paths], workers)
    if len(chunks) < 2:
        yield from ((n, _read_one(paths[n])) for n in range(len(paths)))
        return
    ctx = multiprocessing.get_context("fork") if "fork" in multiprocessing.get_all_start_methods() else None
    pool = ProcessPoolExecutor(max_workers=len(chunks) - 1, mp_context=ctx)
    try:
        futures = [pool.submit(_read_many, [paths[n] for n in chunk]) for chunk in chunks[1:]]
        for n in chunks[0]:
            yield n, _read_one(paths[n])
        for chunk, fut in zip(chunks[1:], futures):
            yield from zip(chunk, fut.result())
    finally:
        # every result is in (or an error is on its way up): the workers exit on their own,
        # and waiting for them would add ~15 ms to a 0.5 s read
        pool.shutdown(wait=False, cancel_futures=True)


def _read_positions(paths: list[Path], cache: PositionCache | None, verbose: Any,
                    workers: int = 1) -> tuple[list[np.ndarray], list[Any], list[float]]:
    """(F, J, 3) float32 positions, skeletons and frame times for each path, via the cache.

    Files missing from the cache are parsed in ``workers`` processes when ``workers > 1``
    (identical results: the same function runs there); the cache is read and written here.
    """
    todo: list[tuple[int, str | None]] = []
    positions: list[np.ndarray | None] = [None] * len(paths)
    skeletons: list[Any] = [None] * len(paths)
    frame_times: list[float] = [0.0] * len(paths)
    keys: list[str | None] = [None] * len(paths)
    for i, p in enumerate(paths):
        if cache is not None:
            keys[i] = cache.key(file_digest(p.read_bytes()), READ_OPTIONS)
            hit = cache.load(keys[i])
            if hit is not None:
                positions[i] = hit["positions"]
                skeletons[i] = Skeleton.from_config(hit["skeleton"])
                frame_times[i] = float(hit["frame_time"])
                continue
        todo.append((i, keys[i]))
    total = sum(paths[i].stat().st_size for i, _ in todo)
    level = resolve_verbose(verbose, long_job=len(todo) > 1 and total >= _PROGRESS_BYTES)
    bar, started = None, time.perf_counter()
    if level == 1 and todo:
        from keras.utils import Progbar

        bar = Progbar(len(todo), unit_name="file")
    if workers > 1 and len(todo) > 1:
        results = _parallel_reads([paths[i] for i, _ in todo], workers)
    else:
        results = ((n, _read_one(paths[i])) for n, (i, _) in enumerate(todo))
    for done, (n, (pos, sk, ft)) in enumerate(results):
        i, key = todo[n]
        positions[i], skeletons[i], frame_times[i] = pos, sk, ft
        if cache is not None and key is not None:
            cache.store(key, pos, sk.get_config(), ft)
        if bar is not None:
            bar.update(done + 1)
    if level == 2 and todo:   # Keras' 2: one line for the stage
        print(f"motionzoo: read {len(todo)} BVH file(s), {total / 2**20:.1f} MiB, in "
              f"{time.perf_counter() - started:.1f} s", flush=True)
    return positions, skeletons, frame_times  # type: ignore[return-value]


def _short_list(items: Sequence[str], head: int = 3, tail: int = 1) -> str:
    """``a, b, c, ... (N more), z``: a long list shortened in the middle, never at its end."""
    items = [str(i) for i in items]
    if len(items) <= head + tail + 1:
        return ", ".join(items)
    rest = ", " + ", ".join(items[len(items) - tail:]) if tail else ""
    return ", ".join(items[:head]) + f", ... ({len(items) - head - tail} more)" + rest


def _parent_names(sk: Any) -> dict[str, str | None]:
    return {n: (sk.names[p] if p >= 0 else None) for n, p in zip(sk.names, np.asarray(sk.parents))}


def _dropped_by_file(skeletons: list[Any], names: list[str], kept: set[str]) -> str:
    """``file: a, b (2 of 31); file2 and 3 more with the same joints: c (1 of 22)``."""
    groups: dict[tuple[str, ...], list[int]] = {}
    for i, sk in enumerate(skeletons):
        groups.setdefault(tuple(n for n in sk.names if n not in kept), []).append(i)
    parts = []
    for dropped, files in groups.items():
        if not dropped:
            continue
        label = names[files[0]] + (f" and {len(files) - 1} more file(s) with the same joints"
                                   if len(files) > 1 else "")
        parts.append(f"{label}: {', '.join(dropped)} ({len(dropped)} of "
                     f"{len(skeletons[files[0]].names)})")
    return "; ".join(parts)


_MAP_HINT = ("joint_map='auto' (--joint-map auto), which renames the joints of the known naming "
             f"families ({KNOWN_FAMILIES}) onto one set")


def _select_joints(skeletons: list[Any], names: list[str], joints: Any, min_shared: float = 0.5,
                   mapped: bool = False) -> list[list[int]] | None:
    """Column-joint indices per file for ``joints`` (None: all joints, with a topology check).

    ``joints="shared"`` warns with the joints it drops per file, and refuses to keep fewer
    than ``min_shared`` times the joints of the largest skeleton.
    """
    hint = "" if mapped else f", or rename them first with {_MAP_HINT}"
    if joints is None:
        ref = skeletons[0]
        bad = [(names[i], first_difference(ref, sk)) for i, sk in enumerate(skeletons)]
        bad = [(n, d) for n, d in bad if d is not None]
        if bad:
            first = bad[0]
            raise ValueError(
                f"{len(bad)} file(s) do not share the skeleton of {names[0]}: "
                + _short_list([n for n, _ in bad])
                + f". First difference, in {first[0]}: {first[1]}. Pass joints='shared' "
                "(--joints shared) to keep the joints all files share by name, or joints=[names] to "
                f"choose them{hint}.")
        return None
    if isinstance(joints, str):
        if joints != "shared":
            raise ValueError(f"joints must be None, 'shared' or a list of joint names; got {joints!r}")
        common = set(skeletons[0].names)
        for sk in skeletons[1:]:
            common &= set(sk.names)
        wanted = [n for n in skeletons[0].names if n in common]
        largest = max(range(len(skeletons)), key=lambda i: len(skeletons[i].names))
        n_max = len(skeletons[largest].names)
        dropped = _dropped_by_file(skeletons, names, common)
        if not wanted:
            raise ValueError(f"the files share no joint names; cannot select shared joints. By "
                             f"file: {dropped}" + ("" if mapped else f". Rename them first with {_MAP_HINT}"))
        if not (isinstance(min_shared, (int, float, np.floating)) and not isinstance(min_shared, bool)
                and 0 <= min_shared <= 1):
            raise ValueError(f"min_shared must be a fraction in [0, 1] of the largest skeleton's "
                             f"joints; got {min_shared!r}")
        if len(wanted) < min_shared * n_max:
            raise ValueError(
                f"joints='shared' would keep only {len(wanted)} of the {n_max} joints of "
                f"{names[largest]} ({', '.join(wanted)}), fewer than min_shared={min_shared:g} of "
                f"them. Dropped, by file: {dropped}. Rename the joints first with "
                + ("another joint_map" if mapped else _MAP_HINT)
                + f", or pass min_shared=0 (--min-shared 0) to keep these {len(wanted)} joints")
        if dropped:
            warnings.warn(f"joints='shared' keeps the {len(wanted)} joints all {len(skeletons)} "
                          f"files share and drops, by file: {dropped}", stacklevel=4)
    else:
        wanted = list(joints)
        if not wanted:
            raise ValueError("joints=[] selects no joints")
        wanted = list(dict.fromkeys(wanted))
    out = []
    for i, sk in enumerate(skeletons):
        lookup = {n: j for j, n in enumerate(sk.names)}
        missing = [n for n in wanted if n not in lookup]
        if missing:
            other = len(missing) > len(wanted) // 2   # most of them: another skeleton, not a typo
            raise ValueError(
                f"{names[i]}: {len(missing)} of the {len(wanted)} joints asked for are not in it "
                f"({_short_list(missing, 5, 0)}); it has {len(sk.names)} joints "
                f"({_short_list(sk.names, 5, 0)})"
                + (f": another skeleton. Ask for joints it has, or rename the file's joints first: "
                   f"{_MAP_HINT}, or a map of your own" if other else ""))
    try:   # the columns come in the order asked for (a model's): parents before children there
        skeletons[0].subset(wanted, keep_order=True)
    except ValueError:   # a child before its parent: the first file's order
        chosen = set(wanted)
        wanted = [n for n in skeletons[0].names if n in chosen]
    for sk in skeletons:
        lookup = {n: j for j, n in enumerate(sk.names)}
        out.append([lookup[n] for n in wanted])
    # the reduced hierarchies must agree too (by name: files may list the joints in other orders)
    ref = _parent_names(skeletons[0].subset(wanted))
    bad = []
    for i, sk in enumerate(skeletons):
        sub = _parent_names(sk.subset(wanted))
        diff = next((n for n in wanted if sub[n] != ref[n]), None)
        if diff is not None:
            bad.append((names[i], f"joint {diff!r} has parent {sub[diff]!r} where the first file has "
                                  f"{ref[diff]!r}"))
    if bad:
        raise ValueError(f"after selecting joints {_short_list(wanted, 6, 2)}, {len(bad)} file(s) "
                         f"still differ from {names[0]}: " + _short_list([n for n, _ in bad])
                         + f". First difference, in {bad[0][0]}: {bad[0][1]}")
    return out


def _short_files_summary(names: Sequence[str], lengths: Sequence[int], shown: int = 3) -> str:
    """'A-B frames long: x.bvh (A frames), ... and K more': short, however many files."""
    if not names:
        return "none"
    span = f"{min(lengths)}" if min(lengths) == max(lengths) else f"{min(lengths)}-{max(lengths)}"
    listed = ", ".join(f"{Path(n).name} ({k} frames)" for n, k in zip(names[:shown], lengths[:shown]))
    more = f" and {len(names) - shown} more" if len(names) > shown else ""
    return f"{span} frames long: {listed}{more}"


#: files whose figures differ in size by more than this factor are in different units
_UNIT_SPREAD = 2.0


def _figure_size(positions: np.ndarray, parents: np.ndarray) -> float:
    """The summed length of a take's bones (its links of constant length), from up to 50 of its
    frames: a size that does not change with the pose, nor with a world translation carried by a
    link (Bandai-Namco's Hips under a static joint_Root)."""
    from motionzoo.metrics import rigid_links

    frames = positions[:: max(1, len(positions) // 50)]
    if not len(frames) or len(parents) < 2:
        return 0.0
    bones = np.flatnonzero(rigid_links(frames, parents, rtol=1e-2))
    if not len(bones):
        return 0.0
    return float(np.linalg.norm(frames[0, bones] - frames[0, parents[bones]], axis=-1).sum())


def _warn_mixed_units(positions: Sequence[np.ndarray], skeletons: Sequence[Skeleton],
                      names: Sequence[str]) -> None:
    """Warn when the files' figures differ in size by more than :data:`_UNIT_SPREAD` (centimetres
    beside CMU's units, metres beside centimetres): one model then learns every scale at once,
    and a seed of either is far from the skeleton it records."""
    sizes = np.array([_figure_size(p, np.asarray(sk.parents)) for p, sk in zip(positions, skeletons)])
    sized = np.flatnonzero(sizes > 0)
    if len(sized) < 2:
        return
    small, large = sized[np.argmin(sizes[sized])], sized[np.argmax(sizes[sized])]
    if sizes[large] > _UNIT_SPREAD * sizes[small]:
        warnings.warn(f"the files' figures differ in size by {sizes[large] / sizes[small]:.3g}x "
                      f"(bones {sizes[small]:.4g} long in all in {Path(names[small]).name}, "
                      f"{sizes[large]:.4g} in {Path(names[large]).name}): they are in different "
                      f"units, and one model would learn every scale at once; train on takes of one "
                      f"unit, or convert the others' files first", stacklevel=4)


def load_source(source: Any, *, window: int, skeleton: Any = None, fps: float | None = None,
                joints: Any = None, cache_dir: Any = None, verbose: Any = "auto",
                workers: int = 1, joint_map: Any = None, min_shared: float = 0.5) -> MotionStore:
    """Read ``source`` into a :class:`MotionStore`.

    Args:
        source: BVH path, directory, list of paths, or list of (F, J, 3) / (F, 3J) arrays.
        window: frames per window; files with fewer than ``window + 1`` frames are skipped
            with a warning that names them.
        skeleton: the skeleton of array sources (optional; gives joint names and parents).
        fps: the dataset's frame rate. BVH files recorded at another rate are resampled to it
            (120 -> 30 keeps every 4th frame; other ratios interpolate). Default: the first
            file's rate (files at other rates are resampled to it). For array sources, the
            rate they were recorded at (default 120).
        joints: None (all joints; every file must share one skeleton), ``"shared"`` (the
            joints all files share by name; a warning names the joints dropped per file) or a
            list of joint names (after ``joint_map``).
        cache_dir: position-cache directory; None for the default, False to disable.
        verbose: progress while parsing files, Keras' meaning: 0 / False silent, 1 / True a
            bar (one line when stdout is not a terminal), 2 one line when done, ``"auto"``
            (default) 1 for long reads, else 0.
        workers: processes that parse BVH files missing from the cache (default 1: in this
            process). The arrays are identical to a serial read; use about one per core.
        joint_map: rename every file's joints before they are compared or selected: a
            built-in map (``"auto"``: per file, the naming family it recognises; or
            ``"cmu"``, ``"mixamo"``, ``"bandai_namco"``, ``"lafan1"``), a YAML/JSON file of
            ``old name: new name`` lines, or such a dict (see :mod:`motionzoo.data.joint_map`).
            A warning names the files a map does not recognise.
        min_shared: with ``joints="shared"``, refuse (ValueError) to keep fewer than this
            fraction of the largest skeleton's joints (default 0.5; 0 keeps any shared set).

    Example:
        >>> store = load_source("mixed_rigs/", window=60, joints="shared",
        ...                     joint_map="auto")                              # doctest: +SKIP
        >>> store.joint_names[:3]                                              # doctest: +SKIP
        ['Hips', 'Spine1', 'Spine2']
    """
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1; got {workers!r}")
    from motionzoo.data.joint_map import resolve_joint_map

    jmap = resolve_joint_map(joint_map)
    paths = resolve_paths(source)
    if paths is None:  # arrays
        items = [source] if isinstance(source, np.ndarray) and source.ndim in (2, 3) and \
            not (source.ndim == 3 and source.shape[2] != 3) else list(source)
        names = [f"array[{i}]" for i in range(len(items))]
        nj = skeleton.n_joints if skeleton is not None else None
        arrays = [_as_frames(a, n, nj) for a, n in zip(items, names)]
        J = arrays[0].shape[1] // 3
        bad = [n for a, n in zip(arrays, names) if a.shape[1] != 3 * J]
        if bad:
            raise ValueError(f"array(s) {bad} have a different joint count than array[0] ({J} joints)")
        if jmap is not None:
            if skeleton is None:
                raise ValueError("joint_map= needs skeleton= for array sources (to know the joint names)")
            skeleton, _ = jmap.apply(skeleton, "skeleton=")
        if joints is not None:
            if skeleton is None:
                raise ValueError("joints= needs skeleton= for array sources (to know the joint names)")
            sel = _select_joints([skeleton], names[:1], joints)[0]  # type: ignore[index]
            cols = (3 * np.asarray(sel)[:, None] + np.arange(3)).reshape(-1)
            arrays = [np.ascontiguousarray(a[:, cols]) for a in arrays]
            skeleton = skeleton.subset([skeleton.names[j] for j in sel], keep_order=True)
        rate = float(fps) if fps is not None else 120.0
        if not (np.isfinite(rate) and rate > 0):
            raise ValueError(f"fps must be a positive number of frames per second; got {fps!r}")
    else:
        cache = None if cache_dir is False else PositionCache(cache_dir)
        positions, skeletons, frame_times = _read_positions(paths, cache, verbose, int(workers))
        names = [str(p) for p in paths]
        if jmap is not None:
            applied = [jmap.apply(sk, n) for sk, n in zip(skeletons, names)]
            skeletons = [sk for sk, _ in applied]
            unknown = [n for n, (_, variant) in zip(names, applied) if variant is None]
            if unknown:
                warnings.warn(f"joint map {jmap.label} recognises none of the joint names of "
                              f"{len(unknown)} file(s), which keep their names: "
                              f"{_short_list(unknown)}", stacklevel=3)
        sel = _select_joints(skeletons, names, joints, min_shared, mapped=jmap is not None)
        if sel is None:
            # a file with 0 frames stays (0, 3J) and is skipped below like any short file
            arrays = [np.ascontiguousarray(to_features(p)) for p in positions]
            # the rig's rest: the OFFSET most files give a joint whose position channels replace it
            skeleton = consensus_skeleton(skeletons)
        else:
            arrays = [np.ascontiguousarray(to_features(p[:, s]))
                      for p, s in zip(positions, sel)]
            skeletons = [sk.subset([sk.names[j] for j in s], keep_order=True)
                         for sk, s in zip(skeletons, sel)]
            skeleton = consensus_skeleton(skeletons)
        _warn_mixed_units(positions if sel is None else [p[:, s] for p, s in zip(positions, sel)],
                          skeletons, names)
        rates = np.array([1.0 / ft if ft > 0 else np.nan for ft in frame_times])
        rate = float(fps) if fps is not None else float(rates[0])
        # every file at one rate: whole ratios keep every k-th frame, others interpolate
        arrays = [a if abs(r - rate) <= 1e-3 * rate else resample(a, r, rate)
                  for a, r in zip(arrays, rates)]
    keep = [i for i, a in enumerate(arrays) if a.shape[0] >= window + 1]
    short = [i for i in range(len(arrays)) if i not in set(keep)]
    skipped = [f"{names[i]} ({arrays[i].shape[0]} frames)" for i in short]
    summary = _short_files_summary([names[i] for i in short], [arrays[i].shape[0] for i in short])
    if skipped and keep:
        warnings.warn(f"skipped {len(skipped)} file(s) shorter than window + 1 = {window + 1} frames: "
                      f"{summary} (the full list: the dataset's .skipped, and skipped_files.txt in a "
                      f"run directory)", stacklevel=3)
    if not keep:
        raise ValueError(f"no file has the window + 1 = {window + 1} frames one sample needs; all "
                         f"{len(skipped)} are {summary}: use a shorter window or longer takes")
    J = arrays[keep[0]].shape[1] // 3
    joint_names = list(skeleton.names) if skeleton is not None else [f"joint_{j}" for j in range(J)]
    parents = np.asarray(skeleton.parents, dtype=np.int64) if skeleton is not None else None
    return MotionStore([arrays[i] for i in keep], [names[i] for i in keep], skeleton, joint_names,
                       parents, rate, skipped)
