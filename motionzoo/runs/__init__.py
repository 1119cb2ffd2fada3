"""Training runs: one directory per run, holding everything needed to resume, evaluate or generate.

One concept per module: :mod:`~motionzoo.runs.directory` (the run directory, its files,
:class:`Run`, :func:`load_run`), :mod:`~motionzoo.runs.lock`, :mod:`~motionzoo.runs.callbacks`
(time budget, history, checkpoint, resumable early stopping), :mod:`~motionzoo.runs.fingerprint`
(data fingerprints and sources), :mod:`~motionzoo.runs.checks` (config checks),
:mod:`~motionzoo.runs.plan` (resume planning, differences, splits), :mod:`~motionzoo.runs.staging`
(``overwrite``'s staging folder), :mod:`~motionzoo.runs.train` (:func:`train_run`) and
:mod:`~motionzoo.runs.follower` (the data-parallel processes other than rank 0).

A run directory contains:

    config.yaml       the resolved zoo config (overrides applied) and how the run was trained:
                      the data's absolute paths and fingerprint (files, bytes, content hash),
                      seed, split, cm_per_unit, the overrides and the split's window counts
    model.keras       the best model of the whole run (lowest validation loss), resumes included
    last.keras        the model after the latest finished epoch, optimizer state included
                      (what ``resume=True`` continues from)
    normalizer.json   the fitted Normalizer (reused, never refitted, on resume)
    skeleton.bvh      the skeleton (one rest frame), so output can be written back as BVH
    history.csv       one row per epoch, as Keras' CSVLogger writes it: loss, val_loss, val_ijv, ...
    state.json        epochs finished, the best value and epoch (0-based), EarlyStopping's wait
                      count; kept_epoch / last_epoch (1-based, as the console counts) and files
                      say which epoch model.keras and last.keras hold
    metrics.json      the validation figures of the kept epoch (kept_epoch), and of the last
                      epoch under last_epoch
    splits.json       the train / val / test files (content digests) and the frame ranges each
                      part's windows cover (:func:`read_splits`; ``motionzoo info RUN``)
    .lock             present while a training writes the directory (holds its pid)

Guarantees:

- Every file is written atomically. After each epoch the history row, the new best (when the
  epoch is the best) as ``.model.pending-<epoch>.keras`` and ``last.keras`` are written before
  ``state.json``, which names the pending file (``best_pending``); then it is renamed to
  ``model.keras``. So ``state.json`` only ever describes files already on disk and
  ``model.keras`` never holds an epoch it does not name; a crash between the writes resumes
  from the epoch ``state.json`` names (a resume renames or removes a pending file).
- Only one training writes a run directory at a time (an exclusive ``flock`` on ``.lock``,
  released on any exit; a lock left by a dead process is not held and is taken over).
- Training into a directory that already holds a trained run is refused unless
  ``resume=True`` (continue it) or ``overwrite=True`` (replace it). ``overwrite`` checks the
  model, config, overrides, data and options first, then builds the new run in a staging
  folder beside the old one (``.<name>.new-<pid>``) and swaps it in when its first epoch has
  finished; until then the old run is intact whatever fails (an error, Ctrl-C, a NaN loss).
  Other files in the directory (notes, evaluation outputs) are kept.
- ``resume=True`` continues with the run's own settings, normaliser and split, and refuses
  settings that differ from the run's (a different model, overrides, data, seed, split,
  cm_per_unit, quality_frames or quality_seeds), naming each difference; ``epochs``,
  ``patience`` and ``time_budget`` may change. New columns a resume logs are added to
  ``history.csv`` (its header becomes the union).
  EarlyStopping continues from the run's best value and wait count, and ``model.keras``
  stays the best over the whole run.
- Missing or corrupt files raise :class:`RunError` naming the file and what is wrong (a
  resume without ``history.csv`` too); an unreadable ``model.keras`` falls back to
  ``last.keras`` with a warning (a resume rewrites it from ``last.keras``, which becomes the
  kept epoch in ``state.json`` and ``metrics.json``), an unreadable ``metrics.json`` is
  ignored with a warning.
- ``time_budget`` stops between epochs only, never inside one (see :class:`_TimeBudget`).

Example:
    >>> from motionzoo.runs import train_run, load_run
    >>> run = train_run("lstm3_small", "runs/lstm3", synthetic=True, epochs=2)   # doctest: +SKIP
    >>> run = load_run("runs/lstm3")                                               # doctest: +SKIP
    >>> run.model, run.normalizer, run.skeleton                                    # doctest: +SKIP
"""
from __future__ import annotations

from motionzoo.runs.checks import check_config
from motionzoo.runs.directory import (
    BEST_MODEL,
    HISTORY,
    LAST_MODEL,
    LOCK,
    METRICS,
    NORMALIZER,
    PENDING_BEST,
    RUN_CONFIG,
    SKELETON,
    SPLITS,
    STATE,
    SYNTHETIC_DATA,
    Run,
    check_writable,
    load_run,
)
from motionzoo.runs.errors import RunError, TrainingDiverged, TrainingInterrupted
from motionzoo.runs.fingerprint import data_fingerprint
from motionzoo.runs.lock import RunLock
from motionzoo.runs.plan import (
    SPLIT_FIELDS,
    describe_run,
    held_out_seed,
    make_splits,
    overlap_lines,
    read_splits,
    run_splits,
)
from motionzoo.runs.train import train_run

__all__ = [
    "BEST_MODEL", "HISTORY", "LAST_MODEL", "LOCK", "METRICS", "NORMALIZER", "PENDING_BEST", "RUN_CONFIG",
    "SKELETON", "SPLITS", "SPLIT_FIELDS", "STATE", "SYNTHETIC_DATA", "Run", "RunError", "RunLock",
    "TrainingDiverged", "TrainingInterrupted", "check_config", "check_writable", "data_fingerprint",
    "describe_run", "held_out_seed", "load_run", "make_splits", "overlap_lines", "read_splits", "run_splits",
    "train_run",
]
