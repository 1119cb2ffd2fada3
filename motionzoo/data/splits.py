"""Train / validation / test splits without leakage between overlapping windows.

Also what a run records of its split (:func:`split_record`: the files and frame ranges of each
part), the comparison of two records (:func:`split_overlap`, for leakage between runs), the
default held-out sizes (:func:`default_parts`) and the warnings for parts too small to mean much
(:func:`split_warnings`).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from motionzoo.data.labels import resolve_labels
from motionzoo.data.sequence import MotionSequence
from motionzoo.data.sources import MotionStore, load_source
from motionzoo.data.windows import window_index

_READ_KEYS = ("joints", "skeleton", "fps", "cache_dir", "verbose", "read_workers", "joint_map",
              "min_shared")
_SEQ_KEYS = ("window", "step", "batch_size", "shuffle", "targets", "normalize", "normalizer", "root",
             "up_axis", "cm_per_unit", "representation", "augment", "workers",
             "use_multiprocessing", "max_queue_size", "labels")


def _count(x: float | int, n: int, name: str) -> int:
    """Windows wanted for a split part: a fraction (0 < x < 1) of n, or a count."""
    if x < 0:
        raise ValueError(f"{name} must be >= 0; got {x}")
    if 0 < x < 1:
        return max(1, int(round(x * n)))
    if x != int(x):
        raise ValueError(f"{name} must be a fraction in (0, 1) or a whole number of windows; got {x}")
    return int(x)


def _covered(offsets: np.ndarray, fi: np.ndarray, st: np.ndarray, span: int, total: int) -> np.ndarray:
    """Cumulative count (length total + 1) of frames covered by the windows (fi, st), span frames each."""
    diff = np.zeros(total + 1, dtype=np.int64)
    g = offsets[fi] + st
    np.add.at(diff, g, 1)
    np.add.at(diff, g + span, -1)
    mask = np.cumsum(diff[:-1]) > 0
    return np.concatenate([[0], np.cumsum(mask)])


def _touches(cs: np.ndarray, offsets: np.ndarray, fi: np.ndarray, st: np.ndarray, span: int) -> np.ndarray:
    g = offsets[fi] + st
    return (cs[g + span] - cs[g]) > 0


def _store_and_settings(source_or_sequence: Any,
                        sequence_kwargs: dict[str, Any]) -> tuple[MotionStore, dict[str, Any]]:
    """The positions to split (read once) and the MotionSequence settings every part shares."""
    if isinstance(source_or_sequence, MotionSequence):
        base = source_or_sequence
        store: MotionStore = base._store
        kw: dict[str, Any] = dict(window=base.window, step=base.step, batch_size=base.batch_size,
                                  targets=base.targets, root=base.root, up_axis=base.up_axis,
                                  cm_per_unit=base.cm_per_unit, normalize=base.normalizer is not None,
                                  representation=base.representation, augment=base.augment)
        if base.labels is not None:
            kw["labels"] = base.labels
    else:
        kw = {}
        window = int(sequence_kwargs.get("window", 200))
        read = {k: sequence_kwargs[k] for k in _READ_KEYS if k in sequence_kwargs}
        if "read_workers" in read:
            read["workers"] = read.pop("read_workers")
        store = load_source(source_or_sequence, window=window, **read)
    kw.update({k: v for k, v in sequence_kwargs.items() if k in _SEQ_KEYS})
    return store, kw


def _by_window(order: np.ndarray, fi: np.ndarray, st: np.ndarray, offsets: np.ndarray, span: int,
               n_val: int, n_test: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(train, val, test) window indices: test the last ``n_test`` of ``order``, val the last
    ``n_val`` before them that share no frame with a test window, train every other window
    that shares no frame with either."""
    n, total = len(order), int(offsets[-1])
    test_sel = order[n - n_test:] if n_test else order[:0]
    cs_test = _covered(offsets, fi[test_sel], st[test_sel], span, total)
    before = order[:n - n_test]
    free = before[~_touches(cs_test, offsets, fi[before], st[before], span)]
    val_sel = free[len(free) - n_val:] if n_val else free[:0]
    if len(val_sel) < n_val:
        raise ValueError(f"only {len(free)} windows are free of test frames; cannot hold out {n_val} "
                         f"for validation ({total} frames in all make {n} overlapping windows: give more "
                         f"or longer takes, or a shorter window)")
    held = np.concatenate([val_sel, test_sel])
    cs_held = _covered(offsets, fi[held], st[held], span, total)
    rest = np.setdiff1d(order, held, assume_unique=True)
    train_sel = rest[~_touches(cs_held, offsets, fi[rest], st[rest], span)]
    return train_sel, val_sel, test_sel


