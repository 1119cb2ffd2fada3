"""The zoo's recurrent layers: Keras' LSTM / GRU with a fast torch sequence kernel.

:class:`MotionLSTM` and :class:`MotionGRU` subclass ``keras.layers.LSTM`` / ``GRU`` and
only replace the inner time loop, so weights (names, order, layout), config,
serialisation, ``stateful`` / ``reset_states``, ``return_sequences`` / ``return_state``,
``go_backwards``, dropout and masking behave exactly as in Keras. The loop is chosen
per call (``fast_path="auto"``):

- masking, ``recurrent_dropout`` or ``unroll`` -> Keras' own implementation (correct,
  slow: the generic per-step loop);
- CUDA tensors with sigmoid gates and tanh -> Keras' cuDNN path. Hard-sigmoid gates
  (the paper's) can never use cuDNN or oneDNN, which only implement sigmoid gates;
- otherwise, gates ``hard_sigmoid_keras2`` / ``sigmoid`` with tanh -> the hand-written
  autograd kernel in :mod:`motionzoo.models.layers._rnn_kernels` (one big input
  matmul, manual backward with dW / dU as single matmuls over all steps; runs on CPU
  and CUDA tensors alike); its per-step GEMM and, for float32 CPU sigmoid gates, the choice
  between it and torch's fused LSTM are timed once per machine (:mod:`._gemm`);
- any other activation -> an autograd loop over ``x_proj.unbind(0)``.

``fast_path`` may force ``"kernel"``, ``"unbind"``, ``"torch"`` (``torch._VF.lstm``/``gru``
with Keras' weights, sigmoid gates only) or ``"keras"`` (stock behaviour, for comparison).

For generation, ``get_initial_state(batch_size)`` and ``step(x_t, states)`` run one
frame with plain torch ops on the layer's weights (two matmuls, no re-tracing).

Example:
    >>> import keras
    >>> from motionzoo.models.layers import MotionLSTM
    >>> layer = MotionLSTM(8, return_sequences=True)
    >>> y = layer(keras.ops.ones((2, 5, 3)))
    >>> tuple(y.shape)
    (2, 5, 8)
    >>> h, states = layer.step(keras.ops.ones((2, 3)), layer.get_initial_state(2))
"""
from __future__ import annotations

import weakref

import keras
import torch
from keras import ops

from motionzoo.models.activations import get_activation, hard_sigmoid_keras2
from motionzoo.models.layers import _gemm
from motionzoo.models.layers import _rnn_kernels as K

FAST_PATHS = ("auto", "kernel", "unbind", "torch", "keras")
_SIGMOIDS = (keras.activations.sigmoid, torch.sigmoid, ops.sigmoid)
_TANHS = (keras.activations.tanh, torch.tanh, ops.tanh)


def _gate_name(fn) -> str | None:
    """The kernel's name for a recurrent activation, or None if the kernel lacks it."""
    if fn is hard_sigmoid_keras2:
        return "hard_sigmoid_keras2"
    if fn in _SIGMOIDS:
        return "sigmoid"
    return None


def _check_fast_path(value: str, layer: str) -> str:
    if value not in FAST_PATHS:
        raise ValueError(f"{layer}: fast_path must be one of {FAST_PATHS}, got {value!r}")
    return value


def _tensor(x, dtype=None) -> torch.Tensor:
    """A torch tensor for ``x`` (Keras Variable, tensor or array) without a detour via floatx."""
    if isinstance(x, keras.Variable):
        x = x.value
    if not isinstance(x, torch.Tensor):
        x = ops.convert_to_tensor(x, dtype=dtype)
    return x if dtype is None else x.to(dtype)


def _torch_lstm(x, h0, c0, W, U, b):
    """Keras-layout LSTM weights through torch's fused LSTM (``torch._VF.lstm``, oneDNN on CPU).

    Same gate order (i, f, g, o); sigmoid gates and tanh only.
    """
    b = torch.zeros(W.shape[1], dtype=W.dtype, device=W.device) if b is None else b
    params = [W.t().contiguous(), U.t().contiguous(), b, torch.zeros_like(b)]
    H, h, c = torch._VF.lstm(x, (h0[None], c0[None]), params, True, 1, 0.0, torch.is_grad_enabled(),
                             False, False)
    return H, h[0], c[0]


def _sigmoid_lstm_impl(x, h0) -> str:
    """``"kernel"`` or ``"torch"``: the faster of the two on this machine for this shape."""
    T, B, F = x.shape

    def kernel(x, h0, c0, W, U, b):
        return K.lstm_sequence(x, h0, c0, W, U, b, "sigmoid")

    return _gemm.choose_sequence(B, F, h0.shape[1], x.dtype, x.device,
                                 {"kernel": kernel, "torch": _torch_lstm}, length=T)


