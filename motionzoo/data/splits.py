"""Train / validation / test splits without leakage between overlapping windows."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from motionzoo.data.sequence import MotionSequence
from motionzoo.data.sources import MotionStore, load_source
from motionzoo.data.windows import window_index

_READ_KEYS = ("joints", "skeleton", "fps", "cache_dir", "verbose", "read_workers", "joint_map",
              "min_shared")
_SEQ_KEYS = ("window", "step", "batch_size", "shuffle", "targets", "normalize", "normalizer", "root",
             "up_axis", "cm_per_unit", "representation", "augment", "workers",
             "use_multiprocessing", "max_queue_size")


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
                         "for validation")
    held = np.concatenate([val_sel, test_sel])
    cs_held = _covered(offsets, fi[held], st[held], span, total)
    rest = np.setdiff1d(order, held, assume_unique=True)
    train_sel = rest[~_touches(cs_held, offsets, fi[rest], st[rest], span)]
    return train_sel, val_sel, test_sel


def _by_file(fi: np.ndarray, rank: np.ndarray, n_val: int,
             n_test: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(train, val, test) window indices: whole files from the end of the random ``rank``
    order go to test, then to validation, until each has ``n_test`` / ``n_val`` windows."""
    counts = np.bincount(fi, minlength=len(rank))
    files = np.argsort(rank)[::-1]  # from the end of the random order
    files = files[counts[files] > 0]
    cum = np.cumsum(counts[files])
    n_test_files = int(np.searchsorted(cum, n_test)) + 1 if n_test else 0
    cum_v = np.cumsum(counts[files[n_test_files:]])
    n_val_files = int(np.searchsorted(cum_v, n_val)) + 1 if n_val else 0
    test_files = files[:n_test_files]
    val_files = files[n_test_files:n_test_files + n_val_files]
    train_files = files[n_test_files + n_val_files:]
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
      has at least the wanted number of windows.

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
            read_workers, ...).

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
    given_normalizer = kw.pop("normalizer", None)

    fi, st = window_index(store.lengths, window, step)
    n = fi.shape[0]
    n_val, n_test = _count(val, n, "val"), _count(test, n, "test")
    if n_val + n_test >= n:
        raise ValueError(f"val={val} and test={test} take {n_val} + {n_test} of the {n} windows; "
                         "nothing is left for training (use fractions such as val=0.1 for small data)")
    rng = np.random.default_rng(seed)
    rank = np.empty(len(store.arrays), dtype=np.int64)
    rank[rng.permutation(len(store.arrays))] = np.arange(len(store.arrays))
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
