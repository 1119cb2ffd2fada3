"""The recognition columns of an evaluation: a motion classifier's verdict on generated takes.

The Action2Motion / ACTOR protocol (Guo et al. 2020; Petrovich et al. 2021; the formulas are in
:mod:`motionzoo.recognition`), with a :class:`~motionzoo.models.classifier.MotionClassifier`
trained on real motion. For every row of the table (each model, and the real continuations as
the ground-truth row), one take per seed (its ``n_frames`` generated frames, or the seed's real
continuation) is read as the classifier reads a take (:func:`~motionzoo.models.classifier.take_windows`:
its windows, every half window):

- ``acc_<field>``: the share of takes whose predicted label (the mean of the window
  probabilities, as :func:`motionzoo.classify`) is the **requested** one. The models here
  continue a seed and take no label, so the label asked for is the label of the take the seed
  comes from.
- ``fid``: the Frechet distance between the classifier features (its penultimate tanh layer) of
  the real test takes (every window of the evaluation data's whole files) and of the row's
  takes (every window). One feature space serves all label fields, so FID is one column.
- ``diversity``: Action2Motion's diversity of the takes' features (each take: the mean of its
  windows' features), with ``S_d`` pairs (default 200, at most the number of takes).
- ``multimodality_<field>``: Action2Motion's multimodality within each requested label of the
  field, ``S_l`` pairs per label (default 20, at most the fewest takes of a label); labels with
  fewer than 2 takes are left out.

The counts used and every cap are in ``report.settings["recognition"]`` (and under the
Markdown table).

Example:
    >>> scorer = RecognitionScorer(clf, test_ds, n_seeds=100, truth_frames=120)  # doctest: +SKIP
    >>> scorer.score(generated)["acc_content"]                                   # doctest: +SKIP
    0.83
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from motionzoo import recognition

__all__ = ["DIVERSITY_PAIRS", "MULTIMODALITY_PAIRS", "RecognitionScorer", "recognition_columns",
           "resolve_classifier", "segment_accuracy"]

#: Action2Motion's S_d and S_l
DIVERSITY_PAIRS = 200
MULTIMODALITY_PAIRS = 20
#: draws of diversity / multimodality: the same for every row, so rows compare
_RANDOM_STATE = 0


def recognition_columns(fields: Any) -> list[str]:
    """The columns :meth:`RecognitionScorer.score` gives, in order.

    Example:
        >>> recognition_columns(["content", "style"])
        ['acc_content', 'acc_style', 'fid', 'diversity', 'multimodality_content', 'multimodality_style']
    """
    fields = list(fields)
    return ([f"acc_{f}" for f in fields] + ["fid", "diversity"]
            + [f"multimodality_{f}" for f in fields])


def segment_accuracy(classifier: Any, takes: Any, schedule: Any, *, transition: int = 30,
                     field: str | None = None) -> dict[str, list[float]]:
    """Recognition accuracy per segment of takes generated with a label schedule.

    Each segment (from its start frame to the next one's, or the take's end) is read without its
    first ``transition`` frames (the model's transition into the new labels) and classified as
    a take (its windows' mean probabilities, as :func:`motionzoo.classify`); a segment counts
    when the predicted label is the one the schedule asked for.

    Args:
        classifier: a :class:`~motionzoo.models.classifier.MotionClassifier` (or what
            :func:`resolve_classifier` takes).
        takes: (N, F, 3J) generated global frames, frame 0 the schedule's frame 0.
        schedule: ``generate``'s schedule ``[(frame, {field: label or [label per take]}), ...]``.
        transition: frames left out after each switch.
        field: only this label field (default: every field of the classifier the schedule names).

    Returns:
        ``{field: [accuracy of segment 0, of segment 1, ...]}``.

    Raises:
        ValueError: a segment shorter than ``transition`` plus one classifier window.

    Example:
        >>> schedule = [(0, {"content": "walk"}), (300, {"content": "run"})]        # doctest: +SKIP
        >>> segment_accuracy(clf, frames, schedule)                                 # doctest: +SKIP
        {'content': [0.92, 0.81]}
    """
    clf = resolve_classifier(classifier)
    takes = np.asarray(takes)
    starts = [int(start) for start, _ in schedule] + [takes.shape[1]]
    window = int(clf.conventions.window or clf.window)
    fields = [f for f in clf.fields if f in schedule[0][1] and (field is None or f == field)]
    out: dict[str, list[float]] = {f: [] for f in fields}
    for (start, asked), end in zip(schedule, starts[1:]):
        if end - start - transition < window:
            raise ValueError(f"segment_accuracy: the segment at frame {start} has {end - start} "
                             f"frames; after {transition} frames of transition it needs the "
                             f"classifier's window of {window}")
        _, _, probs = _take_features(clf, takes[:, start + transition:end])
        for f in fields:
            want = asked[f]
            want = [want] * len(takes) if isinstance(want, str) else list(want)
            ids = clf.labels.encode(f, want)
            out[f].append(recognition.recognition_accuracy(probs[f], ids))
    return out


def resolve_classifier(classifier: Any) -> Any:
    """A :class:`~motionzoo.models.classifier.MotionClassifier` from itself, a
    :class:`motionzoo.runs.Run` of one, or its ``.keras`` file (a run directory or a preset:
    ``motionzoo.load(...)`` first, as ``motionzoo evaluate --classifier`` does).

    Raises:
        TypeError: the model there is not a MotionClassifier (naming what it is).
    """
    import keras

    from motionzoo.models.classifier import MotionClassifier

    where = None
    if isinstance(classifier, (str, Path)):
        path = Path(classifier)
        if not (path.is_file() and path.suffix == ".keras"):
            raise TypeError(f"classifier {classifier}: expected a MotionClassifier or its .keras "
                            f"file; load a run directory or a preset with motionzoo.load first")
        where, classifier = str(classifier), keras.saving.load_model(path)
    elif hasattr(classifier, "model") and hasattr(classifier, "directory"):   # a Run
        where, classifier = str(classifier.directory), classifier.model
    if not isinstance(classifier, MotionClassifier):
        found = type(classifier).__name__ + (f" ({getattr(classifier, 'name', '')})"
                                             if getattr(classifier, "name", None) else "")
        raise TypeError(f"classifier{' ' + where if where else ''}: expected a MotionClassifier "
                        f"(a run of classifier_gru, its .keras file or a classifier preset), found "
                        f"{found}")
    if classifier.conventions is None or classifier.conventions.skeleton is None:
        from motionzoo.conventions import missing_conventions

        raise missing_conventions("classifier", "the evaluation reads takes as it was trained")
    return classifier


def _take_features(classifier: Any, takes: Any) -> tuple[np.ndarray, np.ndarray, dict]:
    """``(window features (W, D), take features (N, D), {field: (N, C) mean probabilities})``."""
    from motionzoo.models.classifier import take_windows

    windows = [take_windows(classifier, np.asarray(t, dtype=np.float32)) for t in takes]
    counts = np.array([len(w) for w in windows])
    flat = np.concatenate(windows)
    feats = classifier.features(flat).astype(np.float64)
    probs = classifier.probabilities(flat)
    ends = np.cumsum(counts)[:-1]
    take_feats = np.stack([part.mean(axis=0) for part in np.split(feats, ends)])
    take_probs = {f: np.stack([part.mean(axis=0) for part in np.split(p, ends)])
                  for f, p in probs.items()}
    return feats, take_feats, take_probs


class RecognitionScorer:
    """Scores takes with a classifier against the labels of the seeds' takes (see the module).

    Args:
        classifier: a :class:`~motionzoo.models.classifier.MotionClassifier` or what
            :func:`resolve_classifier` takes.
        test_data: the evaluation's MotionSequence (relabelled with the classifier's labels
            when its own differ); its whole files are the real reference of FID.
        n_seeds, truth_frames: as the evaluation draws its seeds (:meth:`MotionSequence.seeds`),
            so the requested labels are those seeds' takes', row for row.
        diversity_pairs: ``S_d`` (capped by the number of takes, with a note).
        multimodality_pairs: ``S_l`` (capped by the fewest takes of a label, with a note).

    Raises:
        TypeError: ``test_data`` is not a MotionSequence (the labels come from its files).
        ValueError / LabelError: a frame rate or skeleton other than the classifier's, or files
            its labels do not label (naming them).
    """

    def __init__(self, classifier: Any, test_data: Any, n_seeds: int, truth_frames: int, *,
                 diversity_pairs: int = DIVERSITY_PAIRS,
                 multimodality_pairs: int = MULTIMODALITY_PAIRS) -> None:
        self.classifier = resolve_classifier(classifier)
        conv = self.classifier.conventions
        if not (hasattr(test_data, "seed_labels") and hasattr(test_data, "with_labels")):
            raise TypeError(f"evaluate: classifier= needs the test data as a MotionSequence (the "
                            f"requested labels are those of the seeds' files); found "
                            f"{type(test_data).__name__}")
        if conv.fps and abs(float(test_data.fps) - float(conv.fps)) > 1e-6:
            raise ValueError(f"evaluate: the classifier reads takes at {conv.fps:g} fps; the test data "
                             f"are at {float(test_data.fps):g} fps (read them at the classifier's rate)")
        if 3 * conv.skeleton.n_joints != 3 * test_data.n_joints:
            raise ValueError(f"evaluate: the classifier's skeleton has {conv.skeleton.n_joints} joints; "
                             f"the test data have {test_data.n_joints}")
        if test_data.label_vocabularies != self.classifier.vocabularies:
            test_data = test_data.with_labels(self.classifier.labels)
        self.fields = tuple(self.classifier.fields)
        self.requested = test_data.seed_labels(n_seeds, truth_frames)
        self.reference, _, _ = _take_features(self.classifier, test_data.take_positions())
        self.diversity_pairs, self.multimodality_pairs = int(diversity_pairs), int(multimodality_pairs)
        self.notes: list[str] = []

    @property
    def columns(self) -> list[str]:
        return recognition_columns(self.fields)

    def settings(self) -> dict:
        """What the report records under ``settings["recognition"]`` (JSON-able)."""
        n = len(next(iter(self.requested.values())))
        return {"classifier": str(self.classifier.name), "fields": list(self.fields),
                "requested": "the label of the take each seed comes from (the models continue "
                             "a seed, so the seed's label is the one asked for)",
                "takes": int(n), "reference_windows": int(len(self.reference)),
                "window": int(self.classifier.conventions.window or self.classifier.window),
                "diversity_pairs": min(self.diversity_pairs, n),
                "multimodality_pairs": {f: self._mm_pairs(f)[0] for f in self.fields},
                "notes": list(dict.fromkeys(self.notes))}

    def _mm_pairs(self, field: str, requested: dict | None = None) -> tuple[int, np.ndarray]:
        """(S_l used, the requested labels that have at least 2 takes)."""
        values, counts = np.unique((requested or self.requested)[field], return_counts=True)
        kept = values[counts >= 2]
        least = int(counts[counts >= 2].min()) if kept.size else 0
        return min(self.multimodality_pairs, least), kept

    def score(self, takes: Any, requested: dict | None = None) -> dict[str, float]:
        """The recognition columns of one row: ``takes`` (N, F, 3J), one per seed in order.

        Args:
            takes: (N, F, 3J) global positions.
            requested: ``{field: (N,) label ids}`` (the classifier's ids) the takes were asked
                for, when not the seeds' own labels (e.g. a conditioned model asked for other
                labels); default the seeds' labels.

        Example:
            >>> row = scorer.score(truth)                                          # doctest: +SKIP
            >>> sorted(row)[:2]                                                    # doctest: +SKIP
            ['acc_content', 'acc_style']
        """
        takes = np.asarray(takes)
        requested = self.requested if requested is None else {
            f: np.asarray(requested[f], dtype=np.int64) for f in self.fields}
        n = len(next(iter(requested.values())))
        if len(takes) != n:
            raise ValueError(f"RecognitionScorer.score: expected one take per seed ({n}), found "
                             f"{len(takes)}")
        row: dict[str, float] = {}
        if not np.isfinite(takes).all():   # a diverged model: no verdict
            return {c: float("nan") for c in self.columns}
        windows, feats, probs = _take_features(self.classifier, takes)
        for f in self.fields:
            row[f"acc_{f}"] = recognition.recognition_accuracy(probs[f], requested[f])
        row["fid"] = recognition.frechet_distance(self.reference, windows) \
            if len(self.reference) >= 2 and len(windows) >= 2 else float("nan")
        s_d = min(self.diversity_pairs, n)
        if s_d < self.diversity_pairs:
            self.notes.append(f"diversity: S_d = {s_d} pairs, not {self.diversity_pairs}: there "
                              f"are {n} takes")
        row["diversity"] = recognition.diversity(feats, s_d, _RANDOM_STATE) if n >= 2 else float("nan")
        for f in self.fields:
            s_l, kept = self._mm_pairs(f, requested)
            if kept.size == 0:
                self.notes.append(f"multimodality_{f}: no requested {f} label has 2 takes; NaN")
                row[f"multimodality_{f}"] = float("nan")
                continue
            dropped = np.setdiff1d(np.unique(requested[f]), kept)
            if dropped.size:
                names = self.classifier.labels.decode(f, dropped)
                self.notes.append(f"multimodality_{f}: left out {', '.join(names)} (fewer than 2 "
                                  f"takes)")
            if s_l < self.multimodality_pairs:
                self.notes.append(f"multimodality_{f}: S_l = {s_l} pairs per label, not "
                                  f"{self.multimodality_pairs}: the fewest takes of a label")
            mask = np.isin(requested[f], kept)
            row[f"multimodality_{f}"] = recognition.multimodality(
                feats[mask], requested[f][mask], s_l, _RANDOM_STATE)
        return {c: float(row[c]) for c in self.columns}
