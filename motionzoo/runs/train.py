""":func:`train_run`: the steps of a training, from the plan to the finished run."""
from __future__ import annotations

import math
import os
import shutil
import warnings
from pathlib import Path
from typing import Any, Mapping, Sequence

import keras
import numpy as np

from motionzoo import distributed
from motionzoo._io import atomic_open, atomic_path, dump_yaml
from motionzoo._progress import resolve_verbose
from motionzoo.callbacks import TrainingSchedule
from motionzoo.models import build
from motionzoo.runs.callbacks import (
    _Checkpoint,
    _HistoryCSV,
    _iterations,
    _ResumableEarlyStopping,
    _TimeBudget,
)
from motionzoo.runs.checks import _check_positive, _whole
from motionzoo.runs.directory import (
    BEST_MODEL,
    HISTORY,
    LAST_MODEL,
    METRICS,
    NORMALIZER,
    RUN_CONFIG,
    SKELETON,
    SKIPPED,
    SPLITS,
    STATE,
    Run,
    _attach_conventions,
    _load_model,
    _read_history,
    _rewrite_training,
    _settle_pending_best,
    _truncate_history,
    _write_json,
    _write_skeleton,
    check_writable,
    load_run,
)
from motionzoo.runs.errors import RunError, TrainingDiverged, TrainingInterrupted
from motionzoo.runs.follower import _Handshake, _plan_message, _reseed_for_rank, _train_follower
from motionzoo.runs.lock import RunLock
from motionzoo.runs.plan import (
    _nothing_to_train,
    _Plan,
    _plan_new,
    _plan_resume,
    _plan_splits,
    _progress,
    model_kind,
)


def _interrupted(directory: Path, epochs_done: int, best_epoch: int | None, *, started: bool,
                 in_epoch: bool, previous_kept: bool = False) -> TrainingInterrupted:
    if previous_kept:   # --overwrite had not swapped the new run in yet
        return TrainingInterrupted(f"interrupted before the first epoch of the new run finished: "
                                   f"{directory} still holds the previous run, unchanged",
                                   directory, epochs_done, False)
    if not started:
        return TrainingInterrupted(f"interrupted before training started: nothing new was saved "
                                   f"in {directory}", directory, epochs_done,
                                   (directory / LAST_MODEL).is_file())
    if epochs_done == 0 or not (directory / LAST_MODEL).is_file():
        return TrainingInterrupted(f"interrupted during epoch 1, before any epoch finished: no "
                                   f"checkpoint was saved in {directory}; run the command again "
                                   f"to start over", directory, 0, False)
    where = f"during epoch {epochs_done + 1}" if in_epoch else f"after epoch {epochs_done}"
    best = f", {directory / BEST_MODEL} the best (epoch {best_epoch + 1})" \
        if best_epoch is not None else ""
    return TrainingInterrupted(f"interrupted {where}: {directory / LAST_MODEL} holds epoch "
                               f"{epochs_done} (the last finished){best}", directory, epochs_done,
                               True)


