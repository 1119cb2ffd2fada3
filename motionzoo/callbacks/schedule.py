"""Training schedules: :class:`TrainingSchedule` tells the model which epoch it is in."""
from __future__ import annotations

import keras

__all__ = ["TrainingSchedule"]


class TrainingSchedule(keras.callbacks.Callback):
    """Tells the model which epoch it is in, for its training scheme's schedules.

    A zoo model's scheduled sampling (teacher-forcing ratio) and input-noise curriculum
    (see :mod:`motionzoo.models.schemes`) read ``model.training_epoch``; this callback sets
    it at the start of every epoch (the absolute epoch, so ``initial_epoch`` on resume is
    honoured). ``motionzoo train`` adds it; add it to your own ``fit`` calls for entries
    with a schedule. Models without ``training_epoch`` are left alone.

    Example:
        >>> model.fit(train_ds, epochs=20, callbacks=[TrainingSchedule()])   # doctest: +SKIP
    """

    def on_epoch_begin(self, epoch: int, logs: dict | None = None) -> None:
        if hasattr(self.model, "training_epoch"):
            self.model.training_epoch = int(epoch)
