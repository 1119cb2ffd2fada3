"""One epoch's motion-quality figures: generate from the held seeds, score, name them for ``logs``.

:func:`epoch_figures` is what :meth:`motionzoo.callbacks.MotionQuality.compute` runs; the
figures and their names are listed in the :class:`~motionzoo.callbacks.MotionQuality` docstring.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from motionzoo import metrics
from motionzoo.callbacks.seeds import ValidationSeeds
from motionzoo.evaluation.scoring import score_motion

__all__ = ["epoch_figures"]

# the largest retention_gap logged (a frozen block's |log(retention)| is unbounded)
_GAP_CAP = 10.0


def epoch_figures(model: Any, seeds: ValidationSeeds, n_frames: int, *, mode: str = "auto",
                  batch_size: int = 32, representation: Any = None, prefix: str = "val_",
                  block: int = 100) -> dict[str, float]:
    """Generate ``n_frames`` from every seed with ``model`` and score them: ``{prefix + "ijv": ...}``.

    Args:
        model: the model being trained (a model that carries its conventions uses its own
            normaliser and representation; any other, the seeds' normaliser and
            ``representation``).
        seeds: the held seeds and reference figures.
        n_frames: frames generated per seed.
        mode, batch_size: as :func:`motionzoo.synthesis.generate`.
        representation: the validation data's frame representation (``representation_``).
        prefix: prefix of the names.
        block: frames per retention block.

    Returns:
        ``ijv``, ``ijv_bones``, ``mid``, ``energy``, ``energy_gap``; ``retention_worst`` and
        ``retention_gap`` when a block is scored; ``err_400ms`` when it is reached; each name
        with ``prefix``. A generation that diverges is scored as it is (NaN figures).
    """
    from motionzoo.conventions import get_conventions
    from motionzoo.synthesis import generate  # late: synthesis imports keras ops machinery

    data = seeds.data
    if get_conventions(model) is not None:   # the model's own normaliser and representation
        normalizer, representation = None, None
    else:
        normalizer = data.normalizer
    from motionzoo.synthesis import GenerationDiverged

    try:
        frames = generate(model, data.seed, n_frames, mode=mode, batch_size=batch_size,
                          normalizer=normalizer, verbose=0, representation=representation,
                          parents=data.parents, labels=data.labels_for(model))
    except GenerationDiverged as error:   # NaN figures: training's own NaN check reports it
        frames = np.asarray(error.frames, dtype=np.float64)
    s = score_motion(frames, data.seed, data.parents, data.cm_per_unit, bones=seeds.bones,
                     normalize="paper", truth=data.truth, fps=data.fps, horizons_ms=seeds.horizons_ms,
                     reference_speed=seeds.reference_step, block=block)
    e = float(s["energy"].mean())
    p = prefix
    out = {
        p + "ijv": float(s["ijv_per_sample"].mean()),
        p + "ijv_bones": float(s["ijv_bones_per_sample"].mean()),
        p + "mid": float(s["mid"].mean()),
        p + "energy": e,
        p + "energy_gap": abs(e - seeds.truth_energy),
    }
    worst = metrics.worst_retention(s.get("retention", []))
    if np.isfinite(worst):
        out[p + "retention_worst"] = worst
        # how far the worst block is from the data's motion, in either direction (0: like the
        # data; capped for frozen blocks): a figure to monitor, lower is better
        out[p + "retention_gap"] = float(min(abs(np.log(max(worst, 1e-12))), _GAP_CAP))
    for ms, value in s.get("position_error", {}).items():
        out[f"{p}err_{ms}ms"] = float(value)
    return out
