"""Motion quality during training: IJV / MID / energy / drift of generated motion, written into ``logs``.

:class:`MotionQuality` generates from a fixed set of validation seeds at the end of
an epoch and adds ``val_ijv``, ``val_ijv_bones``, ``val_mid``, ``val_energy``,
``val_energy_gap``, ``val_retention_worst`` and ``val_err_400ms`` to the epoch's ``logs``
dict, in place, so callbacks after it see them:

    model.fit(train_ds, validation_data=val_ds, epochs=50, callbacks=[
        MotionQuality(val_ds, n_frames=100, n_seeds=8),        # first: it fills the logs
        keras.callbacks.EarlyStopping(monitor="val_ijv", mode="min", patience=5,
                                      restore_best_weights=True),
        keras.callbacks.ModelCheckpoint("best.keras", monitor="val_ijv", mode="min",
                                        save_best_only=True),
        keras.callbacks.CSVLogger("log.csv"),
    ])

Keras calls callbacks in list order with one shared ``logs`` dict, so
**MotionQuality must come before** EarlyStopping, ModelCheckpoint and CSVLogger.
``History`` (``fit``'s return value) is always appended last by Keras and sees them anyway.
Pass ``mode="min"`` to EarlyStopping / ModelCheckpoint: Keras 3 infers the direction only
for ``loss`` and compiled metrics and raises a ValueError for any other name.

The package, one concept per module:

- :mod:`~motionzoo.callbacks.quality`: :class:`MotionQuality`, the Keras callback (settings,
  when to score, the ``logs``, ``get_config``);
- :mod:`~motionzoo.callbacks.seeds`: :class:`~motionzoo.callbacks.seeds.ValidationSeeds`, the
  seeds, real continuations and reference figures drawn once and held for every epoch;
- :mod:`~motionzoo.callbacks.figures`: generating from those seeds and scoring it, one epoch's
  figures as ``logs`` entries;
- :mod:`~motionzoo.callbacks.schedule`: :class:`TrainingSchedule`, the epoch for a model's
  training-scheme schedules.
"""
from __future__ import annotations

from motionzoo.callbacks.quality import MotionQuality
from motionzoo.callbacks.schedule import TrainingSchedule

__all__ = ["MotionQuality", "TrainingSchedule"]