def _fast_gate(x: torch.Tensor, gate: str | None, fn) -> torch.Tensor:
    if gate == "hard_sigmoid_keras2":
        return torch.clamp(x * 0.2 + 0.5, 0.0, 1.0)
    if gate == "sigmoid":
        return torch.sigmoid(x)
    return fn(x)


class _FastRNNMixin:
    """What MotionLSTM and MotionGRU share: path choice, dropout, stateful copies."""

    def _choose_path(self, sequences, mask) -> str:
        cell = self.cell
        gate = self._gate
        tanh = cell.activation in _TANHS
        if mask is not None or self.recurrent_dropout or self.unroll:
            return "keras"
        if not getattr(cell, "reset_after", True):
            return "keras"  # GRU(reset_after=False): only Keras' generic loop has it
        if self.fast_path != "auto":
            if self.fast_path == "kernel" and not (gate and tanh):
                raise ValueError(
                    f"{self.name}: fast_path='kernel' needs activation tanh and recurrent_activation "
                    f"in {K.GATES}; got {cell.activation!r}, {cell.recurrent_activation!r}"
                )
            if self.fast_path == "torch" and not (gate == "sigmoid" and tanh and cell.use_bias):
                raise ValueError(
                    f"{self.name}: fast_path='torch' (torch._VF) needs sigmoid gates, tanh and "
                    f"use_bias=True; got {cell.recurrent_activation!r}"
                )
            return self.fast_path
        if gate == "sigmoid" and tanh and cell.use_bias and sequences.device.type == "cuda":
            return "keras"  # Keras' cuDNN path
        if gate and tanh:
            return "kernel"
        return "unbind"

    def _prepare(self, sequences, initial_state, training):
        """Inputs as Keras' optimised path prepares them: stateful copies, input dropout."""
        if self.stateful:
            # the kernel keeps the initial state for backward; Keras then assigns the new
            # state in place, so hand the kernel a copy
            initial_state = [ops.copy(s) for s in initial_state]
        if training and self.dropout:
            dp_mask = self.cell.get_dropout_mask(sequences[:, 0, :])
            sequences = sequences * ops.broadcast_to(ops.expand_dims(dp_mask, 1), ops.shape(sequences))
        weights = [_tensor(self.cell.kernel), _tensor(self.cell.recurrent_kernel)]
        weights.append(_tensor(self.cell.bias) if self.cell.use_bias else None)
        dtype = weights[0].dtype
        sequences = _tensor(sequences, dtype)
        initial_state = [_tensor(s, dtype) for s in initial_state]
        x = sequences.transpose(0, 1)  # time-major; free when the input is a transposed output
        if self.go_backwards:
            x = torch.flip(x, dims=[0])
        return x, initial_state, weights

    def _finish(self, H, states):
        last = states[0]
        outputs = H.transpose(0, 1) if self.return_sequences else last.unsqueeze(1)
        return last, outputs, list(states)

    @staticmethod
    def _step_grad_enabled(x_t, states) -> bool:
        # Generation chains hundreds of steps: recording a graph through them would keep
        # every step's activations alive. Record only when a caller asks via requires_grad.
        tensors = [x_t, *states]
        return torch.is_grad_enabled() and any(getattr(t, "requires_grad", False) for t in tensors)

    def _ensure_built(self, x_t):
        if not self.built:
            self.build((None, None, int(x_t.shape[-1])))


