"""Label conditioning of a generator: label fields, their embeddings and a neutral pose per label.

A conditioned :class:`~motionzoo.models.MotionModel` (a zoo entry whose ``data`` section has
``labels:``, e.g. ``lstm3_long_small_cond``) takes the label ids of every sequence beside its
frames. Each field (``content``, ``style``) has a learned embedding (``keras.layers.Embedding``)
that is concatenated to the frame at every step, before the first recurrent layer, as
action-conditioned motion models do (Action2Motion, Guo et al. 2020; MultiAct, Lee et al. 2023).
A schedule of labels then only changes the embedding fed in; the recurrent state carries on.

:class:`LabelConditioning` is plain data (``get_config`` / ``from_config``): the fields and
vocabularies (a fitted :class:`motionzoo.data.labels.TakeLabels`), the embedding size, and, once
fitted on training data (:meth:`LabelConditioning.fit_poses`), the mean character-local frame of
each label, which ``generate(model, None, n, labels=...)`` starts from when no seed is given.

Example:
    >>> cond = LabelConditioning("bandai", embedding_dim=4)
    >>> cond.width, cond.fields
    (8, ('content', 'style'))
    >>> cond.ids({"content": "run", "style": "old"}, 2).tolist()
    [[10, 11], [10, 11]]
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence

import keras
import numpy as np

from motionzoo.data.labels import LabelError, TakeLabels, resolve_labels

__all__ = ["LabelConditioning", "split_inputs"]


def split_inputs(inputs: Any) -> tuple[Any, Any]:
    """``(frames, label ids or None)`` of a model input: a frames tensor, or a mapping
    ``{"frames": ..., "labels": ...}`` (what a conditioned model is fed)."""
    if isinstance(inputs, Mapping):
        if "frames" not in inputs:
            raise ValueError(f"MotionModel: a mapping input needs a 'frames' entry (and 'labels' "
                             f"for a conditioned model); found keys {sorted(inputs)}")
        return inputs["frames"], inputs.get("labels")
    return inputs, None


class LabelConditioning:
    """The label fields a generator is conditioned on, as data.

    Args:
        labels: the fields and vocabularies: a fitted :class:`~motionzoo.data.labels.TakeLabels`,
            its ``get_config()``, or a preset's name (``"bandai"``: fixed vocabularies).
        embedding_dim: the size of each field's learned embedding.
        poses: the neutral pose per label (see :meth:`fit_poses`), or None.

    Raises:
        LabelError: labels without vocabularies, or an ``embedding_dim`` that is not >= 1.
    """

    def __init__(self, labels: Any, embedding_dim: int = 8, poses: Mapping | None = None) -> None:
        resolved = resolve_labels(labels)
        if resolved is None or not resolved.fitted:
            raise LabelError(f"label conditioning needs labels with vocabularies (a preset such as "
                             f"'bandai', or a MotionSequence's fitted .labels); found {labels!r}")
        if isinstance(embedding_dim, bool) or int(embedding_dim) != embedding_dim or embedding_dim < 1:
            raise LabelError(f"label conditioning: embedding_dim must be an integer >= 1; found "
                             f"{embedding_dim!r}")
        self.labels: TakeLabels = resolved
        self.embedding_dim = int(embedding_dim)
        self.poses = None if poses is None else {
            "features": {f: {k: [float(v) for v in vals] for k, vals in per.items()}
                         for f, per in poses["features"].items()},
            "fixed": [float(v) for v in poses.get("fixed", [])]}

    @classmethod
    def resolve(cls, spec: Any) -> "LabelConditioning | None":
        """None, a LabelConditioning, or its config -> a LabelConditioning (or None)."""
        if spec is None or isinstance(spec, cls):
            return spec
        if isinstance(spec, Mapping) and "labels" in spec:
            return cls.from_config(spec)
        return cls(spec)

    # ------------------------------------------------------------------ fields
    @property
    def fields(self) -> tuple[str, ...]:
        return tuple(self.labels.fields)

    @property
    def vocabularies(self) -> dict[str, list[str]]:
        return self.labels.vocabularies

    @property
    def width(self) -> int:
        """Values added to every input frame: ``embedding_dim`` per field."""
        return self.embedding_dim * len(self.fields)

    def make_layers(self) -> list[keras.layers.Layer]:
        """One ``Embedding(n_labels, embedding_dim)`` per field, in field order."""
        return [keras.layers.Embedding(len(vocab), self.embedding_dim, name=f"label_{field}")
                for field, vocab in self.vocabularies.items()]

    def describe(self) -> str:
        """``"content (16 labels), style (15 labels)"``."""
        return ", ".join(f"{f} ({len(v)} labels)" for f, v in self.vocabularies.items())

    # ---------------------------------------------------------------------- ids
    def ids(self, labels: Any, n: int, where: str = "generate") -> np.ndarray:
        """``(n, F)`` int64 label ids of ``n`` sequences from what a caller gives.

        Args:
            labels: ``{field: label}`` (every sequence alike), ``{field: [label, ...]}`` (one per
                sequence), ids instead of labels, or an ``(n, F)`` / ``(F,)`` id array in field
                order. Every field of the model must be given.
            n: the number of sequences.
            where: the caller, for messages.

        Raises:
            LabelError: a missing or unknown field, an unknown label or id, or a count of
                labels other than ``n`` (naming the value and the labels the model knows).
        """
        if labels is None:
            raise LabelError(f"{where}: the model is conditioned on {self.describe()}; pass "
                             f"labels={{{', '.join(f'{f!r}: ...' for f in self.fields)}}} "
                             f"(e.g. {self._example()})")
        if not isinstance(labels, Mapping):
            arr = np.asarray(labels)
            if arr.ndim in (1, 2) and arr.shape[-1] == len(self.fields) and arr.dtype.kind in "iu":
                arr = np.broadcast_to(arr.reshape(-1, len(self.fields)), (n, len(self.fields)))
                for k, field in enumerate(self.fields):
                    self.labels.decode(field, arr[:, k])   # range check
                return arr.astype(np.int64).copy()
            raise LabelError(f"{where}: labels must be a mapping {{field: label}} or an (n, "
                             f"{len(self.fields)}) array of ids; found {type(labels).__name__}")
        unknown = [f for f in labels if f not in self.fields]
        if unknown:
            raise LabelError(f"{where}: unknown label field {unknown[0]!r}; the model is "
                             f"conditioned on {self.describe()}")
        missing = [f for f in self.fields if f not in labels]
        if missing:
            raise LabelError(f"{where}: labels miss field(s) {missing}; the model is conditioned "
                             f"on {self.describe()} and needs every field (e.g. {self._example()})")
        out = np.empty((n, len(self.fields)), dtype=np.int64)
        for k, field in enumerate(self.fields):
            value = labels[field]
            if isinstance(value, (str, np.str_)):
                out[:, k] = self.labels.encode(field, str(value))
                continue
            arr = np.asarray(value)
            if arr.ndim == 0 and arr.dtype.kind in "iu":
                self.labels.decode(field, int(arr))
                out[:, k] = int(arr)
                continue
            if arr.ndim != 1 or len(arr) != n:
                raise LabelError(f"{where}: labels[{field!r}] must be one label or one per "
                                 f"sequence ({n}); found {value!r}")
            if arr.dtype.kind in "iu":
                self.labels.decode(field, arr)
                out[:, k] = arr
            else:
                out[:, k] = self.labels.encode(field, [str(v) for v in arr])
        return out

    def decode(self, ids: np.ndarray) -> list[dict[str, str]]:
        """One ``{field: label}`` per row of an ``(n, F)`` id array."""
        ids = np.asarray(ids).reshape(-1, len(self.fields))
        cols = [self.labels.decode(f, ids[:, k]) for k, f in enumerate(self.fields)]
        return [dict(zip(self.fields, row)) for row in zip(*cols)]

    def _example(self) -> str:
        return "{" + ", ".join(f"{f!r}: {v[0]!r}" for f, v in self.vocabularies.items()) + "}"

    # -------------------------------------------------------------------- poses
    def fit_poses(self, sequence: Any) -> "LabelConditioning":
        """Learn the neutral pose of every label from a labelled ``MotionSequence``: the mean
        frame (in the sequence's representation, raw units) over the frames of its takes with
        that label, and the mean position of joints the representation keeps fixed.

        Labels no take has keep no pose (:meth:`neutral_frame` then uses the other fields).
        """
        arrays, ids = sequence.take_features(), sequence.take_label_ids()
        if not arrays:
            return self
        dim = arrays[0].shape[1]
        sums = np.stack([a.sum(axis=0, dtype=np.float64) for a in arrays])     # (takes, D)
        counts = np.array([len(a) for a in arrays], dtype=np.float64)
        features: dict[str, dict[str, list[float]]] = {}
        for field in self.fields:
            vocab = self.vocabularies[field]
            per = ids[field]
            total = np.zeros((len(vocab), dim))
            np.add.at(total, per, sums)
            count = np.bincount(per, weights=counts, minlength=len(vocab))
            features[field] = {vocab[i]: (total[i] / count[i]).tolist()
                               for i in range(len(vocab)) if count[i] > 0}
        fixed = sequence.fixed_joint_mean()
        self.poses = {"features": features, "fixed": [] if fixed is None else fixed.tolist()}
        return self

    def neutral_frame(self, ids: np.ndarray) -> np.ndarray:
        """``(n, D)`` neutral frames for ``(n, F)`` label ids: the mean of the fields' label
        poses (a field whose label no training take had is left out).

        Raises:
            LabelError: the model has no poses (not fitted on data), or none of a row's labels has one.
        """
        if self.poses is None:
            raise LabelError("generate: seed=None starts from the training data's neutral pose of "
                             "the labels, and this model has none (it was not fitted on labelled "
                             "data); give a seed")
        rows = []
        for row in self.decode(ids):
            found = [self.poses["features"][f][lab] for f, lab in row.items()
                     if lab in self.poses["features"].get(f, {})]
            if not found:
                raise LabelError(f"generate: no training take had the labels {row}; give a seed")
            rows.append(np.mean(np.asarray(found, dtype=np.float64), axis=0))
        return np.stack(rows)

    # ------------------------------------------------------------ serialisation
    def get_config(self) -> dict[str, Any]:
        return {"labels": self.labels.get_config(), "embedding_dim": self.embedding_dim,
                "poses": self.poses}

    @classmethod
    def from_config(cls, config: Mapping[str, Any]) -> "LabelConditioning":
        return cls(config["labels"], embedding_dim=config.get("embedding_dim", 8),
                   poses=config.get("poses"))

    def __repr__(self) -> str:
        return f"LabelConditioning({self.describe()}; embedding_dim={self.embedding_dim})"


def check_schedule_frames(starts: Sequence[Any], where: str = "generate") -> list[int]:
    """The start frames of a label schedule: integers, the first 0, strictly increasing."""
    out = []
    for s in starts:
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
            raise LabelError(f"{where}: a label schedule's frames must be integers >= 0; found {s!r}")
        out.append(int(s))
    if not out or out[0] != 0:
        raise LabelError(f"{where}: a label schedule starts at frame 0; found frames {out}")
    for a, b in zip(out, out[1:]):
        if b <= a:
            raise LabelError(f"{where}: a label schedule's frames must increase; found {a} "
                             f"then {b} in {out}")
    return out