def train_run(model: str | os.PathLike | Mapping | None, out: str | os.PathLike, *,
              data: Any = None, synthetic: bool = False, epochs: int | None = None,
              patience: int | None = None, resume: bool = False, overwrite: bool = False,
              overrides: Mapping[str, Any] | None = None, seed: int | None = None,
              cm_per_unit: float | None = None, quality_frames: int | None = None,
              quality_seeds: int | None = None,
              time_budget: float | None = None, val: Any = None, test: Any = None,
              by: str | None = None, joints: Any = None, joint_map: Any = None,
              min_shared: float | None = None, labels: Any = None, callbacks: Sequence[Any] = (),
              verbose: Any = "auto") -> Run:
    """Train a zoo entry into a run directory with the paper's training protocol.

    Early stopping on validation MSE with the best weights restored (the paper trains "until the
    performance stopped showing any improvement"), the MotionQuality callback (``val_ijv``,
    ``val_mid``, ``val_energy`` in the history), atomic checkpoints every epoch, CSV history.

    Args:
        model: a zoo name, a YAML path or a config dict (None with ``resume``: the run's).
        out: the run directory (created).
        data: BVH files or a directory; or ``synthetic=True`` for the embedded synthetic data.
            Stored as absolute paths with a fingerprint of the files.
        synthetic: train on ``motionzoo.datasets.make_synthetic`` data written into the run.
        epochs: the most epochs to train in all (default 100; on resume the run's).
        patience: EarlyStopping patience (epochs without a lower ``val_loss``; default 5, on
            resume the run's).
        resume: continue the run in ``out`` from ``last.keras``, with its settings, normaliser
            and split. Settings given here must agree with the run's (``epochs``,
            ``patience`` and ``time_budget`` may change); differences raise RunError.
        overwrite: replace a trained run already in ``out`` (default: refuse).
        overrides: config overrides, e.g. ``{"units": 256}``.
        seed: data split and shuffling seed (default 0).
        cm_per_unit: centimetres per position unit of the data (default: unknown, metrics in the
            data's units; synthetic data: 1; CMU BVH: see docs).
        quality_frames, quality_seeds: size of the MotionQuality generation per epoch
            (default 60 frames from 8 seeds; on resume the run's: they are recorded in the run,
            and a different value is refused like any other setting).
        time_budget: stop once this many seconds have passed, between epochs only: after an
            epoch, training stops when the next epoch would not finish within the budget (judged
            by the slowest epoch so far), so no epoch is ever cut short and every epoch in
            ``history.csv`` is a whole one (the first epoch always runs to its end).
        val, test: held-out sizes (see :func:`make_splits`).
        by: split ``"window"`` (default) or ``"file"``.
        joints: ``"shared"`` to keep the joints all files share by name, or a list of names.
        joint_map: rename each file's joints first: ``"auto"``, a built-in family, a YAML file
            or a dict (see :mod:`motionzoo.data.joint_map`); the run records the map itself.
        min_shared: ``joints="shared"`` refuses to keep fewer than this fraction of the largest
            skeleton's joints (default 0.5).
        labels: label fields per take (:mod:`motionzoo.data.labels`): a preset's name
            (``"bandai"``), a CSV/JSON table, a labels config or a TakeLabels; default the
            entry's ``data.labels``. Every file is checked before anything is written, and the
            run records the config with its vocabularies (``training.labels``), which its
            MotionSequences (:func:`run_splits`) carry; a resume with other labels is refused.
            A classifier entry (``classifier_gru``) needs them: it is trained on the labelled
            windows with its per-field cross-entropy, without the next-frame callbacks
            (MotionQuality, the training schedule), keeping the epoch of the lowest ``val_loss``.
        callbacks: extra Keras callbacks, run after motionzoo's own.
        verbose: Keras' meaning: 0 silent, 1 progress bars (reading the files, each epoch),
            2 one line per stage and epoch; ``"auto"`` (default) 1, with a bar for the files
            only when reading takes a while. Bars are drawn only on a terminal: with stdout
            redirected, 1 is 2.

    Returns:
        The trained :class:`Run`; its model is the best of the whole run.

    Raises:
        RunError: the directory is unwritable or in use, holds a run (without ``resume`` or
            ``overwrite``), data are missing or changed, settings differ on resume, or a run
            file is missing or corrupt.
        TrainingDiverged: the loss became NaN; ``last.keras`` keeps the last good epoch.
        TrainingInterrupted: Ctrl-C; the message says what the directory holds.
        motionzoo.distributed.DistributedError: data-parallel only: another process of the run
            failed or was lost.

    Data-parallel training: started by ``torchrun`` (or ``motionzoo train --devices N``), every
    process calls this function with the same arguments; it joins the process group
    (:func:`motionzoo.distributed.setup`). Rank 0 plans the run, reads the data, writes the
    run directory (it alone) and sends the plan, the normaliser and the weights to the others;
    each process then trains on its shard of every batch (``batch_size`` is the global batch
    and must be divisible by the number of processes). Validation runs on every process over
    all the validation windows (Keras sums the metrics over the processes, so ``val_loss`` is
    the same mean); MotionQuality runs on rank 0 and its figures are sent to the others, so
    EarlyStopping decides alike everywhere. The data must be at the same path on every
    machine; the run directory only on rank 0's (other processes read nothing from it, except
    the synthetic data, which they find there or write into their own copy of ``out``).
    On processes other than rank 0 the returned Run has the trained model but no metrics.
    """
    directory = Path(out)
    if resume and overwrite:
        raise RunError("pass either resume (continue the run) or overwrite (replace it), not both")
    for name, value, least in (("epochs", epochs, 1), ("patience", patience, 0),
                               ("quality_frames", quality_frames, 2),
                               ("quality_seeds", quality_seeds, 0)):
        if value is not None and (_whole(value) is None or value < least):
            raise RunError(f"{name} must be a whole number >= {least}, found {value!r}")
    if cm_per_unit is not None:
        cm_per_unit = _check_positive("cm_per_unit", cm_per_unit)
    if time_budget is not None:
        _check_positive("time_budget", time_budget)
    try:
        resolve_verbose(verbose)
    except ValueError as error:
        raise RunError(str(error)) from None
    here = distributed.setup()
    if here.rank > 0:   # rank 0 writes the run; this process trains its shard
        return _train_follower(directory, here, time_budget=time_budget, callbacks=callbacks)
    handshake = _Handshake()
    created = not directory.exists()
    try:
        check_writable(directory)
        lock = RunLock(directory).acquire()
    except BaseException as error:
        handshake.fail(error)
        raise
    failed = True
    try:
        run = _train_locked(model, directory, handshake, data=data, synthetic=synthetic,
                             epochs=epochs, patience=patience, resume=resume, overwrite=overwrite,
                             overrides=dict(overrides or {}), seed=seed, cm_per_unit=cm_per_unit,
                             quality_frames=None if quality_frames is None else int(quality_frames),
                             quality_seeds=None if quality_seeds is None else int(quality_seeds),
                             time_budget=time_budget, val=val, test=test, by=by, joints=joints,
                             joint_map=_joint_map_config(joint_map), min_shared=min_shared,
                             labels=labels, callbacks=callbacks, verbose=verbose)
        failed = False
        return run
    finally:
        lock.release()
        if failed and created:
            _remove_if_empty(directory)


