"""MotionModel: the one model class of the zoo (a stack of recurrent layers and a head).

Every zoo entry is a :class:`MotionModel`. Training uses ``call`` on whole windows; generation
uses ``get_initial_state`` and ``step``, which push one frame through every recurrent layer's
own ``step`` and the head, so a stateful generator pays one recurrent step per new frame
instead of re-running the window.
"""
from __future__ import annotations

import warnings
from typing import Any, Sequence

import keras
import numpy as np

from motionzoo.models.conditioning import LabelConditioning, split_inputs
from motionzoo.models.heads import DistributionHead, GaussianHead
from motionzoo.models.schemes import TrainingScheme

OUTPUT_MODES = ("last", "sequence")


def _deserialize_layer(config):
    """Deserialise a sub-layer config, resolving serialised activations first.

    Keras writes registered activation functions as dicts; resolving them to callables before
    the layer's constructor runs means layers that accept names or callables both load.
    """
    if isinstance(config, keras.layers.Layer):
        return config
    config = dict(config)
    inner = dict(config.get("config", {}))
    for key in ("activation", "recurrent_activation"):
        if isinstance(inner.get(key), dict):
            inner[key] = keras.activations.deserialize(inner[key])
    config["config"] = inner
    return keras.saving.deserialize_keras_object(config)


