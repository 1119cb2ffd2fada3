"""The motion-quality callback: :class:`MotionQuality` writes ``val_ijv``, ``val_mid``, ... into ``logs``.

The Keras glue (settings, which epochs are scored, the ``logs``, ``get_config``); the seeds it
holds are :mod:`motionzoo.callbacks.seeds`', one epoch's generation and scoring
:mod:`motionzoo.callbacks.figures`'. See :mod:`motionzoo.callbacks` for its place in ``fit``.
"""
from __future__ import annotations

from typing import Any

import keras
import numpy as np

from motionzoo.callbacks.figures import epoch_figures
from motionzoo.callbacks.seeds import ValidationSeeds
from motionzoo.evaluation.scoring import RETENTION_BLOCK

__all__ = ["MotionQuality"]


class MotionQuality(keras.callbacks.Callback):
    """Scores generated motion after validation: ``val_ijv``, ``val_mid``, ``val_energy``, drift, freezing.

    The seeds and their real continuations are drawn once (on the first use) and reused
    every epoch, so the figures are comparable across epochs. Which links IJV counts is
    decided then too: the links of constant length in the seeds and truths
    (:func:`motionzoo.metrics.rigid_links`; ``bones=`` overrides), as in
    :func:`motionzoo.evaluation.evaluate_models`. Per scored epoch it logs:

    - ``{prefix}ijv``: IJV over the rigid links divided by J, the total number of joints
      (the paper's Eq. 2, the table's ``IJV_avg``; reference: each seed's first frame),
      averaged over seeds and generated frames, in cm (``cm_per_unit``);
    - ``{prefix}ijv_bones``: the same per counted bone (the table's ``IJV_bones``);
    - ``{prefix}mid``: MID per seed, averaged (cm);
    - ``{prefix}energy``: energy per seed, averaged (cm^2);
    - ``{prefix}energy_gap``: ``|mean energy generated - mean energy of the real continuations|``;
    - ``{prefix}retention_worst``: the block of generated frames whose per-step motion is
      furthest from the real continuations' (1 moves like the data, ~0 frozen, >> 1 exploding;
      :func:`motionzoo.metrics.retention`); blocks of ``retention_block`` frames, default
      ``min(100, n_frames)`` so that there is always one;
    - ``{prefix}err_400ms``: mean joint position error against the real continuation at
      400 ms (cm); only when both ``n_frames`` and ``truth_frames`` reach that frame at the
      data's ``fps``, so the logs never hold NaN (at 30 fps frame 11, at 120 fps frame 47).

    Cost per scored epoch: ``n_seeds`` sequences of ``n_frames`` generated frames, i.e. in
    ``"stateful"`` mode one pass over the seed windows plus ``n_frames`` single recurrent steps
    of a batch of ``n_seeds`` (with the defaults, 8 x 100: about as much as predicting 1-2
    batches of windows); in ``"window"`` mode ``n_frames`` full forward passes of the
    window (T times more). ``every_n_epochs`` spreads it further. Measured with the defaults
    on a paper-size LSTM3 (31 joints, 1000 units, 2-core CPU): about 0.6 of one training step
    (batch 32, T=200), so well under 1% of an epoch of a few hundred steps.

    Epochs that are not scored (``every_n_epochs > 1``) repeat the last values, so CSVLogger
    has a value in every row; EarlyStopping then sees no improvement on those epochs, so give
    it ``patience >= every_n_epochs``. The first epoch is always scored.

    Args:
        validation_data: a ``motionzoo.data.MotionSequence`` (``seeds(n, f)``, ``parents``,
            ``normalizer``, ``cm_per_unit``, ``fps``) or a tuple ``(seed (N, T, 3J),
            truth (N, F, 3J), parents)`` in raw units.
        n_frames: frames generated per seed.
        n_seeds: seeds scored.
        every_n_epochs: score on epochs 0, n, 2n, ...
        mode: ``"auto"`` (the default: stateful for zoo models, window for any other Keras
            model, so the callback goes into the fit of a model of one's own),
            ``"stateful"`` or ``"window"``; see :func:`motionzoo.synthesis.generate`.
        batch_size: seeds generated together.
        cm_per_unit: centimetres per unit; default the dataset's, else 1.
        prefix: prefix of the logged names.
        truth_frames: frames of real continuation needed after each seed (default ``n_frames``;
            fewer lets short takes qualify).
        fps: frame rate for the 400 ms horizon; default the dataset's, else 120.
        retention_block: frames per retention block (>= 2); default ``min(100, n_frames)``.
        bones: links IJV counts: ``"rigid"`` (default), ``"all"``, or a bool (J,) mask / indices.

    Example:
        >>> cb = MotionQuality(val_ds, n_frames=100, n_seeds=8)                # doctest: +SKIP
        >>> model.fit(train_ds, validation_data=val_ds,                      # doctest: +SKIP
        ...           callbacks=[cb, keras.callbacks.CSVLogger("log.csv")])
    """

    def __init__(self, validation_data: Any, n_frames: int = 100, n_seeds: int = 8,
                 every_n_epochs: int = 1, mode: str = "auto", batch_size: int = 32,
                 cm_per_unit: float | None = None, prefix: str = "val_", *,
                 truth_frames: int | None = None, fps: float | None = None,
                 retention_block: int | None = None, bones: Any = "rigid"):
        super().__init__()
        for name, value in (("n_frames", n_frames), ("n_seeds", n_seeds),
                            ("every_n_epochs", every_n_epochs), ("batch_size", batch_size),
                            ("truth_frames", 1 if truth_frames is None else truth_frames)):
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise ValueError(f"MotionQuality: {name} must be an integer >= 1, found {value!r}")
        if retention_block is not None and (isinstance(retention_block, bool) or
                                            int(retention_block) != retention_block or retention_block < 2):
            raise ValueError(f"MotionQuality: retention_block must be an integer >= 2, "
                             f"found {retention_block!r}")
        self.validation_data = validation_data
        self.n_frames = int(n_frames)
        self.n_seeds = int(n_seeds)
        self.every_n_epochs = int(every_n_epochs)
        self.mode = mode
        self.batch_size = int(batch_size)
        self.cm_per_unit = cm_per_unit
        self.prefix = prefix
        self.truth_frames = None if truth_frames is None else int(truth_frames)
        self.fps = fps
        self.retention_block = (max(2, min(RETENTION_BLOCK, self.n_frames)) if retention_block is None
                                else int(retention_block))
        self.bones = bones
        self._seeds: ValidationSeeds | None = None   # drawn on the first use, then held
        self.last: dict[str, float] = {}

    @property
    def _data(self):
        """The held seeds and truths (``ValidationSeeds.data``), None before the first use."""
        return None if self._seeds is None else self._seeds.data

    def _prepare(self):
        """Draw the seeds now (once) and return their data; ``train_run`` calls it before ``fit``."""
        if self._seeds is None:
            self._seeds = ValidationSeeds.draw(self.validation_data, self.n_seeds, self.n_frames,
                                               cm_per_unit=self.cm_per_unit, truth_frames=self.truth_frames,
                                               fps=self.fps, bones=self.bones)
        return self._seeds.data

    def compute(self, model: Any = None) -> dict[str, float]:
        """Generate and score now; returns ``{prefix + "ijv": ..., ...}`` (also kept in ``last``)."""
        self._prepare()
        model = self.model if model is None else model
        self.last = epoch_figures(model, self._seeds, self.n_frames, mode=self.mode,
                                  batch_size=self.batch_size,
                                  representation=getattr(self.validation_data, "representation_", None),
                                  prefix=self.prefix, block=self.retention_block)
        return dict(self.last)

    def on_epoch_end(self, epoch: int, logs: dict | None = None) -> None:
        if epoch % self.every_n_epochs == 0 or not self.last:
            self.compute()
        if logs is not None:
            logs.update(self.last)     # in place: later callbacks and History read this dict

    def get_config(self) -> dict[str, Any]:
        """Settings (not the data) as a dict."""
        return {"n_frames": self.n_frames, "n_seeds": self.n_seeds,
                "every_n_epochs": self.every_n_epochs, "mode": self.mode,
                "batch_size": self.batch_size, "cm_per_unit": self.cm_per_unit, "prefix": self.prefix,
                "truth_frames": self.truth_frames, "fps": self.fps,
                "retention_block": self.retention_block,
                "bones": self.bones if isinstance(self.bones, str) or self.bones is None
                else np.asarray(self.bones).tolist()}
