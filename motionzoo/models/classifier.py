"""A motion classifier: a small GRU over local-representation windows, one softmax per label field.

The recognition model of the Action2Motion / ACTOR protocol (Guo et al. 2020; Petrovich et al.
2021): trained on real motion, it gives the recognition accuracy of generated takes and, from its
penultimate layer (:meth:`MotionClassifier.features`), the features FID, diversity and
multimodality are computed in (:mod:`motionzoo.recognition`). As Action2Motion's classifier it is
stacked GRUs whose last state goes through a small tanh layer (the features) to one linear +
softmax head per label field (here ``content`` and ``style`` for Bandai-Namco's ``bandai`` labels).

The zoo entry is ``classifier_gru`` (``zoo_configs/classifier_gru.yaml``); :func:`fit_classifier`
trains it on a :class:`motionzoo.data.MotionSequence` that carries labels, and
:func:`classify` (``motionzoo.classify``) reads a BVH path, a Motion or an array with the
classifier's own conventions and says what each label field is; :func:`take_windows` gives a
take's input windows (for :meth:`MotionClassifier.features`).

Example:
    >>> train = MotionSequence(files, window=60, step=10, fps=30, representation="local",
    ...                        labels="bandai")                                 # doctest: +SKIP
    >>> clf = fit_classifier(train, epochs=20)                                  # doctest: +SKIP
    >>> classify(clf, "dataset-1_walk_old_001.bvh")["content"]["label"]         # doctest: +SKIP
    'walk'
"""
from __future__ import annotations

import copy
import os
import time
from typing import Any, Mapping

import keras
import numpy as np

from motionzoo.data.labels import LabelError, TakeLabels, resolve_labels
from motionzoo.models.layers.recurrent import MotionGRU
from motionzoo.models.registry import ConfigError, build, register_builder, resolve_config

__all__ = ["CLASSIFIER_BUILDERS", "LabelledWindows", "MeanValAccuracy", "MotionClassifier",
           "classifier_gru", "classify", "fit_classifier", "take_windows"]

#: builders whose entries are classifiers: a run trains them on labelled windows (no next-frame
#: callbacks), see :func:`motionzoo.runs.plan.model_kind`
CLASSIFIER_BUILDERS = frozenset({"classifier_gru"})

#: architecture fields the builder reads (no defaults here: the YAML holds them)
_ARCH_FIELDS = ("layers", "units", "feature_units", "feature_activation", "recurrent_activation",
                "dropout")


def _fitted_labels(labels: Any, where: str) -> TakeLabels:
    """A TakeLabels with vocabularies, from what ``labels=`` accepts (or its config)."""
    resolved = resolve_labels(labels)
    if resolved is None:
        raise LabelError(f"{where}: a classifier needs labels (a preset's name such as 'bandai', "
                         f"a labels config, or a MotionSequence's .labels); found None")
    if not resolved.fitted:
        raise LabelError(f"{where}: labels {resolved!r} have no vocabularies yet; fit them on the "
                         f"training files (MotionSequence(..., labels=...) does) and pass "
                         f"sequence.labels")
    return resolved