@keras.saving.register_keras_serializable(package="motionzoo")
class MotionModel(keras.Model):
    """Stacked recurrent layers, a head, optionally a residual connection to the last frame.

    ``call(x)`` maps (B, T, D) to (B, D) when ``output_mode == "last"`` (predict the frame after
    the window) or to (B, T, D) when ``output_mode == "sequence"`` (predict the next frame at
    every step). With ``residual=True`` the head predicts the change from the input frame and
    the frame is added back (Martinez et al. 2017). With no recurrent layers and no head the
    model is the zero-velocity baseline: it repeats its input frame.

    Args:
        recurrent: recurrent layers in order (each with ``get_initial_state(batch_size)`` and
            ``step(x_t, states)``, e.g. ``MotionLSTM``); layer configs (dicts) are accepted too.
        head: layers applied in order to the last recurrent output (e.g. ``[Dense(3J)]``).
        output_mode: ``"last"`` or ``"sequence"``.
        residual: add the input frame to the head's output.
        input_dim: features per frame (3J); when given the model is built right away.
        window: the window length the entry was trained on (information for generation).
        zoo_config: the resolved zoo configuration the model was built from (kept on save).
        training_scheme: what the model is fed in ``fit`` (a ``training:`` section or a
            :class:`~motionzoo.models.schemes.TrainingScheme`): teacher forcing (default),
            auto-conditioning or scheduled sampling, with optional input noise. Only
            ``call(x, training=True)`` changes; inference is unaffected.
        conventions: the data conventions generation needs (a
            :class:`motionzoo.conventions.Conventions` or its ``get_config()`` mapping):
            normaliser, skeleton, frame rate, window, representation, cm per unit. Saved in
            the ``.keras`` file (and every ``ModelCheckpoint``) as plain data;
            ``motionzoo.build(..., dataset=train)``, ``model.fit(train)`` on a
            ``MotionSequence`` and ``motionzoo.train_run`` set them, and
            :func:`motionzoo.generate` uses them by default. May be set later
            (``model.conventions = ...``).
        conditioning: label conditioning (issue 19), or None for an unconditioned model: a
            :class:`~motionzoo.models.conditioning.LabelConditioning` or its ``get_config()``
            mapping (the label fields and vocabularies, the embedding size per field and, once
            fitted on data, a neutral pose per label). A conditioned model takes
            ``{"frames": (B, T, D), "labels": (B, F) or (B, T, F) label ids}``: every field's
            learned embedding is fed in beside the frame at every step.
        **kwargs: ``keras.Model`` arguments (``name``, ...).

    Example:
        >>> from motionzoo.models.layers import MotionLSTM
        >>> model = MotionModel([MotionLSTM(8)], [keras.layers.Dense(6)], input_dim=6)
        >>> model(keras.ops.zeros((2, 5, 6))).shape
        torch.Size([2, 6])
        >>> states = model.get_initial_state(2)
        >>> frame, states = model.step(keras.ops.zeros((2, 6)), states)
    """

    def __init__(
        self,
        recurrent: Sequence[Any] = (),
        head: Sequence[Any] = (),
        output_mode: str = "last",
        residual: bool = False,
        input_dim: int | None = None,
        window: int | None = None,
        zoo_config: dict | None = None,
        training_scheme: Any = None,
        conventions: Any = None,
        conditioning: Any = None,
        **kwargs,
    ):
        super().__init__(**kwargs)
        if output_mode not in OUTPUT_MODES:
            raise ValueError(f"MotionModel: output_mode must be one of {OUTPUT_MODES}, "
                             f"got {output_mode!r}")
        if not recurrent and not head and not residual:
            raise ValueError("MotionModel: needs recurrent layers, a head or residual=True "
                             "(the zero-velocity baseline)")
        self.recurrent_layers = [_deserialize_layer(layer) for layer in recurrent]
        self.head_layers = [_deserialize_layer(layer) for layer in head]
        self.output_mode = output_mode
        self.residual = bool(residual)
        self.input_dim = None if input_dim is None else int(input_dim)
        self.window = None if window is None else int(window)
        self.zoo_config = zoo_config
        self.training_scheme = (training_scheme if isinstance(training_scheme, TrainingScheme)
                                else TrainingScheme.from_config(training_scheme))
        if self.training_scheme.feeds_back and (output_mode != "sequence" or not self.recurrent_layers):
            raise ValueError(f"MotionModel: training scheme {self.training_scheme.scheme!r} feeds "
                             f"predictions back at every step; it needs recurrent layers and "
                             f"output_mode='sequence', found output_mode={output_mode!r}")
        self.conventions = conventions
        # conventions given here come with the weights trained under them (a saved model, a
        # preset); build(dataset=) attaches them to fresh weights afterwards
        object.__setattr__(self, "_trained_under_conventions", conventions is not None)
        self.conditioning = LabelConditioning.resolve(conditioning)
        if self.conditioning is not None and not self.recurrent_layers:
            raise ValueError("MotionModel: label conditioning feeds the labels' embeddings to the "
                             "recurrent layers; this model has none")
        # one Embedding per label field, in the conditioning's field order (a list: Keras tracks it)
        self.label_embeddings = [] if self.conditioning is None else self.conditioning.make_layers()
        #: the epoch schedules read (set by motionzoo.callbacks.TrainingSchedule)
        self.training_epoch = 0
        self._states_per_layer = None
        if self.input_dim is not None:
            self.build((None, self.window, self.input_dim))

    @property
    def conventions(self) -> Any:
        """The model's :class:`~motionzoo.conventions.Conventions`, or None."""
        return self._conventions

    @conventions.setter
    def conventions(self, value: Any) -> None:
        from motionzoo.conventions import Conventions

        if value is not None and not isinstance(value, Conventions):
            value = Conventions.from_config(value)
        # object.__setattr__: Keras' attribute tracking has nothing to track here
        object.__setattr__(self, "_conventions", value)

    def fit(self, x=None, y=None, *args, **kwargs):
        """``keras.Model.fit``; on a :class:`motionzoo.data.MotionSequence` the model first takes
        that data's conventions (``model.conventions``: normaliser, representation, skeleton, fps,
        window, cm per unit), so every checkpoint written during the fit and ``model.save``
        carry them and :func:`motionzoo.generate` can take a BVH seed.

        A model is what it was trained on: conventions already attached are replaced by those of
        the sequence it is fitted on. Other inputs (arrays, ``tf.data``, generators) leave them
        as they are.

        Raises:
            ValueError: the sequence's frames have another number of features than the model's,
                or its targets are not what the model predicts (``targets="next"`` for
                ``output_mode="last"``, ``"sequence"`` for ``"sequence"``); the same for a
                MotionSequence given as ``validation_data``.

        Example:
            >>> model = motionzoo.build("lstm3_small", input_dim=train.n_features)  # doctest: +SKIP
            >>> model.fit(train, epochs=1)                                        # doctest: +SKIP
            >>> model.conventions.fps == train.fps                                # doctest: +SKIP
            True
        """
        from motionzoo.conventions import Conventions
        from motionzoo.data.sequence import MotionSequence

        width = int(x.n_features) if isinstance(x, MotionSequence) else None
        if width is not None and self.input_dim is not None and width != self.input_dim:
            raise ValueError(
                f"{type(self).__name__}.fit: the MotionSequence has {x.n_features} values per "
                f"frame ({x.representation} representation, {x.n_joints} joints), the model "
                f"takes {self.input_dim}; build the model for this data with "
                f"motionzoo.build(name, dataset=train)")
        for data, where in ((x, "the MotionSequence"), (kwargs.get("validation_data"), "validation_data")):
            if isinstance(data, MotionSequence):
                self._check_targets(data, where)
        if isinstance(x, MotionSequence):
            self._warn_other_normalizer(x)
            self.conventions = Conventions.from_dataset(x, self.zoo_config)
            object.__setattr__(self, "_trained_under_conventions", True)
            if self.conditioning is not None:
                x = self.label_inputs(x, "fit")
                self.conditioning.fit_poses(x)   # the neutral pose per label, for seed=None
        if self.conditioning is not None and isinstance(kwargs.get("validation_data"), MotionSequence):
            kwargs["validation_data"] = self.label_inputs(kwargs["validation_data"], "fit: validation_data")
        return super().fit(x, y, *args, **kwargs)

    def _warn_other_normalizer(self, sequence: Any) -> None:
        """Fine-tuning trained weights on data scaled by another normaliser (one fitted on the new
        files) changes every input they see: say so, and how to keep the model's."""
        old = getattr(self.conventions, "normalizer", None)
        new = getattr(sequence, "normalizer", None)
        trained = getattr(self, "_trained_under_conventions", False) or hasattr(self, "preset_card")
        if not trained or old is None or new is None \
                or new is old or not (old.fitted and new.fitted):
            return
        if old.mean_.shape == new.mean_.shape and np.allclose(old.mean_, new.mean_) \
                and np.allclose(old.scale_, new.scale_):
            return
        warnings.warn(
            f"{type(self).__name__}.fit: the model's weights were trained on data scaled by its own "
            f"normaliser (model.conventions.normalizer), and this MotionSequence is scaled by another "
            f"(fitted on its files), so the trained weights see other inputs and the model takes the "
            f"new normaliser. To fine-tune, make the data with the model's: "
            f"motionzoo.runs.make_splits(config, paths, normalizer=model.conventions.normalizer) or "
            f"MotionSequence(..., normalizer=model.conventions.normalizer); to train afresh, build a "
            f"new model", UserWarning, stacklevel=3)

    def _check_targets(self, sequence: Any, where: str) -> None:
        """Refuse a MotionSequence whose targets this model does not predict, before Keras
        meets the shapes (a (B, D) target against (B, T, D) predictions, or the reverse)."""
        from motionzoo.models.registry import list_models, model_config

        want = "sequence" if self.output_mode == "sequence" else "next"
        if sequence.targets == want:
            return
        entry = (self.zoo_config or {}).get("name")
        # the registered entry's data settings (the model's own config records the data it was
        # built for)
        data = (model_config(entry).get("data") or {}) if entry in list_models() else {}
        what = {"next": "the frame after each window", "sequence": "the next frame at every frame"}
        recipe = (f"; or all three parts as the entry {entry!r} makes them (window "
                  f"{data.get('window', 200)}, targets {data.get('targets', want)!r}, ...): "
                  f"motionzoo.runs.make_splits(motionzoo.model_config({entry!r}), paths)"
                  if data else "")
        raise ValueError(
            f"{type(self).__name__}.fit: {where} has targets={sequence.targets!r} "
            f"({what[sequence.targets]}), but this model (output_mode={self.output_mode!r}) "
            f"predicts {what[want]}; make the data with targets={want!r} "
            f"(motionzoo.split(paths, targets={want!r}, ...) or MotionSequence(..., "
            f"targets={want!r})){recipe}")

    def label_inputs(self, sequence: Any, where: str = "fit") -> Any:
        """A labelled MotionSequence as this conditioned model is fed it: batches
        ``({"frames": X, "labels": ids}, y)`` with this model's label ids.

        Raises:
            LabelError: the sequence has no labels, or other label fields than the model's.
        """
        from motionzoo.data.labels import LabelError

        if sequence.labels is None:
            raise LabelError(f"{type(self).__name__}.{where}: model {self.name!r} is conditioned on "
                             f"{self.conditioning.describe()} and the MotionSequence has no labels; "
                             f"make it with labels= (e.g. labels='bandai')")
        if tuple(sequence.labels.fields) != self.conditioning.fields:
            raise LabelError(f"{type(self).__name__}.{where}: model {self.name!r} is conditioned on "
                             f"{self.conditioning.describe()}; the MotionSequence's labels have the "
                             f"fields {list(sequence.labels.fields)}")
        if sequence.label_inputs and sequence.label_vocabularies == self.conditioning.vocabularies:
            return sequence
        return sequence.with_label_inputs(self.conditioning.labels)

    @property
    def conditioned(self) -> bool:
        """Whether the model takes label ids beside its frames (``conditioning``)."""
        return self.conditioning is not None

    @property
    def recurrent_input_dim(self) -> int | None:
        """Values per step into the first recurrent layer: the frame's, plus the label
        embeddings of a conditioned model."""
        if self.input_dim is None:
            return None
        return self.input_dim + (0 if self.conditioning is None else self.conditioning.width)

    def label_condition(self, ids):
        """The label embeddings fed beside each frame: ``(B, F)`` ids -> ``(B, E)``, or
        ``(B, T, F)`` ids -> ``(B, T, E)`` (E = ``conditioning.width``)."""
        if self.conditioning is None:
            raise ValueError(f"MotionModel {self.name!r} is not conditioned on labels; it takes "
                             f"frames only")
        ids = keras.ops.cast(keras.ops.convert_to_tensor(ids), "int32")
        if int(ids.shape[-1]) != len(self.label_embeddings):
            raise ValueError(f"MotionModel {self.name!r}: expected label ids with "
                             f"{len(self.label_embeddings)} fields ({self.conditioning.describe()}) "
                             f"in the last axis; found shape {tuple(ids.shape)}")
        parts = [emb(ids[..., k]) for k, emb in enumerate(self.label_embeddings)]
        return parts[0] if len(parts) == 1 else keras.ops.concatenate(parts, axis=-1)

    def _with_condition(self, frames, condition):
        """``frames`` (B, T, D) or (B, D) with the label embeddings appended (broadcast over T)."""
        if condition is None:
            return frames
        condition = keras.ops.cast(condition, frames.dtype)
        if len(frames.shape) == 3 and len(condition.shape) == 2:
            condition = keras.ops.broadcast_to(
                keras.ops.expand_dims(condition, 1),
                (keras.ops.shape(frames)[0], keras.ops.shape(frames)[1], int(condition.shape[-1])))
        return keras.ops.concatenate([frames, condition], axis=-1)

    def _split(self, inputs):
        """``(frames, label embeddings or None)`` of a call's inputs, checked."""
        frames, ids = split_inputs(inputs)
        if self.conditioning is None:
            if ids is not None:
                raise ValueError(f"MotionModel {self.name!r} is not conditioned on labels; it was "
                                 f"given labels beside its frames")
            return frames, None
        if ids is None:
            raise ValueError(f"MotionModel {self.name!r} is conditioned on "
                             f"{self.conditioning.describe()}; call it with {{'frames': x, "
                             f"'labels': (B, {len(self.conditioning.fields)}) ids}}")
        return frames, self.label_condition(ids)

    def build(self, input_shape):
        if isinstance(input_shape, dict):
            input_shape = input_shape["frames"]
        shape = tuple(input_shape)
        if self.conditioning is not None:
            for emb in self.label_embeddings:
                if not emb.built:
                    emb.build((None,))
            shape = shape[:-1] + (int(shape[-1]) + self.conditioning.width,)
        for layer in self.recurrent_layers:
            if not layer.built:
                layer.build(shape)
            shape = tuple(layer.compute_output_shape(shape))
        if len(shape) == 3 and self.output_mode == "last":
            shape = (shape[0], shape[2])
        for layer in self.head_layers:
            if not layer.built:
                layer.build(shape)
            shape = tuple(layer.compute_output_shape(shape))
        if self.input_dim is None:
            self.input_dim = input_shape[-1]

    @property
    def output_distribution(self) -> DistributionHead | None:
        """The stochastic output head (the last head layer, a
        :class:`~motionzoo.models.heads.DistributionHead`), or None for a deterministic model."""
        last = self.head_layers[-1] if self.head_layers else None
        return last if isinstance(last, DistributionHead) else None

    def _head_output(self, h, frame):
        """``(frame, params)``: the frame deterministic consumers get and, for a stochastic head,
        its distribution parameters (None otherwise)."""
        dist = self.output_distribution
        if dist is None:
            return self._head(h, frame), None
        for layer in self.head_layers[:-1]:
            h = layer(h)
        params = dist(h)
        if self.residual:
            params = dist.shift(params, frame)
        return dist.frame(params), params

    def _feedback_head(self):
        """The head as plain torch ops for a feedback unroll, or None (the Keras calls run).

        Per frame a Keras layer call costs about 0.35 ms against 0.02 ms for its product
        (``lstm3_long_small``, batch 64): 60 calls were 6% of an auto-conditioned training step.
        Only plain Dense layers computing in their variables' dtype (no LoRA, no quantisation)
        and a deterministic head take it; the ops are Dense's own (matmul, add, activation), so
        the frames are the same.
        """
        if self.output_distribution is not None or keras.backend.backend() != "torch":
            return None
        dense = self.head_layers
        if not all(type(layer) is keras.layers.Dense and layer.built and layer.quantization_mode is None
                   and not getattr(layer, "lora_enabled", False)
                   and layer.compute_dtype == layer.variable_dtype for layer in dense):
            return None
        import torch

        linear = keras.activations.linear

        def head(h, frame):
            out = h
            for layer in dense:
                out = torch.matmul(out, layer.kernel.value)
                if layer.use_bias:
                    out = out + layer.bias.value
                if layer.activation is not linear:
                    out = layer.activation(out)
            if self.residual:
                out = frame if not dense else frame + out
            return out, None

        return head

    def _head(self, h, frame):
        if self.output_distribution is not None:
            return self._head_output(h, frame)[0]
        for layer in self.head_layers:
            h = layer(h)
        if self.residual:
            h = frame if not self.head_layers else frame + h
        return h

    def call(self, inputs, training=None):
        """The predicted frame(s). A stochastic head returns its mean / mode frame here and keeps
        the distribution parameters of this call for :meth:`compute_loss` (see
        :meth:`distribution`)."""
        if self.output_distribution is None:
            return self._forward(inputs, training)[0]
        frame, params = self._forward(inputs, training)
        # Keras' train/test step calls compute_loss(y_pred=frame) right after this call
        object.__setattr__(self, "_last_params", (frame, params))
        return frame

    def distribution(self, inputs, training=None):
        """The stochastic head's packed parameters for ``inputs`` (B, T, D): (B, P) in ``"last"``
        mode, (B, T, P) in ``"sequence"`` mode (layout: the head's class). None for a
        deterministic model."""
        return self._forward(inputs, training)[1]

    def _forward(self, inputs, training=None):
        inputs, condition = self._split(inputs)
        if training and self.recurrent_layers:
            scheme = self.training_scheme
            std = scheme.noise_std(self.training_epoch)
            if std > 0:
                inputs = inputs + std * keras.random.normal(keras.ops.shape(inputs), dtype=inputs.dtype)
            ratio = scheme.teacher_forcing_ratio(self.training_epoch)
            if scheme.feeds_back and ratio < 1.0:
                return self._feedback_call(inputs, ratio, condition)
        h = self._with_condition(inputs, condition)
        for layer in self.recurrent_layers:
            h = layer(h)
        if self.output_mode == "last":
            if len(h.shape) == 3:
                h = h[:, -1, :]
            return self._head_output(h, inputs[:, -1, :])
        return self._head_output(h, inputs)

    def compute_loss(self, x=None, y=None, y_pred=None, sample_weight=None, training=True):
        """The compiled loss, plus ``training.bone_loss`` times the bone-length term
        (:class:`motionzoo.bones.BoneLengthLoss`) while training, when that weight is set (a zoo
        entry's ``loss: {mse: 1.0, bone_length: w}`` sets the same weight, through ``build``).
        Validation and evaluation losses stay the compiled loss alone.

        With a stochastic head (``architecture.output_head``) the compiled loss is replaced by
        the head's negative log-likelihood per value (training and validation alike); the bone
        term still applies to ``y_pred``, the mean / mode frame."""
        if self.output_distribution is None:
            loss = super().compute_loss(x, y, y_pred, sample_weight, training=training)
        else:
            loss = self._nll_loss(x, y, y_pred, sample_weight, training)
        weight = self.training_scheme.bone_loss
        if not (training and weight > 0 and y is not None and y_pred is not None):
            return loss
        term = getattr(self, "_bone_term", None)
        if term is None or term[0] is not self.conventions:
            from motionzoo.bones import BoneLengthLoss

            term = (self.conventions, BoneLengthLoss.for_conventions(self.conventions))
            object.__setattr__(self, "_bone_term", term)   # plain data, nothing to track
        return loss + weight * term[1](y, y_pred)

    def _nll_loss(self, x, y, y_pred, sample_weight, training):
        last = getattr(self, "_last_params", None)
        object.__setattr__(self, "_last_params", None)   # let the graph go
        if last is not None and last[0] is y_pred:
            params = last[1]
        else:   # y_pred not from the last call: recompute its parameters
            params = self._forward(x, training)[1]
        loss = self.output_distribution.nll(y, params, sample_weight)
        compiled = getattr(self, "_compile_loss", None)
        if compiled is not None and not compiled.built:
            # never called here, so never built by itself: Keras would then rebuild the whole
            # model on meta tensors before every train_on_batch / evaluate (about 1 s each at
            # lstm3_long_small's size)
            compiled.build(y, y_pred)
        for extra in self.losses:   # regularisers, as Keras' compute_loss adds them
            loss = loss + keras.ops.cast(extra, loss.dtype)
        return loss

    def _feedback_call(self, inputs, ratio: float, condition=None):
        """Sequence-mode forward pass in which some input frames are the model's own previous
        predictions (auto-conditioning's blocks, or scheduled sampling's coin per sequence)."""
        scheme = self.training_scheme
        batch, steps = int(inputs.shape[0]), int(inputs.shape[1])
        states = self.get_initial_state(batch)
        outputs, params, previous = [], [], None
        # one fused autograd node per frame for the whole stack, weight gradients formed once
        # per unroll (None: some layer has no fused step; the layers' own steps run)
        unrolls = [getattr(layer, "feedback_unroll", lambda *_: None)(steps, batch)
                   for layer in self.recurrent_layers]
        stack = None
        if unrolls and all(u is not None for u in unrolls) and len(states) == 2 * len(unrolls):
            from motionzoo.models.layers._feedback import FeedbackStack

            stack = FeedbackStack(unrolls)
        head = self._feedback_head()
        whole = self._whole_unroll_head(stack, head, condition, states, inputs)
        if whole is not None:   # every frame in one autograd node (no node per frame at all)
            real = [True] + [scheme.uses_real_frame(t) if scheme.scheme == "auto_conditioning"
                             else keras.random.uniform((batch, 1)) < ratio for t in range(1, steps)]
            if condition is not None:
                condition = keras.ops.cast(condition, inputs.dtype)
            out = stack.sequence(inputs, real, *whole, self.residual, states, condition)
            return out if isinstance(out, tuple) else (out, None)
        head = head or self._head_output
        for t in range(steps):
            frame = inputs[:, t]
            if t > 0:
                if scheme.scheme == "auto_conditioning":
                    if not scheme.uses_real_frame(t):
                        frame = previous
                else:
                    real = keras.random.uniform((batch, 1)) < ratio
                    frame = keras.ops.where(real, frame, previous)
            step_in = frame if condition is None else self._with_condition(
                frame, condition if len(condition.shape) == 2 else condition[:, t])
            if stack is None:
                h, states = self._step_layers(step_in, states, record_grad=True)
            else:
                h, states = stack.step(keras.ops.cast(step_in, stack.weights.dtype), states)
            previous, p = head(h, frame)
            outputs.append(previous)
            params.append(p)
        stacked = None if params[0] is None else keras.ops.stack(params, axis=1)
        return keras.ops.stack(outputs, axis=1), stacked

    def _whole_unroll_head(self, stack, head, condition, states, inputs):
        """``(kernel, bias)`` of the one linear head when the whole feedback unroll can run as
        one node (:meth:`._feedback.FeedbackStack.sequence`), else None: the fused stack, one
        plain Dense layer as torch ops (``head``) or a Gaussian head computing in its variables'
        dtype, constant initial states, float32 frames and weights (labels are fine)."""
        if stack is None or len(self.head_layers) != 1:
            return None
        layer = self.head_layers[0]
        if type(layer) is GaussianHead:
            if not layer.built or layer.compute_dtype != layer.variable_dtype:
                return None
        elif head is None or layer.activation is not keras.activations.linear:
            return None
        if any(getattr(s, "requires_grad", False) for s in states):
            return None
        kernel = layer.kernel.value
        if not (inputs.dtype == kernel.dtype == stack.weights.dtype):
            return None
        if condition is not None and condition.device != kernel.device:
            return None
        bias = layer.bias.value if getattr(layer, "use_bias", True) else None
        return kernel, bias

    def _step_layers(self, frame, states, record_grad=False):
        if self._states_per_layer is None:
            self._states_per_layer = [len(layer.get_initial_state(1))
                                      for layer in self.recurrent_layers]
        h, new_states, start = frame, [], 0
        for layer, count in zip(self.recurrent_layers, self._states_per_layer):
            layer_states = list(states[start:start + count])
            if record_grad:
                h, layer_states = layer.step(h, layer_states, record_grad=True)
            else:
                h, layer_states = layer.step(h, layer_states)
            new_states.extend(layer_states)
            start += count
        return h, new_states

    def compute_output_shape(self, input_shape):
        if isinstance(input_shape, dict):
            input_shape = input_shape["frames"]
        if self.output_mode == "last":
            return (input_shape[0], input_shape[-1])
        return tuple(input_shape)

    # --- generation interface -------------------------------------------------------------

    def get_initial_state(self, batch_size: int) -> list:
        """Zero states for ``batch_size`` sequences: a flat list, the layers' states in order."""
        states = []
        for layer in self.recurrent_layers:
            states.extend(layer.get_initial_state(batch_size))
        return states

    def step(self, frame, states: list, *, sampler=None, condition=None):
        """Advance one frame: ``frame`` (B, D) and ``states`` -> (next frame (B, D), new states).

        Feeding the frames of a seed one by one from ``get_initial_state`` gives, at the last
        frame, the same prediction as ``call(seed)`` (and, in sequence mode, every step's).

        Args:
            frame: the current frame, (B, D).
            states: the flat state list from ``get_initial_state`` or the previous ``step``.
            sampler: for a stochastic head, a :class:`motionzoo.models.heads.FrameSampler`: the
                next frame is drawn from the head instead of being its mean / mode.
            condition: for a conditioned model, the label embeddings of this step, (B, E), from
                :meth:`label_condition` (a label schedule passes another one from its frame on).

        Returns:
            ``(next_frame, new_states)``.
        """
        if self._states_per_layer is None:
            self._states_per_layer = [len(layer.get_initial_state(1))
                                      for layer in self.recurrent_layers]
        if len(states) != sum(self._states_per_layer):
            raise ValueError(f"MotionModel.step: expected {sum(self._states_per_layer)} state "
                             f"tensors, got {len(states)}")
        frame = keras.ops.convert_to_tensor(frame)  # a residual head adds it to a tensor
        if (condition is None) != (self.conditioning is None):
            raise ValueError(f"MotionModel.step: model {self.name!r} "
                             + ("is conditioned on labels: pass condition=model.label_condition(ids)"
                                if condition is None else "is not conditioned on labels; found condition="))
        h, new_states = self._step_layers(self._with_condition(frame, condition), states)
        if sampler is not None and self.output_distribution is not None:
            return sampler(self._head_output(h, frame)[1]), new_states
        return self._head(h, frame), new_states

    # --- serialisation --------------------------------------------------------------------

    def get_config(self) -> dict[str, Any]:
        config = super().get_config()
        config.update(
            recurrent=[keras.saving.serialize_keras_object(layer) for layer in self.recurrent_layers],
            head=[keras.saving.serialize_keras_object(layer) for layer in self.head_layers],
            output_mode=self.output_mode,
            residual=self.residual,
            input_dim=self.input_dim,
            window=self.window,
            zoo_config=self.zoo_config,
            training_scheme=self.training_scheme.get_config(),
            conventions=None if self.conventions is None else self.conventions.get_config(),
        )
        if self.conditioning is not None:   # unconditioned models keep the config they had
            config["conditioning"] = self.conditioning.get_config()
        return config

    @classmethod
    def from_config(cls, config, custom_objects=None):
        return cls(**config)