def _remove_if_empty(directory: Path) -> None:
    """A run refused before it wrote anything leaves no directory behind (it made it)."""
    try:
        directory.rmdir()   # only an empty directory
    except OSError:
        pass


def _joint_map_config(joint_map: Any) -> Any:
    """What a run records of ``joint_map``: a built-in map's name, or the mapping itself (a
    YAML file is read now, so the run does not depend on it later)."""
    from motionzoo.data.joint_map import resolve_joint_map

    resolved = resolve_joint_map(joint_map)
    return None if resolved is None else resolved.config


def _motion_quality(val_ds, n_frames: int, n_seeds: int):
    """MotionQuality on the validation windows, None when no window can seed it.

    The real continuation after each seed (for the error columns) is ``n_frames`` long where the
    validation takes give ``n_seeds`` windows with that much after them, else 60 or 30 frames:
    retention needs no truth, and a monitor of a few seeds keeps epochs by noise (400 frames
    after a window leave 5 of 64 seeds on dataset 1's validation takes)."""
    from motionzoo.callbacks import MotionQuality

    if val_ds is None or not val_ds.n_windows or n_seeds <= 0:
        return None
    truths = list(dict.fromkeys(min(n_frames, t) for t in (n_frames, 60, 30)))
    seeds = {t: min(val_ds.seed_count(t), n_seeds) for t in truths}
    error = None
    for truth in sorted(truths, key=lambda t: -seeds[t]):   # stable: the longest of the most seeds
        try:
            quality = MotionQuality(val_ds, n_frames=n_frames, n_seeds=n_seeds, truth_frames=truth)
            quality._prepare()   # draws the seeds now: fails here, not mid-training
            return quality
        except ValueError as err:  # validation takes shorter than the horizon
            error = err
    print(f"motionzoo: MotionQuality disabled: {error}")
    return None