@keras.saving.register_keras_serializable(package="motionzoo")
class MotionLSTM(_FastRNNMixin, keras.layers.LSTM):
    """``keras.layers.LSTM`` with the paper's gate default and a fast torch sequence kernel.

    Computes exactly what ``keras.layers.LSTM`` computes with the same weights; only
    the implementation of the time loop differs (see the module docstring).

    Args:
        units: hidden size U. Weights: ``kernel`` (F, 4U), ``recurrent_kernel`` (U, 4U),
            ``bias`` (4U,), gate order i, f, c, o (Keras').
        recurrent_activation: gate activation; default ``"hard_sigmoid_keras2"``
            (Keras 2's clip(0.2x + 0.5, 0, 1), the paper's).
        fast_path: ``"auto"`` (default), ``"kernel"``, ``"unbind"``, ``"torch"`` or ``"keras"``.
        **kwargs: every other ``keras.layers.LSTM`` argument (activation, initialisers,
            unit_forget_bias, return_sequences, return_state, stateful, go_backwards,
            dropout, recurrent_dropout, ...).

    Example:
        >>> layer = MotionLSTM(16, kernel_initializer="orthogonal", unit_forget_bias=False)
        >>> tuple(layer(keras.ops.zeros((4, 10, 6))).shape)
        (4, 16)
    """

    def __init__(self, units, recurrent_activation="hard_sigmoid_keras2", fast_path="auto", **kwargs):
        self.fast_path = _check_fast_path(fast_path, "MotionLSTM")
        super().__init__(units, recurrent_activation=get_activation(recurrent_activation), **kwargs)
        self._gate = _gate_name(self.cell.recurrent_activation)   # looked up once, not per step

    def inner_loop(self, sequences, initial_state, mask, training=False):
        if isinstance(mask, (list, tuple)):
            mask = mask[0]
        path = self._choose_path(sequences, mask)
        if path == "keras":
            return super().inner_loop(sequences, initial_state, mask=mask, training=training)
        x, (h0, c0), (W, U, b) = self._prepare(sequences, initial_state, training)
        cell = self.cell
        if path == "kernel" and self.fast_path == "auto" and self._gate == "sigmoid":
            path = _sigmoid_lstm_impl(x, h0)   # torch's fused LSTM where it is faster here
        if path == "kernel":
            H, h, c = K.lstm_sequence(x, h0, c0, W, U, b, self._gate)
        elif path == "unbind":
            H, h, c = K.lstm_sequence_autograd(x, h0, c0, W, U, b, cell.activation, cell.recurrent_activation)
        else:  # "torch": oneDNN on CPU; weights converted (same gate order i, f, g, o)
            H, h, c = _torch_lstm(x, h0, c0, W, U, b)
        return self._finish(H, (h, c))

    def get_initial_state(self, batch_size):
        """Zero states ``[h, c]``, each (batch_size, units)."""
        return self.cell.get_initial_state(batch_size)

    def step(self, x_t, states, record_grad: bool = False):
        """One LSTM step for generation (and for training schemes that feed predictions back).

        Args:
            x_t: (B, F) input frame.
            states: ``[h, c]`` as returned by :meth:`get_initial_state` or a previous step.
            record_grad: record the autograd graph (training); otherwise only when ``x_t`` or
                a state requires grad (generation chains many steps).

        Returns:
            ``(h_t, [h_t, c_t])``.
        """
        self._ensure_built(x_t)
        cell = self.cell
        W, U = cell.kernel.value, cell.recurrent_kernel.value
        h, c = (_tensor(s, W.dtype) for s in states)
        x_t = _tensor(x_t, W.dtype)
        with torch.set_grad_enabled(torch.is_grad_enabled() and record_grad
                                    or self._step_grad_enabled(x_t, (h, c))):
            return self._lstm_step(x_t, h, c, W, U)

    def feedback_unroll(self, steps: int, batch: int):
        """A :class:`._feedback.FeedbackLSTM` over this layer's weights for one training unroll
        of ``steps`` frames of ``batch`` sequences that feeds predictions back (fused steps,
        weight gradients formed once), or None where this layer's step is not the fused
        kernel's arithmetic (not tanh, another gate, ``fast_path`` ``"keras"`` / ``"unbind"``,
        or not built)."""
        cell = self.cell
        if (not self.built or self._gate not in K.GATES or cell.activation not in _TANHS
                or self.fast_path in ("keras", "unbind")):
            return None
        from motionzoo.models.layers._feedback import FeedbackLSTM

        return FeedbackLSTM(cell.kernel.value, cell.recurrent_kernel.value,
                            cell.bias.value if cell.use_bias else None, self._gate, steps, batch)

    def _lstm_step(self, x_t, h, c, W, U):
        cell = self.cell
        z = torch.mm(x_t, W) if not cell.use_bias else torch.addmm(cell.bias.value, x_t, W)
        gemm = None if torch.is_grad_enabled() else self._step_gemm(U, h.shape[0])
        z = torch.addmm(z, h, U) if gemm is None else gemm.add_to(z, h)
        z_i, z_f, z_c, z_o = z.chunk(4, dim=1)
        gate, act = self._gate, cell.recurrent_activation
        c = _fast_gate(z_f, gate, act) * c + _fast_gate(z_i, gate, act) * cell.activation(z_c)
        h = _fast_gate(z_o, gate, act) * cell.activation(c)
        return h, [h, c]

    def _step_gemm(self, U, batch):
        """The machine's GEMM path for the per-frame recurrent product, prepared once per weights.

        Only for the layer's own weight tensor (not a per-call cast copy), and rebuilt when an
        optimizer update bumps its version; None means plain ``addmm``.
        """
        if not isinstance(U, torch.nn.Parameter):
            return None
        ref, version, gemm = self.__dict__.get("_frame_gemm", (None, None, None))
        if ref is None or ref() is not U or version != U._version or gemm.batch != batch:
            gemm = _gemm.StepGemm(U.detach(), batch, op="add")
            # bypass Keras' attribute tracking: this is a cache, not layer state
            self.__dict__["_frame_gemm"] = (weakref.ref(U), U._version, gemm)
        return gemm

    def get_config(self):
        return {**super().get_config(), "fast_path": self.fast_path}