@keras.saving.register_keras_serializable(package="motionzoo")
class MotionClassifier(keras.Model):
    """Stacked GRUs over (window, features) inputs, a tanh feature layer, one softmax per field.

    ``model(x)`` gives ``{field: (B, n_labels) probabilities}``; :meth:`features` the
    penultimate (tanh) layer's (B, feature_units) output, for FID. The model carries its label
    vocabularies (``labels``) and data conventions (``conventions``: normaliser,
    representation, skeleton, fps, window), both saved in its ``.keras`` file, so
    :func:`classify` reads a BVH path or a Motion with it alone.

    Args:
        input_dim: features per frame (the ``local`` representation's ``n_features``).
        labels: the label fields and vocabularies: a fitted
            :class:`~motionzoo.data.labels.TakeLabels`, its ``get_config()``, or a preset's name.
        units: GRU units (one int for every layer).
        layers: stacked GRU layers (the last gives its final state).
        feature_units: width of the feature layer (the FID space).
        feature_activation: its activation (Action2Motion: tanh).
        recurrent_activation: the GRU gate activation.
        dropout: dropout on the features while training (0: none).
        input_noise: standard deviation of Gaussian noise added to the (normalised) input
            windows while training (0: none); a regulariser for few takes.
        window: frames per window (recorded; ``classify`` reads the conventions' window).
        zoo_config: the resolved zoo config it was built from (kept on save).
        conventions: a :class:`motionzoo.conventions.Conventions` or its ``get_config()``.

    Example:
        >>> clf = MotionClassifier(12, {"pattern": "(?P<gait>[a-z]+)_",
        ...                             "vocabularies": {"gait": ["run", "walk"]}},
        ...                        units=8, layers=1, feature_units=4, window=10)
        >>> {f: tuple(p.shape) for f, p in clf(np.zeros((2, 10, 12), "float32")).items()}
        {'gait': (2, 2)}
        >>> clf.features(np.zeros((2, 10, 12), "float32")).shape
        (2, 4)
    """

    def __init__(self, input_dim: int, labels: Any, *, units: int = 128, layers: int = 2,
                 feature_units: int = 30, feature_activation: str = "tanh",
                 recurrent_activation: str = "sigmoid", dropout: float = 0.0,
                 input_noise: float = 0.0, window: int | None = None, zoo_config: dict | None = None,
                 conventions: Any = None, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.labels = _fitted_labels(labels, "MotionClassifier")
        self.input_dim = int(input_dim)
        self.units, self.n_layers = int(units), int(layers)
        self.feature_units = int(feature_units)
        self.feature_activation = str(feature_activation)
        self.recurrent_activation = str(recurrent_activation)
        self.dropout = float(dropout)
        self.input_noise = float(input_noise)
        if not (self.input_noise >= 0 and np.isfinite(self.input_noise)):
            raise ValueError(f"MotionClassifier: input_noise must be a finite standard deviation "
                             f">= 0; found {input_noise!r}")
        self.window = None if window is None else int(window)
        self.zoo_config = zoo_config
        if self.n_layers < 1 or self.units < 1 or self.feature_units < 1:
            raise ValueError(f"MotionClassifier: layers, units and feature_units must be >= 1; found "
                             f"layers={layers}, units={units}, feature_units={feature_units}")
        self.recurrent_layers = [
            MotionGRU(self.units, return_sequences=i < self.n_layers - 1,
                      recurrent_activation=self.recurrent_activation, name=f"gru_{i + 1}")
            for i in range(self.n_layers)]
        self.feature_layer = keras.layers.Dense(self.feature_units, activation=self.feature_activation,
                                                name="features")
        self.dropout_layer = keras.layers.Dropout(self.dropout) if self.dropout > 0 else None
        self.noise_layer = (keras.layers.GaussianNoise(self.input_noise, name="input_noise")
                            if self.input_noise > 0 else None)
        # one head per field, in the labels' field order (a list: Keras tracks it)
        self.head_layers = [keras.layers.Dense(n, activation="softmax", name=f"{field}")
                            for field, n in self.labels.n_labels.items()]
        self.conventions = conventions
        self.build((None, self.window, self.input_dim))

    # ------------------------------------------------------------ properties
    @property
    def fields(self) -> tuple[str, ...]:
        """The label fields, in the heads' order."""
        return tuple(self.labels.fields)

    @property
    def vocabularies(self) -> dict[str, list[str]]:
        """``{field: labels}``; a label's id is its index."""
        return self.labels.vocabularies

    @property
    def conventions(self) -> Any:
        """The classifier's :class:`~motionzoo.conventions.Conventions`, or None."""
        return self._conventions

    @conventions.setter
    def conventions(self, value: Any) -> None:
        from motionzoo.conventions import Conventions

        if isinstance(value, Mapping):
            value = Conventions.from_config(value)
        if value is not None and not isinstance(value, Conventions):
            raise TypeError(f"conventions must be a Conventions, its config or None; found "
                            f"{type(value).__name__}")
        object.__setattr__(self, "_conventions", value)

    # ------------------------------------------------------------ the network
    def build(self, input_shape: Any) -> None:
        shape = tuple(input_shape)
        for layer in self.recurrent_layers:
            layer.build(shape)
            shape = tuple(layer.compute_output_shape(shape))
        self.feature_layer.build(shape)
        shape = tuple(self.feature_layer.compute_output_shape(shape))
        for head in self.head_layers:
            head.build(shape)
        self.built = True

    def _features(self, x: Any, training: bool = False) -> Any:
        h = x
        for layer in self.recurrent_layers:
            h = layer(h, training=training)
        return self.feature_layer(h)

    def call(self, x: Any, training: bool = False) -> dict[str, Any]:
        if self.noise_layer is not None:   # active only while training: no weights, no effect on inference
            x = self.noise_layer(x, training=training)
        f = self._features(x, training=training)
        if self.dropout_layer is not None:
            f = self.dropout_layer(f, training=training)
        return {field: head(f) for field, head in zip(self.fields, self.head_layers)}

    def features(self, x: Any, batch_size: int = 256) -> np.ndarray:
        """The penultimate layer's features of windows x (N, window, input_dim): (N, feature_units).

        Example:
            >>> clf.features(windows).shape                                     # doctest: +SKIP
            (120, 30)
        """
        x = np.asarray(x, dtype="float32")
        if x.ndim != 3 or x.shape[-1] != self.input_dim:
            raise ValueError(f"MotionClassifier.features: expected windows (N, T, {self.input_dim}), "
                             f"found shape {x.shape}")
        out = [keras.ops.convert_to_numpy(self._features(x[i:i + batch_size]))
               for i in range(0, len(x), int(batch_size))]
        return np.concatenate(out) if out else np.zeros((0, self.feature_units), "float32")

    def probabilities(self, x: Any, batch_size: int = 256) -> dict[str, np.ndarray]:
        """``{field: (N, n_labels)}`` probabilities of windows x (N, window, input_dim)."""
        x = np.asarray(x, dtype="float32")
        if x.ndim != 3 or x.shape[-1] != self.input_dim:
            raise ValueError(f"MotionClassifier: expected windows (N, T, {self.input_dim}), found "
                             f"shape {x.shape}")
        parts = [{f: keras.ops.convert_to_numpy(p) for f, p in self(x[i:i + batch_size]).items()}
                 for i in range(0, len(x), int(batch_size))]
        return {f: (np.concatenate([p[f] for p in parts]) if parts
                    else np.zeros((0, n), "float32")) for f, n in self.labels.n_labels.items()}

    # ------------------------------------------------------------ training
    def compile(self, optimizer: Any = "adam", loss: Any = "sparse_categorical_crossentropy",
                metrics: Any = None, **kwargs: Any) -> None:
        """Keras' compile; one loss (a name) becomes that loss for every field, and each field
        gets an accuracy metric unless ``metrics`` says otherwise."""
        if loss is None or isinstance(loss, str) or callable(loss):
            loss = {f: loss or "sparse_categorical_crossentropy" for f in self.fields}
        if metrics is None:
            metrics = {f: ["accuracy"] for f in self.fields}
        super().compile(optimizer=optimizer, loss=loss, metrics=metrics, **kwargs)

    def compile_from_config(self, config: Any) -> None:
        # Keras skips a custom compile() on loading; this one takes its own saved config
        self.compile(**keras.saving.deserialize_keras_object(config))
        if self.built:
            self.optimizer.build(self.trainable_variables)

    def fit(self, x: Any = None, y: Any = None, *args: Any, validation_data: Any = None,
            **kwargs: Any) -> Any:
        """Keras' fit; a labelled :class:`~motionzoo.data.MotionSequence` is read as
        (windows, {field: label ids}) batches (:class:`LabelledWindows`), and its conventions
        are attached, as ``MotionModel.fit`` does. The zoo config's ``data.label_mirror: true``
        mirrors half the training windows with their labels (not the validation windows)."""
        from motionzoo.conventions import Conventions
        from motionzoo.data import MotionSequence

        if isinstance(x, MotionSequence):
            self.conventions = Conventions.from_dataset(x, self.zoo_config)
            data = (self.zoo_config or {}).get("data") or {}
            x = LabelledWindows(x, self, mirror=bool(data.get("label_mirror", False)),
                                seed=getattr(x, "seed", None))
        if isinstance(validation_data, MotionSequence):
            validation_data = LabelledWindows(validation_data, self)
        return super().fit(x, y, *args, validation_data=validation_data, **kwargs)

    # ------------------------------------------------------------ serialisation
    def get_config(self) -> dict[str, Any]:
        config = super().get_config()
        config.update(input_dim=self.input_dim, labels=self.labels.get_config(), units=self.units,
                      layers=self.n_layers, feature_units=self.feature_units,
                      feature_activation=self.feature_activation,
                      recurrent_activation=self.recurrent_activation, dropout=self.dropout,
                      input_noise=self.input_noise, window=self.window, zoo_config=self.zoo_config,
                      conventions=None if self.conventions is None else self.conventions.get_config())
        return config

    @classmethod
    def from_config(cls, config: dict, custom_objects: Any = None) -> "MotionClassifier":
        return cls(**config)


class LabelledWindows(keras.utils.PyDataset):
    """A labelled MotionSequence as a classifier trains on it: ``(X, {field: (B,) label ids})``.

    Batches are the sequence's own (its shuffle, normalisation, window), and the ids are
    :meth:`~motionzoo.data.MotionSequence.batch_labels`, row for row. With ``mirror=True``, half
    the windows of each batch (drawn anew each time) are mirrored left/right and their ids
    swapped as the labels' mirror says (:meth:`~motionzoo.data.labels.TakeLabels.mirror_ids`:
    a mirrored walk-left is a walk-right), which the sequence's own ``augment=["mirror"]``
    cannot do (it does not know the labels).

    Args:
        sequence: a MotionSequence made with ``labels=``.
        classifier: optional; its vocabularies must be the sequence's (same ids).
        mirror: mirror half the windows with their labels (needs the ``local``
            representation; training data only).
        seed: the mirror's random stream (None: not reproducible).

    Raises:
        LabelError: the sequence has no labels, or other vocabularies than the classifier's.
        ValueError: ``mirror=True`` on a sequence that is not in the ``local`` representation,
            or that mirrors itself (``augment=["mirror"]``, labels unswapped).

    Example:
        >>> X, ids = LabelledWindows(train)[0]                                  # doctest: +SKIP
        >>> sorted(ids), ids["content"].shape                                   # doctest: +SKIP
        (['content', 'style'], (64,))
    """

    def __init__(self, sequence: Any, classifier: MotionClassifier | None = None, *,
                 mirror: bool = False, seed: int | None = None, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        if getattr(sequence, "labels", None) is None:
            raise LabelError(f"the dataset {sequence!r} has no labels; a classifier trains on "
                             f"labelled windows: MotionSequence(..., labels='bandai') (a preset, a "
                             f"CSV/JSON table or {{'pattern': REGEX}})")
        if classifier is not None and sequence.label_vocabularies != classifier.vocabularies:
            have, want = sequence.label_vocabularies, classifier.vocabularies
            raise LabelError(f"the dataset's label vocabularies {_sizes(have)} are not the "
                             f"classifier's {_sizes(want)}; read the dataset with the classifier's "
                             f"labels: MotionSequence(..., labels=classifier.labels)")
        self.sequence = sequence
        self.mirror = bool(mirror)
        if "mirror" in (getattr(sequence, "augment", None) or ()):
            raise ValueError("LabelledWindows: the dataset mirrors its windows itself "
                             "(augment=['mirror']) without swapping their labels (a mirrored "
                             "walk-left stays labelled walk-left); read it without augment and "
                             "mirror here (mirror=True; the zoo entry's data.label_mirror)")
        if self.mirror:
            rep = getattr(sequence, "representation_", None)
            if rep is None:
                raise ValueError(f"LabelledWindows: mirror=True needs windows in the 'local' "
                                 f"representation; the dataset's is "
                                 f"{getattr(sequence, 'representation', None)!r}")
            norm = sequence.normalizer
            self._rep = rep
            self._mean = None if norm is None else norm.mean_.astype(np.float32)
            self._scale = None if norm is None else norm.scale_.astype(np.float32)
            self._swap = {f: sequence.labels.mirror_ids(f) for f in sequence.labels.fields}
            self._rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return len(self.sequence)

    def __getitem__(self, i: int) -> tuple:
        batch = self.sequence[i]
        ids = self.sequence.batch_labels(i)
        X = batch[0]
        if self.mirror:
            X, ids = self._mirrored(X, ids)
        if len(batch) == 3:   # a data-parallel shard: its sample weights too
            return X, ids, batch[2]
        return X, ids

    def _mirrored(self, X: np.ndarray, ids: dict[str, np.ndarray]) -> tuple:
        """Half the windows mirrored (in data units: the normalisation is not symmetric), their
        ids swapped; whole-batch array operations."""
        flip = self._rng.random(len(X)) < 0.5
        if not flip.any():
            return X, ids
        X = np.array(X, dtype=np.float32, copy=True)
        part = X[flip]
        if self._mean is not None:
            part = part * self._scale + self._mean
        part = self._rep.mirror_features(part)
        if self._mean is not None:
            part = (part - self._mean) / self._scale
        X[flip] = part
        ids = {f: np.where(flip, self._swap[f][v], v) for f, v in ids.items()}
        return X, ids

    def on_epoch_end(self) -> None:
        self.sequence.on_epoch_end()


def _sizes(vocab: Mapping[str, list]) -> str:
    return "{" + ", ".join(f"{f}: {len(v)} labels" for f, v in vocab.items()) + "}"


class MeanValAccuracy(keras.callbacks.Callback):
    """Adds ``val_mean_accuracy``, the mean of the fields' ``val_<field>_accuracy`` (and
    ``val_mean_error``, one minus it: what ``motionzoo train`` keeps a classifier's epoch by), to
    each epoch's logs, for EarlyStopping / ModelCheckpoint to keep the best epoch by (place it
    before them in ``callbacks``).

    Why not ``val_loss``: on few takes the cross-entropy of held-out takes rises from the first
    epoch (confident mistakes on unseen takes) while their accuracy still improves for many
    epochs (measured on Bandai-Namco dataset 1: docs/results.md, the classifier).

    Example:
        >>> keep = [MeanValAccuracy(), keras.callbacks.EarlyStopping(
        ...     "val_mean_accuracy", mode="max", patience=20, restore_best_weights=True)]
        >>> clf = fit_classifier(train, val, epochs=200, callbacks=keep)        # doctest: +SKIP
    """

    def on_epoch_end(self, epoch: int, logs: Any = None) -> None:
        if logs is None:
            return
        accs = [v for k, v in logs.items() if k.startswith("val_") and k.endswith("_accuracy")
                and k != "val_mean_accuracy"]
        if accs:
            logs["val_mean_accuracy"] = float(np.mean(accs))
            # what a run's checkpoint keeps the lowest of (motionzoo.runs monitors minima)
            logs["val_mean_error"] = 1.0 - logs["val_mean_accuracy"]


class _TimeBudget(keras.callbacks.Callback):
    """Stops training after ``seconds`` (checked after every batch)."""

    def __init__(self, seconds: float) -> None:
        super().__init__()
        self.seconds = float(seconds)
        self.start = time.perf_counter()

    def on_train_begin(self, logs: Any = None) -> None:
        self.start = time.perf_counter()

    def on_train_batch_end(self, batch: int, logs: Any = None) -> None:
        if time.perf_counter() - self.start > self.seconds:
            self.model.stop_training = True


# ---------------------------------------------------------------- the zoo entry
@register_builder("classifier_gru")
def classifier_gru(cfg: Mapping, *, input_dim: int, window: int | None = None,
                   **_: Any) -> MotionClassifier:
    """A :class:`MotionClassifier` as the config describes: ``architecture`` gives layers,
    units, feature_units, feature_activation, recurrent_activation, dropout and optionally
    input_noise (default 0); ``data.labels``
    the label fields and vocabularies (a preset's name such as ``bandai``, or a labels config;
    :func:`fit_classifier` passes the training data's).
    """
    arch = cfg["architecture"]
    missing = [k for k in _ARCH_FIELDS if k not in arch]
    if missing:
        raise ConfigError(f"config {cfg['name']!r}: architecture is missing field(s) {missing} "
                          f"(builder 'classifier_gru' needs them)")
    labels = (cfg.get("data") or {}).get("labels")
    try:
        labels = _fitted_labels(labels, f"config {cfg['name']!r}: data.labels")
    except LabelError as err:
        raise ConfigError(str(err)) from None
    return MotionClassifier(input_dim, labels, units=arch["units"], layers=arch["layers"],
                            feature_units=arch["feature_units"],
                            feature_activation=arch["feature_activation"],
                            recurrent_activation=arch["recurrent_activation"],
                            dropout=arch["dropout"], input_noise=arch.get("input_noise", 0.0),
                            window=window, zoo_config=dict(cfg),
                            name=cfg["name"])


def fit_classifier(train: Any, val: Any = None, *, epochs: int = 20, minutes: float | None = None,
                   model: Any = "classifier_gru", seed: int | None = None, verbose: Any = 0,
                   callbacks: list | None = None, **overrides: Any) -> MotionClassifier:
    """Train a classifier on labelled windows: cross-entropy per label field, Keras ``fit``.

    Args:
        train: a :class:`~motionzoo.data.MotionSequence` made with ``labels=`` (for the zoo
            entry: ``representation="local"``, ``fps=30``, ``window=60``, as its ``data`` says;
            no ``augment=["mirror"]``: mirroring turns a walk-left into a walk-right; the
            entry's ``data.label_mirror: true`` mirrors with the labels swapped instead).
        val: optional labelled MotionSequence read with ``labels=train.labels``.
        epochs: the most epochs.
        minutes: optional time budget; training stops after the batch that passes it.
        model: a zoo entry / config (built on ``train``, with its labels and conventions) or a
            :class:`MotionClassifier` to train further.
        seed: ``keras.utils.set_random_seed`` before building (None: not reproducible).
        verbose: Keras' ``verbose``.
        callbacks: more Keras callbacks.
        **overrides: flat config overrides for the entry (``units=64``, ``learning_rate=...``).

    Returns:
        The trained :class:`MotionClassifier` (``.history`` is Keras' History).

    Raises:
        LabelError: ``train`` or ``val`` has no labels, or other vocabularies than the model's.

    Example:
        >>> clf = fit_classifier(train, val, epochs=30, minutes=5)              # doctest: +SKIP
        >>> clf.history.history["val_content_accuracy"][-1]                     # doctest: +SKIP
    """
    labelled = LabelledWindows(train)   # refuses a dataset without labels, before building
    if seed is not None:
        keras.utils.set_random_seed(int(seed))
    if isinstance(model, MotionClassifier):
        if overrides:
            raise ValueError(f"fit_classifier: overrides {sorted(overrides)} apply to a zoo entry, "
                             f"not to a built MotionClassifier")
        clf = model
        LabelledWindows(train, clf)
    else:
        cfg = resolve_config(model)
        clf = build(cfg, dataset=train, labels=train.labels.get_config(), **overrides)
        if not isinstance(clf, MotionClassifier):
            raise ConfigError(f"fit_classifier: {cfg['name']!r} builds a {type(clf).__name__}, not a "
                              f"MotionClassifier (use builder: classifier_gru)")
    del labelled
    cbs = list(callbacks or []) + ([_TimeBudget(minutes * 60)] if minutes is not None else [])
    clf.fit(train, validation_data=val, epochs=int(epochs), verbose=verbose, callbacks=cbs)
    return clf


# ---------------------------------------------------------------- classify
def _motion_frames(classifier: MotionClassifier, source: Any) -> np.ndarray:
    """A Motion / BVH path as (T, 3J) global positions in the classifier's joints, axes and fps
    (the seed reading of :func:`motionzoo.synthesis.prepare_seed`, over the whole take)."""
    from types import SimpleNamespace

    from motionzoo.synthesis import prepare_seed

    conv = copy.copy(classifier.conventions)
    conv.window = None   # the whole take, not one seed window
    try:
        sw = prepare_seed(SimpleNamespace(conventions=conv), source)
    except ValueError as err:   # the seed reader's messages, said by classify
        text = str(err)
        if not text.startswith("generate: "):
            raise
        text = "classify: " + text[len("generate: "):].replace("seed ", "take ", 1)
        if "different skeleton" in text:   # the reader's advice is about seeding a generator
            text = text.split(". Seed the model with")[0]
            text = text.replace("(model: ", "(classifier: ").replace(", seed: ", ", take: ")
            text = text.replace("from the model's", "from the classifier's")
            text += (". Classify takes of its own skeleton (its training data's), rename the take's "
                     "joints with a map of your own (motionzoo.data.joint_map.map_motion(take, "
                     "{'old': 'new', ...})), or train a classifier on this skeleton "
                     "(motionzoo.models.classifier.fit_classifier)")
        try:
            again = type(err)(text)
        except Exception:   # noqa: BLE001 - an error class that takes other arguments
            raise err from None
        raise again from None
    return sw.frames


def _array_frames(classifier: MotionClassifier, source: Any) -> np.ndarray:
    conv = classifier.conventions
    arr = np.asarray(source, dtype="float32")
    joints = conv.skeleton.n_joints
    if arr.ndim == 3 and arr.shape[-1] == 3:
        if arr.shape[1] != joints:
            raise ValueError(f"classify: an array of shape {arr.shape} as (T, J, 3) joint positions "
                             f"has {arr.shape[1]} joints; the classifier's skeleton has {joints}")
        arr = arr.reshape(len(arr), -1)
    if arr.ndim != 2 or arr.shape[1] != 3 * joints:
        found = f"{arr.shape[1] // 3 if arr.ndim == 2 and arr.shape[1] % 3 == 0 else '?'} joints"
        raise ValueError(f"classify: expected one take of global joint positions, (T, {3 * joints}) "
                         f"or (T, {joints}, 3) for the classifier's {joints} joints; found shape "
                         f"{arr.shape} ({found})")
    return arr


def take_windows(classifier: MotionClassifier, motion: Any, step: int | None = None) -> np.ndarray:
    """One take as the classifier's input windows: (N, window, input_dim), normalised.

    What :func:`classify` feeds the classifier (see there for how the take is read); give the
    result to :meth:`MotionClassifier.features` for the take's features (FID, diversity).

    Args:
        classifier: a :class:`MotionClassifier` that carries its conventions.
        motion: a Motion, a BVH path, or global joint positions (T, 3J) / (T, J, 3).
        step: frames between window starts (default: half a window).

    Raises:
        motionzoo.conventions.ConventionsError, ValueError: as :func:`classify`.

    Example:
        >>> feats = clf.features(take_windows(clf, "walk.bvh")).mean(axis=0)   # doctest: +SKIP
    """
    source = motion
    from motionzoo.bvh import Motion
    from motionzoo.conventions import missing_conventions

    conv = classifier.conventions
    if conv is None or conv.skeleton is None:
        raise missing_conventions("classify: the classifier", "a take must be put into the "
                                  "representation, joints, frame rate and normalisation it was "
                                  "trained on")
    if isinstance(source, (Motion, str, os.PathLike)):
        frames = _motion_frames(classifier, source)
    else:
        frames = _array_frames(classifier, source)
    rep = conv.representation
    feats = frames if rep is None else rep.encode(frames)[0]
    feats = np.asarray(feats, dtype="float32")
    if conv.normalizer is not None:
        feats = conv.normalizer.transform(feats).astype("float32")
    window = conv.window or classifier.window
    if len(feats) < window:
        fps = f" at {conv.fps:g} fps" if conv.fps else ""
        raise ValueError(f"classify: the take has {len(feats)} frames{fps}; the classifier reads "
                         f"{window}-frame windows, so it needs at least {window} frames")
    step = max(1, window // 2) if step is None else int(step)
    if step < 1:
        raise ValueError(f"classify: step must be >= 1 frame, found {step}")
    starts = np.arange(0, len(feats) - window + 1, step)
    view = np.lib.stride_tricks.sliding_window_view(feats, window, axis=0)   # (n, F, window)
    return np.ascontiguousarray(view[starts].transpose(0, 2, 1))


def classify(classifier: MotionClassifier, motion: Any, *, step: int | None = None,
             batch_size: int = 256) -> dict[str, dict[str, Any]]:
    """What a take is, per label field: the predicted label and the probabilities of all labels.

    The take is read with the classifier's own conventions, as :func:`motionzoo.generate` reads
    a seed: a Motion or BVH path has its joints taken by name in the classifier's skeleton's
    order, resampled to its fps and turned into its up axis; then it goes into the
    classifier's representation and normalisation. The take is cut into windows of the
    classifier's ``window`` frames every ``step`` frames, and the probabilities are the
    **mean over those windows** (one window for a take of exactly ``window`` frames).

    Args:
        classifier: a :class:`MotionClassifier` that carries its conventions (trained with
            :func:`fit_classifier`, or loaded from its ``.keras`` file).
        motion: a :class:`motionzoo.Motion`, a BVH path, or one take's global joint positions
            (T, 3J) / (T, J, 3) in the classifier's joints, units, axes and fps.
        step: frames between windows (default: half a window).
        batch_size: windows per forward pass.

    Returns:
        ``{field: {"label": str, "probabilities": {label: float}}}``, every label of the field's
        vocabulary in its order.

    Raises:
        motionzoo.conventions.ConventionsError: the classifier carries no conventions.
        ValueError: a take shorter than a window, or an array or skeleton that does not fit
            (naming the joints expected and found).

    Example:
        >>> out = motionzoo.classify(clf, "dataset-1_run_old_001.bvh")          # doctest: +SKIP
        >>> out["content"]["label"], round(out["content"]["probabilities"]["run"], 2)  # doctest: +SKIP
        ('run', 0.93)
    """
    if not isinstance(classifier, MotionClassifier):
        hint = (f" (a name or path such as {os.fspath(classifier)!r}: motionzoo.classify loads it, "
                f"or motionzoo.load it first)" if isinstance(classifier, (str, os.PathLike)) else "")
        raise TypeError(f"classify: expected a MotionClassifier (motionzoo.models.classifier), "
                        f"found {type(classifier).__name__}{hint}")
    windows = take_windows(classifier, motion, step)
    probs = classifier.probabilities(windows, batch_size=batch_size)
    out = {}
    for field, vocab in classifier.vocabularies.items():
        mean = probs[field].mean(axis=0)
        out[field] = {"label": vocab[int(np.argmax(mean))],
                      "probabilities": {label: float(p) for label, p in zip(vocab, mean)}}
    return out