def _start_run(directory: Path, plan: _Plan, train_ds: Any,
               windows: dict) -> tuple[keras.Model, list[dict]]:
    """Step 3 of a new run: build the model and write the run's artefacts (normaliser,
    skeleton, config.yaml, splits.json, skipped_files.txt) before the first epoch, into the run's place (the
    staging folder while ``overwrite`` replaces a run)."""
    directory = plan.place.directory if plan.place is not None else directory
    # the run's seed also fixes the initial weights and the training schemes' noise
    keras.utils.set_random_seed(int(plan.training.get("seed") or 0))
    conditioned = "label_embedding" in (plan.config.get("architecture") or {})
    if model_kind(plan.config) == "classifier" or conditioned:   # the run's labels and vocabularies
        net = build(plan.config, dataset=train_ds, labels=train_ds.labels.get_config())
    else:
        net = build(plan.config, dataset=train_ds)
    # model.keras / last.keras carry what generation needs (normaliser, skeleton, ...)
    _attach_conventions(net, train_ds, plan.config)
    normalizer = train_ds.normalizer
    if normalizer is not None:
        if not (np.isfinite(normalizer.mean_).all() and np.isfinite(normalizer.scale_).all()):
            raise RunError("the fitted normaliser is not finite: the data hold values "
                           "too large for float32")
        normalizer.save(directory / NORMALIZER)
    if train_ds.skeleton is not None:
        _write_skeleton(directory / SKELETON, train_ds.skeleton, train_ds.fps)
    plan.training["windows"] = windows
    if plan.splits is not None:
        _write_json(directory / SPLITS, plan.splits)
    skipped = list(getattr(train_ds, "skipped", None) or [])
    if skipped:   # the warning names the first few; the run keeps the whole list
        with atomic_open(directory / SKIPPED, "w", encoding="utf-8") as handle:
            handle.write("".join(f"{line}\n" for line in skipped))
    with atomic_open(directory / RUN_CONFIG, "w") as handle:
        handle.write(dump_yaml({"config": plan.config, "training": plan.training}))
    return net, []


def _continue_run(directory: Path, plan: _Plan, train_ds: Any,
                  windows: dict) -> tuple[keras.Model, list[dict]]:
    """Step 3 of a resume: load ``last.keras``, check it against ``state.json`` and drop the
    history rows of unfinished epochs (``plan.epochs_done`` and ``plan.state`` may move on by
    one epoch when a crash fell between the checkpoint's writes).

    Returns:
        ``(model, history rows kept)``.
    """
    if plan.training.get("windows") not in (None, windows):
        raise RunError(f"cannot resume {directory}: the split has {windows} windows where "
                       f"the run recorded {plan.training['windows']}")
    if plan.splits is not None and not (directory / SPLITS).is_file():
        _write_json(directory / SPLITS, plan.splits)   # a run from before splits were recorded
    net = _load_model(directory / LAST_MODEL)
    _attach_conventions(net, train_ds, plan.config)   # runs saved before models carried them
    saved_iterations, loaded = plan.state.get("iterations"), _iterations(net)
    if saved_iterations is not None and loaded is not None and loaded != saved_iterations:
        # last.keras was written, state.json not (a crash between the two writes): the
        # history row of that epoch came first, so last.keras holds epoch epochs_done + 1
        done, state_path = plan.epochs_done, directory / STATE
        rows = _read_history(directory / HISTORY)
        if loaded > saved_iterations and any(r.get("epoch") == done for r in rows):
            warnings.warn(f"{state_path} was not updated after epoch {done + 1} "
                          f"(interrupted between writes); {LAST_MODEL} and {HISTORY} "
                          f"hold it, so the run resumes after epoch {done + 1}",
                          stacklevel=4)
            plan.epochs_done, plan.state = done + 1, {"stopped_early": False}
            _settle_pending_best(directory, None, recovered=done + 1)
        else:
            raise RunError(f"cannot resume {directory}: {LAST_MODEL} has {loaded} "
                           f"optimizer steps but {state_path} records {saved_iterations}; "
                           f"the checkpoint and the state are out of step")
    else:   # a crash between state.json and the rename, or before state.json
        _settle_pending_best(directory, plan.state)
    return net, _truncate_history(directory / HISTORY, plan.epochs_done)