@keras.saving.register_keras_serializable(package="motionzoo")
class MotionGRU(_FastRNNMixin, keras.layers.GRU):
    """``keras.layers.GRU`` (``reset_after=True`` layout) with a fast torch sequence kernel.

    Args:
        units: hidden size U. Weights: ``kernel`` (F, 3U), ``recurrent_kernel`` (U, 3U),
            ``bias`` (2, 3U) (row 0 input bias, row 1 recurrent bias), gate order z, r, h.
        recurrent_activation: gate activation; default ``"hard_sigmoid_keras2"``.
        fast_path: ``"auto"`` (default), ``"kernel"``, ``"unbind"``, ``"torch"`` or ``"keras"``.
        **kwargs: every other ``keras.layers.GRU`` argument.

    Example:
        >>> layer = MotionGRU(16, return_sequences=True)
        >>> tuple(layer(keras.ops.zeros((4, 10, 6))).shape)
        (4, 10, 16)
    """

    def __init__(self, units, recurrent_activation="hard_sigmoid_keras2", fast_path="auto", **kwargs):
        self.fast_path = _check_fast_path(fast_path, "MotionGRU")
        super().__init__(units, recurrent_activation=get_activation(recurrent_activation), **kwargs)
        self._gate = _gate_name(self.cell.recurrent_activation)   # looked up once, not per step

    def inner_loop(self, sequences, initial_state, mask, training=False):
        if isinstance(mask, (list, tuple)):
            mask = mask[0]
        path = self._choose_path(sequences, mask)
        if path == "keras":
            return super().inner_loop(sequences, initial_state, mask=mask, training=training)
        if not isinstance(initial_state, (list, tuple)):
            initial_state = [initial_state]
        x, (h0,), (W, U, b) = self._prepare(sequences, initial_state[:1], training)
        cell = self.cell
        if path == "kernel":
            H, h = K.gru_sequence(x, h0, W, U, b, self._gate)
        elif path == "unbind":
            H, h = K.gru_sequence_autograd(x, h0, W, U, b, cell.activation, cell.recurrent_activation)
        else:  # "torch": reorder Keras (z, r, h) to torch (r, z, n)
            from keras.src.backend.torch.rnn import prepare_gru_params

            params = prepare_gru_params(W, U, b, x.device)
            H, h = torch._VF.gru(x, h0[None], params, True, 1, 0.0, torch.is_grad_enabled(), False, False)
            h = h[0]
        return self._finish(H, (h,))

    def get_initial_state(self, batch_size):
        """Zero state ``[h]``, (batch_size, units)."""
        state = self.cell.get_initial_state(batch_size)
        return list(state) if isinstance(state, (list, tuple)) else [state]

    def step(self, x_t, states, record_grad: bool = False):
        """One GRU step for generation: ``(h_t, [h_t])`` (no autograd graph unless an input
        requires grad or ``record_grad``).

        Args:
            x_t: (B, F) input frame.
            states: ``[h]`` as returned by :meth:`get_initial_state` or a previous step.
            record_grad: record the autograd graph (training schemes that feed predictions back).
        """
        self._ensure_built(x_t)
        cell = self.cell
        if not cell.reset_after:
            h, new_states = cell(x_t, states)
            return h, list(new_states) if isinstance(new_states, (list, tuple)) else [new_states]
        W, U = cell.kernel.value, cell.recurrent_kernel.value
        h = _tensor(states[0], W.dtype)
        x_t = _tensor(x_t, W.dtype)
        with torch.set_grad_enabled(torch.is_grad_enabled() and record_grad
                                    or self._step_grad_enabled(x_t, (h,))):
            return self._gru_step(x_t, h, W, U)

    def _gru_step(self, x_t, h, W, U):
        cell = self.cell
        if cell.use_bias:
            xp, hp = torch.addmm(cell.bias.value[0], x_t, W), torch.addmm(cell.bias.value[1], h, U)
        else:
            xp, hp = torch.mm(x_t, W), torch.mm(h, U)
        x_z, x_r, x_h = xp.chunk(3, dim=1)
        h_z, h_r, h_h = hp.chunk(3, dim=1)
        gate, act = self._gate, cell.recurrent_activation
        z = _fast_gate(x_z + h_z, gate, act)
        r = _fast_gate(x_r + h_r, gate, act)
        hh = cell.activation(x_h + r * h_h)
        h = z * h + (1.0 - z) * hh
        return h, [h]

    def get_config(self):
        return {**super().get_config(), "fast_path": self.fast_path}
