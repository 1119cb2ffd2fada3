"""What an evaluation scores: seeds, their true continuations and the skeleton facts, resolved once.

:func:`resolve_data` draws the seeds and truths from a dataset or takes them from a tuple;
:func:`resolve_bones` decides which links IJV counts (the rigid ones in the real frames) and
:func:`resolve_feet` which joints are feet. :func:`motionzoo.evaluation.evaluate_models` and
:class:`motionzoo.callbacks.MotionQuality` both start here, so their figures agree.

Example:
    >>> import numpy as np
    >>> seed, truth = np.zeros((2, 4, 6)), np.zeros((2, 3, 6))
    >>> seed[..., 3] = truth[..., 3] = 1.0                     # 2 joints, one bone of length 1
    >>> data = resolve_data((seed, truth, [-1, 0]), n_seeds=8, n_frames=3)
    >>> data.seed.shape, data.truth.shape, data.fps, data.fps_known
    ((2, 4, 6), (2, 3, 6), 120.0, False)
    >>> mask, how = resolve_bones("rigid", data)
    >>> mask.tolist(), how
    ([False, True], 'rigid')
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from motionzoo import metrics

__all__ = ["EvaluationData", "resolve_data", "resolve_bones", "resolve_feet", "DEFAULT_FPS"]

# frame rate assumed when neither the data nor the caller gives one (the paper's, and
# MotionSequence's default for array sources)
DEFAULT_FPS = 120.0


@dataclass
class EvaluationData:
    """The seeds and real continuations every model is scored on (from :func:`resolve_data`)."""

    seed: np.ndarray            # (N, T, 3J) raw units
    truth: np.ndarray           # (N, F_truth, 3J) raw units
    parents: np.ndarray         # (J,)
    joint_names: list[str] | None
    normalizer: Any
    cm_per_unit: float
    fps: float = DEFAULT_FPS
    fps_known: bool = False
    # {field: [label per seed]} of a labelled dataset's seeds (None without labels): what a
    # conditioned model is asked to continue each seed as
    labels: dict | None = None

    def labels_for(self, model: Any) -> dict | None:
        """The seeds' labels when ``model`` is conditioned on labels, else None."""
        return self.labels if getattr(model, "conditioning", None) is not None else None