def _choose_monitor(net: Any, val_ds: Any, quality: Any) -> str:
    """``val_loss`` (``loss`` without validation windows), or the quantity the model's
    training scheme asks to monitor when MotionQuality can give it."""
    monitor = "val_loss" if val_ds is not None and val_ds.n_windows else "loss"
    from motionzoo.models.classifier import MotionClassifier

    if monitor == "val_loss" and isinstance(net, MotionClassifier):
        # a classifier: held-out cross-entropy rises from the first epoch while accuracy still
        # climbs (Bandai-Namco, docs/results.md), so the epoch kept is the most accurate one
        return "val_mean_error"
    wanted = getattr(getattr(net, "training_scheme", None), "monitor", "val_loss")
    if wanted != "val_loss" and monitor == "val_loss" and net.trainable_weights:
        if quality is None:
            print(f"motionzoo: cannot monitor {wanted} without MotionQuality; monitoring val_loss")
        else:
            monitor = wanted
    return monitor


def _repair_best(directory: Path, plan: _Plan, net: keras.Model, history: list[dict],
                 progress: Mapping, monitor: str) -> tuple[dict, list | None]:
    """A resumed run's best model: its weights, for EarlyStopping to restore.

    When ``state.json`` names a best epoch but ``model.keras`` is missing or unreadable, the
    state is made true instead: ``model.keras`` is rewritten from ``last.keras`` (``net``),
    which becomes the run's best (its epoch, its ``monitor`` value, wait 0), and ``state.json``
    and ``metrics.json`` say so, with a warning naming the lost epoch.

    Returns:
        ``(progress, best weights or None)``.
    """
    progress = dict(progress)
    if progress.get("best") is None:
        return progress, None
    best = directory / BEST_MODEL
    try:
        if not best.is_file():
            raise RunError(f"{best} is missing")
        return progress, _load_model(best).get_weights()
    except RunError as error:
        problem = str(error)
    done = plan.epochs_done
    row = next((r for r in history if r.get("epoch") == done - 1), {})
    value = float(row.get(monitor, math.nan))
    with atomic_path(best, suffix=".keras") as tmp:
        shutil.copyfile(directory / LAST_MODEL, tmp)
    lost = progress["best_epoch"]
    progress = {"best": value, "best_epoch": done - 1, "wait": 0} if math.isfinite(value) else \
        {"best": None, "best_epoch": None, "wait": 0}
    checkpoint = _Checkpoint(directory, monitor, done, value if math.isfinite(value) else math.inf,
                             done - 1)
    checkpoint.set_model(net)
    plan.state = checkpoint.state(completed=bool(plan.state.get("completed")))
    _write_json(directory / STATE, plan.state)
    _write_json(directory / METRICS, _kept_metrics(history, done - 1, done, monitor))
    warnings.warn(f"{problem}; rewrote it from {LAST_MODEL} (epoch {done}), which is now the run's "
                  f"best (kept_epoch {done} in {STATE}); the previous best, epoch {int(lost) + 1}, "
                  f"is lost", stacklevel=4)
    return progress, net.get_weights()


