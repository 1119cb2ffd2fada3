"""The validation seeds :class:`~motionzoo.callbacks.MotionQuality` scores, and their reference figures.

:class:`ValidationSeeds` is drawn once, on the callback's first use, and held: every epoch
generates from the same seeds and compares against the same real continuations, so the
figures are comparable across epochs. What it decides then is what
:func:`motionzoo.evaluation.evaluate_models` decides for a table: the links IJV counts (rigid
in the seeds and truths), the mean step of real motion (retention's reference) and which
position-error horizons the frames reach.

Example:
    >>> import numpy as np
    >>> seed, truth = np.zeros((2, 4, 6)), np.zeros((2, 3, 6))
    >>> seed[..., 3] = truth[..., 3] = 1.0                     # 2 joints, one still bone of length 1
    >>> seeds = ValidationSeeds.draw((seed, truth, [-1, 0]), n_seeds=8, n_frames=3)
    >>> seeds.bones.tolist(), seeds.truth_energy, seeds.reference_step, seeds.horizons_ms
    ([1], 0.0, None, ())
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from motionzoo import metrics
from motionzoo.evaluation.seeds import EvaluationData, resolve_bones, resolve_data

__all__ = ["ValidationSeeds"]


@dataclass(frozen=True)
class ValidationSeeds:
    """Seeds, real continuations and the reference figures of one :class:`MotionQuality`.

    Attributes:
        data: the seeds (N, T, 3J), truths (N, F, 3J), skeleton, normaliser, scale and frame
            rate (:func:`motionzoo.evaluation.resolve_data`).
        bones: indices of the joints whose links IJV counts.
        truth_energy: mean energy of the real continuations (cm^2), for ``energy_gap``.
        reference_step: mean per-frame step of the real continuations (cm), retention's
            reference; None when they do not move (or have one frame).
        horizons_ms: the position-error horizons logged: (400,) when both the generated and
            the true frames reach 400 ms, else ().
    """

    data: EvaluationData
    bones: np.ndarray
    truth_energy: float
    reference_step: float | None
    horizons_ms: tuple[int, ...]

    @classmethod
    def draw(cls, validation_data: Any, n_seeds: int, n_frames: int, *, cm_per_unit: float | None = None,
             truth_frames: int | None = None, fps: float | None = None,
             bones: Any = "rigid") -> "ValidationSeeds":
        """Draw the seeds from ``validation_data`` and compute the reference figures.

        Args:
            validation_data: a ``MotionSequence`` or a tuple ``(seed, truth, parents)`` (see
                :class:`~motionzoo.callbacks.MotionQuality`).
            n_seeds, n_frames: seeds scored and frames generated per seed.
            cm_per_unit, truth_frames, fps: as :func:`motionzoo.evaluation.resolve_data`.
            bones: links IJV counts, as :func:`motionzoo.evaluation.resolve_bones`.
        """
        data = resolve_data(validation_data, n_seeds, n_frames, cm_per_unit=cm_per_unit,
                            what="validation_data", truth_frames=truth_frames, fps=fps)
        mask, _ = resolve_bones(bones, data)
        cm = data.cm_per_unit
        truth_energy = float(np.mean(metrics.energy(data.truth, scale=cm)))
        ref = metrics.mean_step(data.truth, scale=cm) if data.truth.shape[1] >= 2 else float("nan")
        reach = min(int(n_frames), data.truth.shape[1])
        horizons = (400,) if metrics.horizon_frame(400, data.fps) < reach else ()
        return cls(data=data, bones=np.flatnonzero(mask), truth_energy=truth_energy,
                   reference_step=ref if np.isfinite(ref) and ref > 0 else None, horizons_ms=horizons)
