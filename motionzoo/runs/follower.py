"""Data-parallel training: rank 0's handshake and the processes that follow its plan."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import keras
import numpy as np

from motionzoo import distributed
from motionzoo.callbacks import TrainingSchedule
from motionzoo.models import build
from motionzoo.runs.callbacks import _ResumableEarlyStopping, _TimeBudget
from motionzoo.runs.directory import SYNTHETIC_DATA, Run, _attach_conventions
from motionzoo.runs.fingerprint import _run_source
from motionzoo.runs.plan import _Plan, _plan_splits


class _Handshake:
    """Rank 0's one message to the other processes before training: the plan, or why not."""

    def __init__(self):
        self.sent = distributed.world().size == 1   # one process: nobody to tell

    def send(self, message: dict) -> None:
        if not self.sent:
            self.sent = True
            distributed.broadcast_object(message)

    def fail(self, error: BaseException) -> None:
        if not self.sent:
            detail = str(error) or type(error).__name__
            if isinstance(error, KeyboardInterrupt):
                detail = "interrupted (Ctrl-C)"
            try:
                self.send({"error": " ".join(detail.split())[:500]})
            except Exception:  # noqa: BLE001 - the group itself may be gone; the error stands
                pass


def _plan_message(plan: _Plan, net: keras.Model, train_ds: Any, windows: dict, monitor: str,
                  progress: Mapping, stopper: Any) -> dict:
    """What the other processes need to train exactly like rank 0: no file is read there."""
    optimizer = getattr(net, "optimizer", None)
    staged = plan.place.staging if plan.place is not None else None
    return {"config": plan.config, "training": plan.training, "epochs": plan.epochs,
            # where rank 0 wrote the synthetic data while --overwrite stages the run
            "files_dir": None if staged is None else str(staged),
            "patience": plan.patience, "epochs_done": plan.epochs_done, "state": plan.state,
            "windows": windows, "monitor": monitor, "progress": dict(progress),
            "normalizer": train_ds.normalizer, "weights": net.get_weights(),
            "optimizer": [np.asarray(v.numpy()) for v in optimizer.variables] if optimizer else [],
            "best_weights": stopper._seed.get("weights")}


def _reseed_for_rank(plan: _Plan, here: Any) -> None:
    """Per-process noise (training schemes' input noise, dropout) once the weights are equal:
    with one seed every process would draw the same noise for different windows."""
    keras.utils.set_random_seed(int(plan.training.get("seed") or 0) + 7919 * here.rank)


def _train_follower(directory: Path, here: Any, *, time_budget: float | None,
                    callbacks: Sequence[Any]) -> Run | None:
    """A data-parallel process other than rank 0: train its shard with rank 0's plan.

    Writes nothing into ``directory``; returns None when rank 0 found nothing to train.
    """
    message = distributed.broadcast_object(None)
    if "error" in message:
        raise distributed.PeerStopped(f"process {here.rank} of {here.size}: rank 0 stopped before "
                                      f"training: {message['error']}")
    if "done" in message:
        return None
    plan = _Plan(message["config"], dict(message["training"]), None, message["epochs"],
                 message["patience"], message["normalizer"], message["epochs_done"],
                 message["state"])
    staged = message.get("files_dir")
    files = Path(staged) if staged and (Path(staged) / SYNTHETIC_DATA).is_dir() else directory
    if plan.training.get("synthetic") and not (files / SYNTHETIC_DATA).is_dir():
        # another machine, without rank 0's run directory: the same takes (deterministic from
        # the seed; _run_source checks their fingerprint against rank 0's)
        from motionzoo.datasets import make_synthetic

        make_synthetic(files / SYNTHETIC_DATA, seed=int(plan.training.get("seed") or 0))
    plan.source = _run_source(files, plan.training)
    train_ds, val_ds, _, windows = _plan_splits(plan, 0)   # rank 0 reports the reading
    if windows != message["windows"]:
        raise distributed.DistributedError(
            f"process {here.rank} of {here.size}: the data split here has {windows} windows, rank "
            f"0's has {message['windows']}: the data differ between the machines")
    keras.utils.set_random_seed(int(plan.training.get("seed") or 0))
    net = build(plan.config, dataset=train_ds)
    _attach_conventions(net, train_ds, plan.config)
    _receive_state(net, message, here)
    _reseed_for_rank(plan, here)
    progress = message["progress"]
    stopper = _ResumableEarlyStopping(monitor=message["monitor"], patience=plan.patience,
                                      mode="min", restore_best_weights=True,
                                      seed={**progress, "weights": message["best_weights"]})
    fit_callbacks: list[keras.callbacks.Callback] = [distributed.SyncLogs(), TrainingSchedule(),
                                                      stopper]
    if time_budget is not None:
        fit_callbacks.append(_TimeBudget(time_budget))
    fit_callbacks += [*callbacks, distributed.SyncStop()]
    with distributed.peer_errors("rank 0's run directory holds the last finished epoch"):
        net.fit(train_ds.sharded(here.rank, here.size),
                validation_data=val_ds if val_ds is not None and val_ds.n_windows else None,
                epochs=plan.epochs, initial_epoch=plan.epochs_done, callbacks=fit_callbacks,
                verbose=0)
    return Run(directory, plan.config, net, train_ds.normalizer, train_ds.skeleton, {},
               plan.training)


def _receive_state(net: keras.Model, message: Mapping, here: Any) -> None:
    """Rank 0's weights and optimizer state (a resumed run's included) into ``net``."""
    weights, slots = message["weights"], message["optimizer"]
    optimizer = getattr(net, "optimizer", None)
    variables = list(optimizer.variables) if optimizer is not None else []
    if len(weights) != len(net.get_weights()) or len(slots) != len(variables):
        raise distributed.DistributedError(
            f"process {here.rank} of {here.size}: the model built here has "
            f"{len(net.get_weights())} weights and {len(variables)} optimizer variables, rank "
            f"0's has {len(weights)} and {len(slots)}")
    net.set_weights(weights)
    for variable, value in zip(variables, slots):
        variable.assign(value)
