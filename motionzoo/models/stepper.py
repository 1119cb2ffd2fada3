"""One generated frame per call at the speed of the matmuls: a model's step on raw torch weights.

``MotionModel.step`` goes through Keras layers for every frame: variable reads, dtype
conversions, two matmuls and a dozen elementwise ops per LSTM layer, a Keras ``Dense`` for
the head. For a paper-size LSTM3 that is about 2x the cost of the matmuls themselves.
:class:`FrameStepper` takes the weights once and then runs a frame as

- one matmul per LSTM layer against ``[W; U]`` stacked (the input and the recurrent part
  in one GEMM), on weights prepared once for the GEMM path this machine chose for the shape
  (timed once and cached, as the training kernels choose theirs; see ``_PackedLinear``), and
  hard sigmoid's ``0.2 z + 0.5`` folded into the weights, so a gate is a single in-place
  ``clamp_``;
- in-place gate and cell arithmetic on preallocated buffers (nothing allocated per frame
  but the returned frame), and the layer's new ``h`` written straight into the next GEMM's
  input buffer; with the fused extension (float32 CPU) all LSTM layers of a frame run in one
  C++ call (``stepper_frame``: the same ops, 1.09x a frame at ``lstm3_long_small``'s size);
- on CUDA, optionally (``cuda_graph=True``, not yet measured on a GPU) the whole frame
  captured once in a CUDA graph and replayed: one launch instead of ~40 small kernels.

It computes what ``MotionModel.step`` computes (same float32 ops up to summation order:
agreement to ~1e-6 relative; tested). Models it cannot run (GRU ``reset_after=False``,
activations other than tanh with sigmoid / hard-sigmoid gates, non-linear heads, a
subclass with its own ``step``) get ``None`` from :meth:`FrameStepper.from_model`, and
generation falls back to ``model.step``.

Example:
    >>> import keras, motionzoo
    >>> from motionzoo.models.stepper import FrameStepper
    >>> model = motionzoo.build("lstm3_small", input_dim=6, units=8)
    >>> stepper = FrameStepper.from_model(model, batch_size=2)
    >>> stepper.set_states(model.get_initial_state(2))
    >>> tuple(stepper(keras.ops.zeros((2, 6))).shape)
    (2, 6)
"""
from __future__ import annotations

from typing import Any, Sequence

import keras
import torch

from motionzoo.models.base import MotionModel
from motionzoo.models.heads import DistributionHead
from motionzoo.models.layers import _fused
from motionzoo.models.layers import _rnn_kernels as K
from motionzoo.models.layers._gemm import StepGemm
from motionzoo.models.layers.recurrent import _TANHS, MotionGRU, MotionLSTM, _gate_name

__all__ = ["FrameStepper"]

_LINEAR = (None, keras.activations.linear)


def _value(variable) -> torch.Tensor:
    return variable.value.detach() if isinstance(variable, keras.Variable) else torch.as_tensor(variable)