def resolve_data(data: Any, n_seeds: int, n_frames: int, *, cm_per_unit: float | None = None,
                 normalizer: Any = None, what: str = "test_data", truth_frames: int | None = None,
                 fps: float | None = None) -> EvaluationData:
    """Seeds, ground-truth continuations and skeleton facts from a dataset or a tuple.

    Args:
        data: a ``motionzoo.data.MotionSequence`` (anything with ``seeds(n, f)``,
            ``parents``; optional ``normalizer``, ``cm_per_unit``, ``joint_names``, ``fps``), or a
            tuple ``(seed (N, T, 3J), truth (N, F, 3J), parents[, joint_names])`` in raw units
            (the first ``n_seeds`` samples and ``truth_frames`` frames of truth are used).
        n_seeds, n_frames: how many seeds and generated frames.
        cm_per_unit: overrides the dataset's; default the dataset's, else 1.
        normalizer: overrides the dataset's.
        what: the argument name used in error messages.
        truth_frames: frames of real continuation needed after each seed; default ``n_frames``.
        fps: overrides the dataset's frame rate; default the dataset's, else 120.
    """
    need = int(n_frames) if truth_frames is None else int(truth_frames)
    need_name = "n_frames" if truth_frames is None else "truth_frames"
    if need < 1:
        raise ValueError(f"{what}: {need_name} must be >= 1, found {need}")
    if hasattr(data, "seeds") and hasattr(data, "parents"):
        parents = data.parents
        if parents is None:
            raise ValueError(
                f"{what}: the dataset has no skeleton (parents is None); IJV needs the parent of "
                f"every joint: build it from BVH files or pass skeleton=")
        seed, truth = data.seeds(n_seeds, need)
        labels = _seed_label_names(data, n_seeds, need)
        names = getattr(data, "joint_names", None)
        if normalizer is None:
            normalizer = getattr(data, "normalizer", None)
        if cm_per_unit is None:
            cm_per_unit = getattr(data, "cm_per_unit", None)
        if fps is None:
            fps = getattr(data, "fps", None)
    elif isinstance(data, (tuple, list)) and len(data) in (3, 4):
        labels = None
        seed, truth, parents = (np.asarray(a) for a in data[:3])
        names = list(data[3]) if len(data) == 4 and data[3] is not None else None
        seed, truth = seed[:n_seeds], truth[:n_seeds]
        if truth.ndim != 3 or truth.shape[1] < need:
            raise ValueError(
                f"{what}: truth must be (N, F, 3J) with F >= {need_name}={need}, found shape {truth.shape}")
        truth = truth[:, :need]
    else:
        raise TypeError(
            f"{what}: expected a MotionSequence (with .seeds() and .parents) or a tuple "
            f"(seed, truth, parents[, joint_names]), found {type(data).__name__}")
    seed = np.asarray(seed, dtype=np.float64)
    truth = np.asarray(truth, dtype=np.float64)
    parents = np.asarray(parents, dtype=np.int64)
    J = parents.size
    if seed.ndim != 3 or seed.shape[-1] != 3 * J:
        raise ValueError(f"{what}: seed must be (N, T, {3 * J}) for {J} joints, found shape {seed.shape}")
    if truth.ndim != 3 or truth.shape != (seed.shape[0], truth.shape[1], 3 * J):
        raise ValueError(
            f"{what}: truth must be ({seed.shape[0]}, F, {3 * J}) to match the seeds, "
            f"found shape {truth.shape}")
    if seed.shape[0] == 0:
        raise ValueError(f"{what}: no seed windows with {need} following frames were found")
    if names is not None and len(names) != J:
        raise ValueError(f"{what}: joint_names has {len(names)} entries but parents has {J}")
    fps_known = fps is not None
    fps = DEFAULT_FPS if fps is None else float(fps)
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"{what}: fps must be a positive frame rate, found {fps!r}")
    return EvaluationData(seed, truth, parents, None if names is None else [str(n) for n in names],
                 normalizer, 1.0 if cm_per_unit is None else float(cm_per_unit), fps, fps_known,
                 labels)


def _seed_label_names(data: Any, n_seeds: int, need: int) -> dict | None:
    """``{field: [label, ...]}`` of the seeds ``data.seeds(n_seeds, need)`` gives, or None."""
    take_labels = getattr(data, "labels", None)
    if take_labels is None or not hasattr(data, "seed_labels"):
        return None
    ids = data.seed_labels(n_seeds, need)
    return {field: list(take_labels.decode(field, col)) for field, col in ids.items()}


def resolve_bones(bones: Any, data: EvaluationData, what: str = "bones") -> tuple[np.ndarray, str]:
    """The (J,) mask of links IJV counts, and how it was chosen (``"rigid"``, ``"all"``, ``"given"``).

    ``"rigid"`` tests the real frames (seeds and truths) with :func:`metrics.rigid_links`; when
    no link is rigid there (not skeleton motion) it warns and counts every link.
    """
    has_parent = data.parents >= 0
    if isinstance(bones, str):
        if bones == "all":
            return has_parent, "all"
        if bones != "rigid":
            raise ValueError(f"{what}: expected 'rigid', 'all', a bool (J,) mask or joint indices, "
                             f"found {bones!r}")
        mask = metrics._rigid_links_of([data.seed, data.truth], data.parents)
        if not mask.any():
            warnings.warn("no link has a constant length in the seeds and their true continuations "
                          "(is this skeleton motion?); IJV counts every link", stacklevel=3)
            return has_parent, "all"
        return mask, "rigid"
    return np.asarray(metrics._bones_mask(data.parents, bones, what)), "given"


def resolve_feet(feet: Any, data: EvaluationData) -> Any:
    """The rig's foot joints (``motionzoo.feet.Feet``) for the foot columns, or None for none."""
    from motionzoo.feet import FootError, contact_thresholds, find_feet

    if feet is None or feet is False:
        return None
    if isinstance(feet, str) and feet == "auto":
        try:
            found = find_feet(data.joint_names, data.parents)
            contact_thresholds(data.seed[:1], data.parents, fps=data.fps, feet=found)   # legs, 2 frames
            return found
        except FootError:           # no names, no foot joints, no leg above them: no foot columns
            return None
    return find_feet(data.joint_names, data.parents, feet)