def _fit_callbacks(directory: Path, plan: _Plan, *, resume: bool, monitor: str, progress: Mapping,
                   quality: Any, time_budget: float | None, callbacks: Sequence[Any],
                   seed_weights: list | None = None, next_frame: bool = True):
    """Step 4: motionzoo's callbacks in their order, then the caller's (``seed_weights``: the
    resumed run's best weights, for EarlyStopping to restore; ``next_frame=False``: a
    classifier, without the training schemes' schedule).

    Returns:
        ``(callbacks, stopper, checkpoint)``.
    """
    fit_callbacks: list[keras.callbacks.Callback] = [quality] if quality is not None else []
    if monitor == "val_mean_error":   # a classifier's: the mean of its fields' val accuracies
        from motionzoo.models.classifier import MeanValAccuracy

        fit_callbacks.append(MeanValAccuracy())
    stopper = _ResumableEarlyStopping(monitor=monitor, patience=plan.patience, mode="min",
                                      restore_best_weights=True,
                                      seed={**progress, "weights": seed_weights})
    checkpoint = _Checkpoint(directory, monitor, plan.epochs_done,
                             progress["best"] if progress["best"] is not None else math.inf,
                             progress["best_epoch"] if progress["best_epoch"] is not None else -1,
                             place=plan.place)
    fit_callbacks += [TrainingSchedule()] if next_frame else []
    fit_callbacks += [
        stopper,
        _HistoryCSV(directory / HISTORY, append=resume, place=plan.place),
        checkpoint,  # after the history: state.json is the last write of an epoch
    ]
    if time_budget is not None:
        fit_callbacks.append(_TimeBudget(time_budget))
    fit_callbacks += list(callbacks)
    if distributed.world().size > 1:
        # rank 0's epoch logs (MotionQuality's figures) reach the others before EarlyStopping
        # reads them; any process's stop_training stops all of them at the same step
        fit_callbacks.insert(1 if quality is not None else 0, distributed.SyncLogs())
        fit_callbacks.append(distributed.SyncStop())
    return fit_callbacks, stopper, checkpoint


def _finish_run(directory: Path, plan: _Plan, net: keras.Model, train_ds: Any, *, resume: bool,
                stopper: Any, checkpoint: _Checkpoint) -> Run:
    """Step 6: refuse a diverged run, else write metrics.json and the final state.json."""
    epochs_done = checkpoint.epochs_done
    kept_previous = plan.place is not None and plan.place.pending
    if checkpoint.nan:
        if kept_previous:
            saved = f"no epoch finished, so {directory} still holds the previous run, unchanged"
        elif epochs_done and (directory / LAST_MODEL).is_file():
            saved = (f"the last good checkpoint is {directory / LAST_MODEL} (epoch "
                     f"{epochs_done})")
        else:
            saved = "no epoch finished, so no checkpoint was saved"
        raise TrainingDiverged(f"training of {plan.config['name']} stopped: the loss became NaN "
                               f"or infinite in epoch {epochs_done + 1}. Lower the learning "
                               f"rate (learning_rate=...) or check the data for huge values; "
                               f"{saved}")
    if kept_previous:
        raise RunError(f"training of {plan.config['name']} stopped before its first epoch finished: "
                       f"nothing was saved, and {directory} still holds the previous run, unchanged")
    # model.keras was written by the checkpoint whenever the monitor improved, so it already is
    # the best of the whole run; the weights EarlyStopping restored into `net` are the same.
    metrics = _kept_metrics(_read_history(directory / HISTORY), checkpoint.best_epoch,
                            epochs_done, checkpoint.monitor)
    _write_json(directory / METRICS, metrics)
    _write_json(directory / STATE, checkpoint.state(completed=True,
                                                    stopped_early=bool(stopper.stopped_epoch)))
    if resume:
        _rewrite_training(directory, plan.config, plan.training)
    return Run(directory, plan.config, net, train_ds.normalizer, train_ds.skeleton, metrics,
               plan.training, trained_epochs=epochs_done - checkpoint.first_epoch)


def _kept_metrics(history: list[dict], best_epoch: int, epochs_done: int, monitor: str) -> dict:
    """metrics.json: the validation figures of the epoch kept in model.keras (1-based, as the
    console counts), and those of the last epoch (last.keras) separately."""
    rows = {int(r["epoch"]): r for r in history if math.isfinite(r.get("epoch", math.nan))}

    def figures(epoch: int) -> dict:
        return {k: v for k, v in rows.get(epoch, {}).items() if k.startswith("val_")}

    kept = best_epoch if best_epoch is not None and best_epoch >= 0 else epochs_done - 1
    return {**figures(kept), "epochs": epochs_done, "kept_epoch": kept + 1, "monitor": monitor,
            "last_epoch": {"epoch": epochs_done, **figures(epochs_done - 1)}}