def _file_rank(n_files: int, seed: int) -> np.ndarray:
    """Each file's place in the seed's random order (the held-out parts come from its end)."""
    rank = np.empty(n_files, dtype=np.int64)
    rank[np.random.default_rng(seed).permutation(n_files)] = np.arange(n_files)
    return rank


def _held_out_order(counts: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """Files with windows from the end of the random order (where the held-out parts start)."""
    files = np.argsort(rank)[::-1]
    return files[counts[files] > 0]


def _pick(files: list, counts: np.ndarray, need: int, budget: int) -> list:
    """Files for one held-out part, in ``files``' order, until it has ``need`` windows: a file
    that would take the held-out parts past ``budget`` windows is passed over (it trains),
    unless the part cannot be filled otherwise."""
    taken, total = [], 0
    for f in files:
        if total >= need:
            break
        if counts[f] <= budget - total:
            taken.append(f)
            total += int(counts[f])
    for f in files:   # not filled within the budget: the order's next files, as they come
        if total >= need:
            break
        if f not in taken:
            taken.append(f)
            total += int(counts[f])
    return taken


def _by_file(fi: np.ndarray, rank: np.ndarray, n_val: int,
             n_test: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(train, val, test) window indices: whole files from the end of the random ``rank``
    order go to test, then to validation, until each has ``n_test`` / ``n_val`` windows,
    passing over files that would leave training less than half of the windows while others
    can fill the part."""
    counts = np.bincount(fi, minlength=len(rank))
    files = [int(f) for f in _held_out_order(counts, rank)]
    half = int(counts.sum()) // 2
    test_files = _pick(files, counts, n_test, half) if n_test else []
    rest = [f for f in files if f not in test_files]
    val_files = _pick(rest, counts, n_val, half - int(counts[test_files].sum())) if n_val else []
    train_files = [f for f in rest if f not in val_files]
    if len(train_files) == 0:
        raise ValueError(f"splitting {len(files)} files by file leaves none for training "
                         f"(val needs {n_val} windows, test {n_test}); use smaller parts or by='window'")
    return (np.flatnonzero(np.isin(fi, train_files)), np.flatnonzero(np.isin(fi, val_files)),
            np.flatnonzero(np.isin(fi, test_files)))


def split(source_or_sequence: Any, *, val: float | int = 500, test: float | int = 500,
          by: str = "window", seed: int = 0,
          **sequence_kwargs: Any) -> tuple[MotionSequence, MotionSequence | None, MotionSequence | None]:
    """Split a dataset into train / validation / test :class:`MotionSequence` s.

    The paper holds out 500 windows for validation and 500 for test; for small
    data give fractions (``val=0.1``). Files are put in a random order (from
    ``seed``) and the held-out parts are contiguous blocks at the end of it:

    - ``by="window"``: the last ``test`` windows are the test set, the
      ``val`` windows before them (skipping any that share a frame with a test
      window) the validation set. Training windows that share any frame (input
      or target) with a validation or test window are dropped, so no held-out
      window contains a frame any training window contains.
    - ``by="file"``: whole files go to test, then to validation, until each
      has at least the wanted number of windows. A file that would leave
      training less than half of all windows is passed over (it trains) while
      other files can fill the part.

    The normaliser is fitted on the training windows only and shared by the
    validation and test sets, which are not shuffled. The training set shuffles
    with ``seed`` unless ``shuffle=False`` is passed.

    Args:
        source_or_sequence: anything :class:`MotionSequence` accepts, or a
            MotionSequence (its positions are reused, not re-read).
        val, test: windows (an int) or fractions of all windows (0 < x < 1);
            0 gives None for that part.
        by: ``"window"`` or ``"file"``.
        seed: order of the files and the training shuffle.
        **sequence_kwargs: passed to :class:`MotionSequence` (window, step,
            batch_size, targets, root, joints, joint_map, min_shared, cache_dir,
            read_workers, labels, ...). Labels follow each part's files; unfitted labels are
            fitted on all the files, so the parts share one vocabulary.

    Returns:
        ``(train, val, test)``.

    Example:
        >>> train, val, test = split("data/bvh", val=0.1, test=0.1, window=50, step=25)  # doctest: +SKIP
        >>> model.fit(train, validation_data=val)                                        # doctest: +SKIP
    """
    if by not in ("window", "file"):
        raise ValueError(f"by must be 'window' or 'file'; got {by!r}")
    unknown = set(sequence_kwargs) - set(_READ_KEYS) - set(_SEQ_KEYS)
    if unknown:
        raise TypeError(f"split() got unexpected keyword argument(s) {sorted(unknown)}")
    store, kw = _store_and_settings(source_or_sequence, sequence_kwargs)
    window, step = int(kw.get("window", 200)), int(kw.get("step", 100))
    train_shuffle = kw.pop("shuffle", True)
    if kw.get("labels") is not None:   # one object: every part gets the vocabularies of all files
        kw["labels"] = resolve_labels(kw["labels"])
    given_normalizer = kw.pop("normalizer", None)

    fi, st = window_index(store.lengths, window, step)
    n = fi.shape[0]
    n_val, n_test = _count(val, n, "val"), _count(test, n, "test")
    if n_val + n_test >= n:
        counts = [v for v in (val, test) if v]
        if counts and all(isinstance(v, float) and 0 < v < 1 for v in counts):   # fractions already
            hint = (f"{len(store.arrays)} file(s) of {int(np.sum(store.lengths))} frames make only {n} "
                    f"windows of {window} frames (step {step}): give more or longer takes, or a "
                    f"shorter window")
        else:
            hint = "use fractions such as val=0.1 for small data"
        raise ValueError(f"val={val} and test={test} take {n_val} + {n_test} of the {n} windows; "
                         f"nothing is left for training ({hint})")
    rank = _file_rank(len(store.arrays), seed)
    if by == "window":
        order = np.lexsort((st, rank[fi]))  # files in random order, windows by start
        offsets = np.concatenate([[0], np.cumsum(store.lengths)])
        span = window + 1  # a window's frames plus its target frame
        train_sel, val_sel, test_sel = _by_window(order, fi, st, offsets, span, n_val, n_test)
    else:
        train_sel, val_sel, test_sel = _by_file(fi, rank, n_val, n_test)
    if len(train_sel) == 0:
        raise ValueError("no training window is left after removing those that overlap held-out windows")

    def make(sel: np.ndarray, **extra: Any) -> MotionSequence:
        sel = np.sort(sel)  # source order, then by start
        return MotionSequence(store, _windows=(fi[sel], st[sel]), **{**kw, **extra})

    train = make(train_sel, shuffle=train_shuffle, seed=seed, normalizer=given_normalizer)
    # held-out windows are never augmented
    shared = dict(shuffle=False, normalizer=train.normalizer, normalize=train.normalizer is not None,
                  augment=None)
    val_ds = make(val_sel, **shared) if len(val_sel) else None
    test_ds = make(test_sel, **shared) if len(test_sel) else None
    return train, val_ds, test_ds


def file_split(data: str | os.PathLike, test_share: float = 0.15,
               seed: int = 0) -> tuple[list[str], list[str]]:
    """Split the ``*.bvh`` takes of a directory into (training takes, test takes), by file.

    The test takes are ``round(test_share * n)`` (at least one) files drawn with ``seed``; both
    lists come back sorted. ``benchmarks/quality.py`` and the presets use this split, so a
    preset's held-out takes are never in its training data.

    Example:
        >>> train, test = file_split("../shared/data/bvh/bandai_namco_dataset1")   # doctest: +SKIP
        >>> len(train), len(test)                                                  # doctest: +SKIP
        (148, 26)
    """
    files = sorted(str(p) for p in Path(data).glob("*.bvh"))
    if not files:
        raise ValueError(f"file_split: no .bvh files in {data}")
    if not 0 < test_share < 1:
        raise ValueError(f"file_split: test_share must be in (0, 1); found {test_share!r}")
    order = np.random.default_rng(seed).permutation(len(files))
    n_test = max(1, int(round(test_share * len(files))))
    return sorted(files[i] for i in order[n_test:]), sorted(files[i] for i in order[:n_test])


# ------------------------------------------------------------------ defaults, records, checks
#: A part with fewer batches than this gets a warning (:func:`split_warnings`).
MIN_BATCHES = 4


def default_parts(lengths: Any, window: int, step: int, *, by: str = "window",
                  seed: int = 0) -> tuple[float | int, float | int]:
    """The held-out sizes ``(val, test)`` a run uses when none are given.

    - ``by="window"``: the paper's 500 / 500 windows when there are 5,000 or more, else 10 %
      each.
    - ``by="file"``: the same, unless whole files of that size would leave less than half the
      windows (or no file) for training; then one file each for validation and test (the
      smallest file's window count: :func:`split` then takes the first file of its order that
      keeps half the windows for training).

    Args:
        lengths: frames per file (files shorter than ``window + 1`` make no window).
        window, step: the windowing.
        by: ``"window"`` or ``"file"``.
        seed: the split's seed (which files come last in its random order).

    Raises:
        ValueError: ``by="file"`` with fewer than 3 files long enough for a window; the message
            says what to pass.

    Example:
        >>> default_parts([400] * 5, 30, 15, by="file")
        (0.1, 0.1)
        >>> default_parts([300, 300, 300, 300, 2000], 30, 15, by="file")   # the big one trains
        (0.1, 0.1)
        >>> default_parts([400, 400], 30, 15, by="file")   # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ValueError: a split by file needs 3 files long enough for a window (31 frames: ...
    """
    lengths = np.asarray(lengths, dtype=np.int64)
    fi, _ = window_index(lengths, window, step)
    n = int(fi.shape[0])
    val, test = (500, 500) if n >= 5000 else (0.1, 0.1)
    if by != "file":
        return val, test
    counts = np.bincount(fi, minlength=len(lengths))
    files = _held_out_order(counts, _file_rank(len(lengths), seed))
    if len(files) < 3:
        raise ValueError(f"a split by file needs 3 files long enough for a window ({window + 1} "
                         f"frames: one each for training, validation and test); {len(files)} "
                         f"{'is' if len(files) == 1 else 'are'}: split by window (by='window', "
                         f"--split-by window), or train without validation (val=0, --val 0)")
    try:
        train_sel, _, _ = _by_file(fi, _file_rank(len(lengths), seed), _count(val, n, "val"),
                                   _count(test, n, "test"))
        if 2 * len(train_sel) >= n:
            return val, test
    except ValueError:   # no file left for training
        pass
    smallest = int(counts[files].min())   # one file each: the first that fits the budget
    return smallest, smallest


def split_record(parts: Mapping[str, Any], *, labels: Mapping[str, str] | None = None,
                 digests: Mapping[str, str] | None = None) -> dict:
    """What a run stores of its split: per part, its windows, batches and the frames it uses.

    Args:
        parts: ``{"train": seq, "val": seq_or_None, "test": seq_or_None}`` MotionSequences.
        labels: the name to record for a file label (e.g. the run directory's path of a file read
            from elsewhere); default the label itself.
        digests: a content hash per file label (recorded, so copies of a file are recognised).

    Returns:
        ``{part: {"windows": n, "batches": b, "files": [{"file": name, "digest": hash,
        "windows": k, "frames": [[start, stop], ...]}, ...]}}``; ``frames`` are the frames the
        part's windows (and their targets) cover in that file, as merged ``[start, stop)``
        ranges (Python slices). A part that is None records no windows and no files.

    Example:
        >>> train, val, test = split("data/bvh", val=0.1, test=0.1)     # doctest: +SKIP
        >>> split_record({"train": train, "val": val, "test": test})     # doctest: +SKIP
        {'train': {'windows': 412, 'batches': 13, 'files': [...]}, ...}
    """
    labels, digests = dict(labels or {}), dict(digests or {})
    out: dict[str, dict] = {}
    for part, seq in parts.items():
        if seq is None or not seq.n_windows:
            out[part] = {"windows": 0, "batches": 0, "files": []}
            continue
        fi, st = seq.index
        order = np.lexsort((st, fi))
        fi, st = fi[order], st[order]
        end = st + seq.window + 1
        new = np.ones(len(fi), dtype=bool)
        new[1:] = (fi[1:] != fi[:-1]) | (st[1:] > end[:-1])
        heads = np.flatnonzero(new)
        starts, stops, owner = st[heads], np.maximum.reduceat(end, heads), fi[heads]
        counts = np.bincount(fi, minlength=len(seq.files))
        names = seq.files
        files = []
        for f in np.unique(owner):
            mine = owner == f
            entry = {"file": labels.get(names[f], names[f])}
            if names[f] in digests:
                entry["digest"] = digests[names[f]]
            entry["windows"] = int(counts[f])
            entry["frames"] = [[int(a), int(b)] for a, b in zip(starts[mine], stops[mine])]
            files.append(entry)
        out[part] = {"windows": int(seq.n_windows), "batches": len(seq), "files": files}
    return out


def split_overlap(trained: Mapping, held_out: Mapping) -> list[dict]:
    """Frames of ``held_out``'s files that ``trained`` used: two parts of :func:`split_record`.

    Files are the same when their digests agree (copies in another folder included), or, where
    a record has no digest, when their recorded names agree. A ``trained`` entry with
    ``"match": "name"`` (a preset's training takes, known by name only) matches any held-out
    file of that file name.

    Returns:
        ``[{"file": held-out file name, "frames": [[start, stop], ...]}]``, empty when the parts
        share no frame.

    Example:
        >>> a = {"files": [{"file": "x.bvh", "digest": "d1", "frames": [[0, 100]]}]}
        >>> b = {"files": [{"file": "/data/x.bvh", "digest": "d1", "frames": [[90, 200]]}]}
        >>> split_overlap(a, b)
        [{'file': '/data/x.bvh', 'frames': [[90, 100]]}]
    """
    by_digest: dict[str, list] = {}
    by_name: dict[str, list] = {}
    by_base: dict[str, list] = {}
    for entry in trained.get("files", []):
        if entry.get("match") == "name":
            by_base.setdefault(Path(entry["file"]).name, []).extend(entry.get("frames", []))
            continue
        if entry.get("digest"):
            by_digest.setdefault(entry["digest"], []).extend(entry.get("frames", []))
        by_name.setdefault(entry["file"], []).append(entry)
    found = []
    for entry in held_out.get("files", []):
        same_name = by_name.get(entry["file"], [])
        if entry.get("digest"):
            ranges = by_digest.get(entry["digest"], []) + [
                r for e in same_name if not e.get("digest") for r in e.get("frames", [])]
        else:
            ranges = [r for e in same_name for r in e.get("frames", [])]
        ranges = ranges + by_base.get(Path(entry["file"]).name, [])
        common = [[max(a, c), min(b, d)] for a, b in entry.get("frames", []) for c, d in ranges
                  if max(a, c) < min(b, d)]
        if common:
            found.append({"file": entry["file"], "frames": sorted(common)})
    return found


def split_warnings(parts: Mapping[str, Any], *, min_batches: int = MIN_BATCHES) -> list[str]:
    """One line per part too small to mean much: fewer than ``min_batches`` batches, or one file.

    Example:
        >>> split_warnings({"train": train, "val": val})   # doctest: +SKIP
        ['the training split has 1 batch per epoch (20 windows, batch_size 32) ...']
    """
    what = {"train": "training", "val": "validation", "test": "test"}
    lines = []
    for part, seq in parts.items():
        if seq is None or not seq.n_windows:
            continue
        name = what.get(part, part)
        n_files = int(np.unique(seq.index[0]).size)
        batches = len(seq)
        if batches < min_batches:
            use = ("each epoch takes that few optimizer steps, and the normaliser and early stopping "
                   "see little data" if part == "train" else "its figures are noisy")
            lines.append(f"the {name} split has {batches} batch{'es' if batches != 1 else ''} "
                         f"({seq.n_windows} windows, batch_size {seq.batch_size}) from {n_files} "
                         f"file{'s' if n_files != 1 else ''}, fewer than {min_batches}: {use}")
        if n_files == 1:
            only = Path(seq.files[int(seq.index[0][0])]).name
            lines.append(f"the {name} split comes from one file ({only}): its figures describe "
                         f"that take alone")
    return lines
