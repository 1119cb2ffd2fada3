"""Scoring generated motion: IJV per frame / joint / sample, MID, energy, errors, retention, feet.

:func:`score_motion` is the raw material of the table (:mod:`motionzoo.evaluation.columns`
turns it into one row) and of :class:`motionzoo.callbacks.MotionQuality`'s figures.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from motionzoo import metrics

__all__ = ["score_motion", "HORIZONS_MS", "RETENTION_BLOCK"]

HORIZONS_MS = metrics.MARTINEZ_HORIZONS_MS
RETENTION_BLOCK = 100

# samples scored together: bounds the (chunk, F, K, 3) temporaries of IJV
_SCORE_CHUNK = 64


def score_motion(frames: np.ndarray, seed: np.ndarray, parents, cm_per_unit: float = 1.0, *,
                 bones: Any = None, normalize: str = "bones", truth: np.ndarray | None = None,
                 fps: float | None = None, horizons_ms: Sequence[int] = HORIZONS_MS,
                 reference_speed: float | None = None, block: int = RETENTION_BLOCK,
                 feet: Any = None, joint_names: Sequence[str] | None = None, up: Any = "y") -> dict:
    """Per-sample / per-frame / per-bone metrics of generated frames (the raw material of the table).

    Args:
        frames: (N, F, 3J) generated (or true) frames in raw units.
        seed: (N, T, 3J) the seeds they continue; each seed's first frame is the IJV reference.
        parents: (J,) parent per joint.
        cm_per_unit: scale to centimetres.
        bones: links IJV counts (bool (J,) mask or indices; default every joint with a parent).
        normalize: ``"bones"`` (default: ``ijv_per_frame`` / ``ijv_per_sample`` are means per
            counted bone, as before) or ``"paper"`` (divided by J, Table 1's ``IJV_avg``).
        truth: (N, F', 3J) true continuations: adds ``position_error`` (needs ``fps``).
        fps: frame rate, for the position-error horizons.
        horizons_ms: position-error horizons in milliseconds.
        reference_speed: mean step of real motion in cm (``metrics.mean_step(truth, cm)``):
            adds ``retention`` per block of ``block`` frames.
        block: frames per retention block.
        feet: foot joints (a ``motionzoo.feet.Feet``, names or indices; None: no foot figures):
            with ``fps``, adds the foot figures of :func:`motionzoo.feet.foot_scores` (contacts,
            ground and thresholds from each seed) under ``"feet"``.
        joint_names: (J,) names, to resolve ``feet`` given as names.
        up: the up axis of the positions (``"y"``).

    Returns:
        dict with ``ijv_per_frame`` (F,) mean over samples, ``ijv_per_sample`` (N,) mean over
        frames (both per ``normalize``), ``ijv_bones_per_sample`` (N,) per counted bone,
        ``ijv_per_joint`` (K,) mean over samples and frames (bones in
        ``metrics.bone_joints(parents, bones)`` order), ``bones`` (K,) those joints, ``mid`` (N,),
        ``energy`` (N,); with ``truth`` and ``fps``, ``position_error`` {ms: cm}; with
        ``reference_speed``, ``retention`` (n_blocks,) (empty when no block is long enough).

    Example:
        >>> import numpy as np
        >>> seed = np.zeros((1, 2, 6)); seed[..., 3] = 1.0               # 2 joints, bone length 1
        >>> gen = np.zeros((1, 3, 6)); gen[..., 3] = [1.0, 2.0, 2.0]      # grows to 2 at frame 1
        >>> s = score_motion(gen, seed, [-1, 0], normalize="paper", truth=seed[:, :1].repeat(3, 1),
        ...                  fps=25, horizons_ms=(40, 80))
        >>> s["ijv_per_frame"].tolist(), s["ijv_bones_per_sample"].tolist()   # paper: / J=2
        ([0.0, 0.5, 0.5], [0.6666666666666666])
        >>> s["position_error"][40], s["position_error"][80]              # frames 0 and 1
        (0.0, 0.5)
    """
    frames = np.asarray(frames, dtype=np.float64)
    seed = np.asarray(seed, dtype=np.float64)
    parents = np.asarray(parents)
    if normalize not in ("bones", "paper"):
        raise ValueError(f"normalize: expected 'bones' or 'paper', found {normalize!r}")
    joints = metrics.bone_joints(parents, bones)
    J = parents.size
    n, f = frames.shape[:2]
    factor = 1.0 if normalize == "bones" else joints.size / J     # per-bone mean -> paper's 1/K
    per_sample = np.empty(n)
    per_frame = np.zeros(f)
    per_joint = np.zeros(joints.size)
    for start in range(0, n, _SCORE_CHUNK):
        sl = slice(start, start + _SCORE_CHUNK)
        err = metrics.ijv(frames[sl], parents, seed[sl, 0], per_joint=True, scale=cm_per_unit,
                          bones=joints)                                          # (c, F, K)
        per_sample[sl] = err.mean(axis=(1, 2))
        per_frame += err.mean(axis=2).sum(axis=0)
        per_joint += err.sum(axis=(0, 1))
    out = {
        "ijv_per_frame": per_frame / n * factor,
        "ijv_per_joint": per_joint / (n * f),
        "ijv_per_sample": per_sample * factor,
        "ijv_bones_per_sample": per_sample,
        "bones": joints,
        "mid": np.atleast_1d(metrics.mid(frames, scale=cm_per_unit)),
        "energy": np.atleast_1d(metrics.energy(frames, scale=cm_per_unit)),
    }
    if truth is not None and fps is not None:
        out["position_error"] = metrics.position_error(frames, np.asarray(truth, dtype=np.float64), fps,
                                                       horizons_ms, scale=cm_per_unit)
    if reference_speed is not None:
        if f >= 2:
            out["retention"] = metrics.retention(frames, reference_speed, block=block, scale=cm_per_unit)
        else:
            out["retention"] = np.zeros(0)
    if feet is not None and fps is not None and f >= 2 and seed.shape[1] >= 2:
        from motionzoo.feet import foot_scores

        if np.isfinite(frames).all():
            out["feet"] = foot_scores(frames, seed, parents, joint_names, fps=fps, up=up, feet=feet,
                                      scale=cm_per_unit)
        else:                                        # diverged: NaN figures, as IJV's
            nan = np.full(n, np.nan)
            out["feet"] = {"skate_travel": nan, "skate_steps": np.ones(n), "contact_share": nan,
                           "penetration": nan, "below_ground": nan}
    return out