def _train_locked(model, directory: Path, handshake: "_Handshake", *, resume, overwrite,
                  time_budget, callbacks, verbose, **settings) -> Run:
    """The steps of :func:`train_run` once the directory is locked: plan (resolve the config
    and settings), splits, run artefacts (or the resumed checkpoint), callbacks, fit, finish."""
    plan: _Plan | None = None
    started, checkpoint, progress = False, None, {"best": None, "best_epoch": None}
    here = distributed.world()
    try:
        try:
            if resume:
                plan = _plan_resume(model, directory, **settings)
            else:
                plan = _plan_new(model, directory, overwrite=overwrite, **settings)
            # Keras' meaning (0 silent, 1 bars, 2 a line per epoch); never bars into a file
            fit_verbose = resolve_verbose(verbose)
            train_ds, val_ds, _, windows = _plan_splits(
                plan, verbose if verbose == "auto" else fit_verbose)   # "auto": a bar for long reads
            net, history = (_continue_run if resume else _start_run)(directory, plan, train_ds, windows)
            next_frame = model_kind(plan.config) != "classifier"
            quality = _motion_quality(val_ds, int(plan.training["quality_frames"]),
                                      int(plan.training["quality_seeds"])) if next_frame else None
            monitor = _choose_monitor(net, val_ds, quality)
            progress = _progress(plan.state, history, plan.epochs_done, monitor) if resume else \
                {"best": None, "best_epoch": None, "wait": 0}
            best_weights = None
            if resume:
                progress, best_weights = _repair_best(directory, plan, net, history, progress,
                                                      monitor)
            if not net.trainable_weights:
                # nothing to learn (zero_velocity); one epoch records the figures
                plan.epochs = plan.epochs_done + 1
            if resume:
                reason = _nothing_to_train(plan, progress, monitor)
                if reason is not None:
                    print(f"motionzoo: nothing to train in {directory}: {reason}")
                    handshake.send({"done": reason})
                    run = load_run(directory)
                    run.trained_epochs = 0
                    return run
            if here.size > 1 and not net.trainable_weights:
                raise RunError(f"{plan.config['name']} has no weights to train; run it in one process "
                               f"(without --devices / torchrun)")
            fit_callbacks, stopper, checkpoint = _fit_callbacks(
                directory, plan, resume=resume, monitor=monitor, progress=progress, quality=quality,
                time_budget=time_budget, callbacks=callbacks, seed_weights=best_weights,
                next_frame=next_frame)
            if here.size > 1:
                handshake.send(_plan_message(plan, net, train_ds, windows, monitor, progress, stopper))
                _reseed_for_rank(plan, here)
                train_ds = train_ds.sharded(here.rank, here.size)
            started = True
            with distributed.peer_errors(f"{directory / LAST_MODEL} holds the last finished epoch; "
                                         f"continue with --resume"):
                net.fit(train_ds, validation_data=val_ds if val_ds is not None and val_ds.n_windows
                        else None, epochs=plan.epochs, initial_epoch=plan.epochs_done,
                        callbacks=fit_callbacks, verbose=fit_verbose)
        except BaseException as error:
            handshake.fail(error)   # the other processes wait for the plan: tell them why not
            if not isinstance(error, KeyboardInterrupt):
                raise
            interrupt = error
            if isinstance(interrupt, TrainingInterrupted):
                raise
            if checkpoint is not None:
                done, best_epoch = checkpoint.epochs_done, checkpoint.best_epoch
            else:
                done, best_epoch = (plan.epochs_done if plan is not None else 0), progress.get("best_epoch")
            raise _interrupted(directory, done, best_epoch if best_epoch is not None and best_epoch >= 0
                               else None, started=started,
                               in_epoch=checkpoint is not None and checkpoint.in_epoch,
                               previous_kept=plan is not None and plan.place is not None
                               and plan.place.pending) from None
        return _finish_run(directory, plan, net, train_ds, resume=resume, stopper=stopper,
                           checkpoint=checkpoint)
    finally:
        if plan is not None and plan.place is not None:
            plan.place.discard()   # a staged run that never replaced the old one