class _PackedLinear:
    """``x @ w + b`` for a fixed batch size, on the GEMM path this machine chose for the shape.

    The path (MKL packed GEMM, oneDNN's prepacked inner product, ``mm`` or ``linear``) is
    :func:`motionzoo.models.layers._gemm.choose`'s: timed once per shape, batch and thread
    count and cached on disk per CPU model, ISA and torch version (``$MOTIONZOO_GEMM`` forces
    one). The same choice the training kernels make, so a machine whose packed GEMM loses to
    oneDNN (AVX-512) or to plain ``mm`` steps on the winner. The bias goes into the product
    (the paths agree to float32 rounding). Elsewhere than float32 CPU: ``addmm``.
    """

    def __init__(self, w: torch.Tensor, b: torch.Tensor | None, batch: int):
        self.w, self.b, self.batch = w.contiguous(), b, int(batch)
        self.gemm = None
        self.mode = "addmm"
        if w.device.type == "cpu" and w.dtype == torch.float32:
            self.gemm = StepGemm(self.w, self.batch)
            self.mode = self.gemm.path

    def native(self) -> tuple | None:
        """``(kind, w, wt, bias)`` for the fused extension's frame (the same ops), or None."""
        spec = None if self.gemm is None else self.gemm.native()
        return None if spec is None or spec[3] != self.batch else (*spec[:3], self.b)

    def __call__(self, x: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
        """The product, in ``out`` or (the prepacked paths allocate theirs) a new tensor."""
        if self.gemm is not None and self.gemm.w is None:   # packed, onednn, linear
            return self.gemm(x, self.b)
        if out is None:
            out = x.new_empty(x.shape[0], self.w.shape[1])
        if self.b is not None:
            torch.addmm(self.b, x, self.w, out=out)
        else:
            torch.mm(x, self.w, out=out)
        return out


class _LSTMStep:
    """One MotionLSTM layer: buffer ``xh = [x, h]`` (B, F + U), state ``c`` (B, U)."""

    n_states = 2

    def __init__(self, layer: MotionLSTM, in_dim: int, batch: int, dtype, device):
        cell = layer.cell
        U = cell.units
        W, R = _value(cell.kernel).to(dtype), _value(cell.recurrent_kernel).to(dtype)
        b = _value(cell.bias).to(dtype) if cell.use_bias else None
        self.gate = _gate_name(cell.recurrent_activation)
        if self.gate == "hard_sigmoid_keras2":
            W, R, b = K._hard_sigmoid_affine(W, R, b, U)
        self.U, self.F = U, in_dim
        self.linear = _PackedLinear(torch.cat([W, R], 0).to(device),
                                    None if b is None else b.to(device), batch)
        opts = dict(dtype=dtype, device=device)
        self.xh = torch.zeros(batch, in_dim + U, **opts)
        self.z = torch.empty(batch, 4 * U, **opts)
        self.c = torch.zeros(batch, U, **opts)
        self.tc = torch.empty(batch, U, **opts)

    @property
    def h(self) -> torch.Tensor:
        return self.xh[:, self.F:]

    def set_states(self, states: Sequence[torch.Tensor]) -> None:
        self.h.copy_(states[0])
        self.c.copy_(states[1])

    def states(self) -> list[torch.Tensor]:
        return [self.h.clone(), self.c.clone()]

    def input(self) -> torch.Tensor:
        return self.xh[:, : self.F]

    def __call__(self) -> torch.Tensor:
        U, z = self.U, self.linear(self.xh, self.z)
        ops = _fused.usable(z)
        if ops is not None:   # the pointwise work in one pass; c updated in place, h into xh
            code = _fused.GATE_CODES["clamp" if self.gate == "hard_sigmoid_keras2" else "sigmoid"]
            ops.cell_forward(z, self.c, None, self.h, self.c, self.tc, 3 * U, 2 * U, code)
            return self.h
        if self.gate == "hard_sigmoid_keras2":
            z[:, : 2 * U].clamp_(0.0, 1.0)
            z[:, 3 * U:].clamp_(0.0, 1.0)
        else:
            z[:, : 2 * U].sigmoid_()
            z[:, 3 * U:].sigmoid_()
        z[:, 2 * U: 3 * U].tanh_()
        self.c.mul_(z[:, U: 2 * U]).addcmul_(z[:, :U], z[:, 2 * U: 3 * U])
        torch.tanh(self.c, out=self.tc)
        torch.mul(z[:, 3 * U:], self.tc, out=self.h)
        return self.h


class _GRUStep:
    """One MotionGRU layer (``reset_after=True``): input buffer ``x`` (B, F), state ``h``."""

    n_states = 1

    def __init__(self, layer: MotionGRU, in_dim: int, batch: int, dtype, device):
        cell = layer.cell
        U = cell.units
        W, R = _value(cell.kernel).to(dtype).to(device), _value(cell.recurrent_kernel).to(dtype).to(device)
        if cell.use_bias:
            bias = _value(cell.bias).to(dtype).to(device)
            b_in, b_rec = (bias[0], bias[1]) if bias.ndim == 2 else (bias, None)
        else:
            b_in = b_rec = None
        self.gate, self.U, self.F = _gate_name(cell.recurrent_activation), U, in_dim
        self.lin_x, self.lin_h = _PackedLinear(W, b_in, batch), _PackedLinear(R, b_rec, batch)
        opts = dict(dtype=dtype, device=device)
        self.x = torch.zeros(batch, in_dim, **opts)
        self.h = torch.zeros(batch, U, **opts)
        self.zx, self.zh = torch.empty(batch, 3 * U, **opts), torch.empty(batch, 3 * U, **opts)

    def set_states(self, states: Sequence[torch.Tensor]) -> None:
        self.h.copy_(states[0])

    def states(self) -> list[torch.Tensor]:
        return [self.h.clone()]

    def input(self) -> torch.Tensor:
        return self.x

    def _gate_(self, t: torch.Tensor) -> torch.Tensor:
        if self.gate == "hard_sigmoid_keras2":
            return t.mul_(0.2).add_(0.5).clamp_(0.0, 1.0)
        return t.sigmoid_()

    def __call__(self) -> torch.Tensor:
        U = self.U
        zx, zh = self.lin_x(self.x, self.zx), self.lin_h(self.h, self.zh)
        zr = self._gate_(zx[:, : 2 * U].add_(zh[:, : 2 * U]))  # update, reset
        cand = zx[:, 2 * U:].addcmul_(zr[:, U:], zh[:, 2 * U:]).tanh_()
        # h = z * h + (1 - z) * cand  ==  cand + z * (h - cand)
        self.h.sub_(cand).mul_(zr[:, :U]).add_(cand)
        return self.h


class FrameStepper:
    """Advance B sequences of a ``MotionModel`` one frame per call, on raw torch weights.

    Args:
        model: a ``motionzoo.models.MotionModel`` whose recurrent layers are MotionLSTM /
            MotionGRU (tanh, sigmoid or hard-sigmoid gates) and whose head is linear Dense layers.
        batch_size: the number of sequences B (buffers and packed weights are made for it).
        cuda_graph: on CUDA, capture one frame in a CUDA graph and replay it. Off by default
            until it has been measured on a GPU (no GPU was available where it was written).
        sampler: for a stochastic head (:mod:`motionzoo.models.heads`), a ``FrameSampler``:
            each frame is drawn from the head's distribution; None: its mean / mode frame.

    Use :meth:`from_model`, which returns None for models this cannot run exactly.
    The weights are read when the stepper is made: make a new one after training further.
    """

    def __init__(self, model: Any, batch_size: int, *, cuda_graph: bool = False, sampler: Any = None):
        layers = list(model.recurrent_layers)
        first = layers[0].cell.kernel
        device = first.value.device
        dtype = getattr(torch, keras.backend.standardize_dtype(layers[0].compute_dtype))
        self.batch, self.dtype, self.device = int(batch_size), dtype, device
        self.input_dim = int(model.input_dim)
        # a conditioned model's label embeddings sit beside the frame in the first layer's input
        self.condition_dim = int(model.recurrent_input_dim) - self.input_dim
        self.layers, in_dim = [], self.input_dim + self.condition_dim
        for layer in layers:
            kind = _LSTMStep if isinstance(layer, MotionLSTM) else _GRUStep
            self.layers.append(kind(layer, in_dim, self.batch, dtype, device))
            in_dim = layer.cell.units
        # the head's products on the machine's GEMM path for their shape, as the layers'
        self.head = [_PackedLinear(_value(d.kernel).to(dtype).to(device),
                                   _value(d.bias).to(dtype).to(device) if getattr(d, "use_bias", True)
                                   else None, self.batch)
                     for d in model.head_layers]
        # a stochastic head's linear layer gives its packed parameters; the frame comes after
        self.dist = model.output_distribution
        self.sampler = sampler
        self.residual = bool(model.residual)
        self._graph = None
        self._use_graph = bool(cuda_graph) and device.type == "cuda"
        self._native = False   # the fused frame (made at the first frame), None where it cannot run

    @classmethod
    def from_model(cls, model: Any, batch_size: int, **kwargs) -> "FrameStepper | None":
        """A stepper for ``model``, or None when the model is not one this runs exactly."""
        if not isinstance(model, MotionModel) or type(model).step is not MotionModel.step:
            return None
        if type(model)._head is not MotionModel._head or not model.recurrent_layers:
            return None
        for layer in model.recurrent_layers:
            if type(layer) not in (MotionLSTM, MotionGRU) or not layer.built:
                return None
            cell = layer.cell
            if _gate_name(cell.recurrent_activation) is None or cell.activation not in _TANHS:
                return None
            if isinstance(layer, MotionGRU) and not getattr(cell, "reset_after", True):
                return None
        for i, dense in enumerate(model.head_layers):
            if isinstance(dense, DistributionHead) and i == len(model.head_layers) - 1 and dense.built:
                continue
            if type(dense) is not keras.layers.Dense or dense.activation not in _LINEAR or not dense.built:
                return None
        return cls(model, batch_size, **kwargs)

    @torch.no_grad()
    def set_states(self, states: Sequence[Any]) -> None:
        """Load the flat state list of ``MotionModel.get_initial_state`` / ``step``."""
        expected = sum(layer.n_states for layer in self.layers)
        if len(states) != expected:
            raise ValueError(f"FrameStepper.set_states: expected {expected} state tensors, got {len(states)}")
        start = 0
        for layer in self.layers:
            mine = states[start:start + layer.n_states]
            layer.set_states([torch.as_tensor(s).to(self.dtype) for s in mine])
            start += layer.n_states

    def states(self) -> list[torch.Tensor]:
        """The current states as ``MotionModel.step`` lays them out (copies)."""
        return [s for layer in self.layers for s in layer.states()]

    def _native_frame(self):
        """The fused extension's frame over the LSTM layers (one C++ call, the same ops as
        their Python steps, so the same bits), or None (GRU layers, not float32 CPU, no build)."""
        if not all(isinstance(layer, _LSTMStep) for layer in self.layers):
            return None
        ops = _fused.usable(*(layer.xh for layer in self.layers))
        specs = [layer.linear.native() for layer in self.layers]
        if ops is None or None in specs or len({layer.gate for layer in self.layers}) != 1:
            return None
        gate = self.layers[0].gate
        code = _fused.GATE_CODES["clamp" if gate == "hard_sigmoid_keras2" else "sigmoid"]
        kinds, ws, wts, biases = (list(col) for col in zip(*specs))
        buffers = [[getattr(layer, name) for layer in self.layers] for name in ("xh", "z", "c", "tc")]
        return lambda: ops.stepper_frame(*buffers, kinds, ws, wts, biases, self.batch, code)

    def _frame(self) -> torch.Tensor:
        frame = self.layers[0].input()[:, :self.input_dim]
        if self._native is False:
            self._native = None if self._use_graph else self._native_frame()
        h = None
        if self._native is not None:
            h = self._native()
        for i, layer in enumerate(self.layers if self._native is None else ()):
            h = layer()
            if i + 1 < len(self.layers):
                self.layers[i + 1].input().copy_(h)
        for linear in self.head:
            h = linear(h)
        if self.dist is not None:
            return self.dist.shift(h, frame) if self.residual else h
        if self.residual:
            h = frame + h if self.head else frame.clone()
        return h

    def _output(self, out: torch.Tensor) -> torch.Tensor:
        if self.dist is None:
            return out
        return self.sampler(out) if self.sampler is not None else self.dist.frame(out)

    @torch.no_grad()
    def __call__(self, frame: Any, condition: Any = None) -> torch.Tensor:
        """The next frame (B, D) after ``frame`` (B, D); advances the states. A conditioned
        model's ``condition`` (B, E) (``MotionModel.label_condition``) goes beside the frame."""
        frame = torch.as_tensor(frame)
        if tuple(frame.shape) != (self.batch, self.input_dim):
            raise ValueError(f"FrameStepper: expected a frame of shape ({self.batch}, {self.input_dim}), "
                             f"got {tuple(frame.shape)}")
        if (condition is None) != (self.condition_dim == 0):
            raise ValueError("FrameStepper: " + ("the model is conditioned on labels: pass condition="
                                                 if condition is None else
                                                 "the model is not conditioned on labels; found condition="))
        target = self.layers[0].input()
        target[:, :self.input_dim].copy_(frame)
        if condition is not None:
            target[:, self.input_dim:].copy_(torch.as_tensor(condition))
        if not self._use_graph:
            return self._output(self._frame())
        if self._graph is None:
            self._capture()
        self._graph.replay()
        return self._output(self._graph_out.clone())

    def _capture(self) -> None:  # pragma: no cover - needs CUDA
        # Warm up on a side stream (as torch.cuda.graphs asks), then capture one frame; the
        # states live in the static buffers, so warm-up frames must not advance them.
        saved = self.states(), self.layers[0].input().clone()
        stream = torch.cuda.Stream()
        stream.wait_stream(torch.cuda.current_stream())
        with torch.cuda.stream(stream):
            for _ in range(2):
                self._frame()
                self.set_states(saved[0])
        torch.cuda.current_stream().wait_stream(stream)
        self._graph = torch.cuda.CUDAGraph()
        with torch.cuda.graph(self._graph):
            self._graph_out = self._frame()
        self.set_states(saved[0])
        self.layers[0].input().copy_(saved[1])
