"""The fused LSTM step of feedback unrolls (auto-conditioning, scheduled sampling).

Training schemes that feed predictions back step the layers one frame at a time. Through plain
autograd each step's two ``addmm`` records two weight-gradient products per frame,
``x_t^T dz_t`` and ``h_t^T dz_t``, GEMMs whose reduction is only the batch (64): on CPU they
run far below the machine's GEMM rate and were most of an auto-conditioned step's time.

:class:`FeedbackLSTM` is one layer's unroll: every :meth:`FeedbackLSTM.step` is one autograd
node (:class:`_LSTMStep`, a hand-written forward and backward of the same float ops as
``MotionLSTM.step``, ``[x_t, h_t] @ [W; U]`` as one GEMM) that returns the gradients of its
inputs and of the states, and leaves ``([x_t, h_t], dz_t)`` in the unroll's store. The weight
gradients are then formed once, after the last step's backward, as ``[dW; dU] = [X, H]^T dZ``
and ``db = sum(dZ)`` over all steps (reduction ``T * B``) by :class:`_WeightGrads`, which
autograd runs after every step because each step consumes its token.

:class:`FeedbackStack` steps all layers of a model in one autograd node per frame (the same
float ops in the same order as a node per layer, so the same results bit for bit): a node costs
its dispatch in forward and backward, about 6% of an auto-conditioned ``lstm3_long_small`` step
with a node per layer and frame. :meth:`FeedbackStack.sequence` (the whole unroll in one node)
runs its frame loop in the fused extension where it can (:class:`_NativeFrames`: float32 CPU,
each GEMM on its ``StepGemm`` path; the same ops, so the same bits), without Python between the
frames: 1.04x an auto-conditioned step.

Inside an unroll the gate columns are ordered (i, f, o, c) rather than Keras's (i, f, c, o), so
the three gates are one activation call and the candidate one tanh; the weight gradients are
put back in Keras's order. Supported: the cell activation tanh, gates ``sigmoid`` /
``hard_sigmoid_keras2``, float tensors on any device. A store serves one backward (like the sequence kernels).

Example:
    >>> import torch
    >>> W = torch.randn(3, 16, requires_grad=True); U = torch.randn(4, 16, requires_grad=True)
    >>> b = torch.zeros(16, requires_grad=True)
    >>> unroll = FeedbackLSTM(W, U, b, "sigmoid", steps=5, batch=2)
    >>> h = c = torch.zeros(2, 4)
    >>> for t in range(5):
    ...     h, c = unroll.step(torch.randn(2, 3), h, c)
    >>> h.sum().backward(); W.grad.shape
    torch.Size([3, 16])
"""
from __future__ import annotations

import torch
from torch.autograd.function import once_differentiable

from motionzoo.models.layers import _fused, _gemm
from motionzoo.models.layers._rnn_kernels import GATES, _consumed_error, _gate_, _gate_grad


def _swap_last_gates(m: torch.Tensor) -> torch.Tensor:
    """Gate columns (i, f, c, o) -> (i, f, o, c) along the last axis, and back (an involution;
    block copies: advanced indexing costs several times more)."""
    q = m.shape[-1] // 4
    return torch.cat([m[..., :2 * q], m[..., 3 * q:], m[..., 2 * q:3 * q]], dim=-1)


class _Store:
    """What the steps of one unroll leave for the weight gradients: ``[x_t, h_t]`` and
    ``dz_t`` in preallocated (T, B, .) buffers, written in place (no per-step copies to join)."""

    def __init__(self) -> None:
        self.xh: torch.Tensor | None = None
        self.dz: torch.Tensor | None = None
        self.steps = 0
        self.consumed = False
        self.ran: list[bool] = []   # whose backward wrote its dz_t

    def allocate(self, steps: int, batch: int, width: int, units: int, like: torch.Tensor) -> None:
        self.xh = like.new_empty(steps, batch, width)
        self.dz = like.new_empty(steps, batch, 4 * units)
        self.ran = [False] * steps

    def finished_dz(self) -> torch.Tensor:
        """The steps' dz, zero for a step whose backward never ran (it adds nothing)."""
        for t in range(self.steps):
            if not self.ran[t]:
                self.dz[t].zero_()
        return self.dz[:self.steps]


class _WeightGrads(torch.autograd.Function):
    """Token source of an unroll: its backward forms the weight gradients of every step."""

    @staticmethod
    def forward(ctx, kernel, recurrent_kernel, bias, store):
        ctx.store, ctx.has_bias, ctx.F = store, bias is not None, kernel.shape[0]
        return kernel.new_zeros(())

    @staticmethod
    @once_differentiable
    def backward(ctx, _token):
        s = ctx.store
        if s.consumed:
            raise _consumed_error()
        s.consumed = True
        needs = ctx.needs_input_grad
        if not s.steps:
            return None, None, None, None
        T, B, W = s.xh[:s.steps].shape
        dZ = s.finished_dz().reshape(T * B, -1)
        d_kernel = d_rec = d_bias = None
        want_bias = ctx.has_bias and needs[2]
        if needs[0] or needs[1]:
            # (F + U, 4U): [dW; dU] (and the bias's sums in the same product where it can), its
            # columns back in Keras's gate order
            d_w, d_bias = _gemm.weight_gradient(s.xh[:s.steps].reshape(T * B, W), dZ, want_bias)
            d_w = _swap_last_gates(d_w)
            d_kernel = d_w[:ctx.F] if needs[0] else None
            d_rec = d_w[ctx.F:] if needs[1] else None
        if want_bias:
            d_bias = _swap_last_gates(dZ.sum(0) if d_bias is None else d_bias)
        s.xh = s.dz = None
        return d_kernel, d_rec, d_bias, None


def _step_forward(unroll, x, h, c):
    """One layer's step, gate columns (i, f, o, c): ``[x, h] @ [W; U] + b`` as one GEMM.
    Returns ``h_new, c_new, (c, g, tanh(c_new)), t``; ``[x, h]`` goes to the unroll's store."""
    U, s = unroll.units, unroll.store
    t = s.steps
    if s.xh is None or t >= s.xh.shape[0]:
        raise RuntimeError(f"FeedbackLSTM: step {t + 1} of an unroll of {unroll.steps} steps")
    s.steps += 1
    F = x.shape[1]
    xh = s.xh[t]
    xh[:, :F].copy_(x)
    xh[:, F:].copy_(h)
    g = unroll.forward_gemm(xh)
    ops = _fused.usable(g, c)
    if ops is not None:   # the pointwise work in one pass (same formulas; float32 rounding apart)
        c = c.contiguous()
        h_new, c_new, tc = torch.empty_like(c), torch.empty_like(c), torch.empty_like(c)
        ops.cell_forward(g, c, unroll.bias, h_new, c_new, tc, 2 * U, 3 * U, _fused.GATE_CODES[unroll.gate])
    else:
        if unroll.bias is not None:
            g.add_(unroll.bias)
        _gate_(g[:, :3 * U], unroll.gate)                 # i, f, o
        g[:, 3 * U:].tanh_()                              # the candidate
        c_new = torch.mul(g[:, U:2 * U], c).addcmul_(g[:, :U], g[:, 3 * U:])
        tc = torch.tanh(c_new)
        h_new = g[:, 2 * U:3 * U] * tc
    # xh stays in the store (read back by index: its buffer is written by later steps)
    return h_new, c_new, (c, g, tc), t


def _step_backward(unroll, t, saved, dh, dc, need_x, need_h, need_c):
    """The gradients ``(d_x, d_h, d_c)`` of step ``t`` (None where not needed) from the incoming
    ``dh``, ``dc`` (either may be None: zero); writes the step's ``dz`` into the store."""
    c, g, tc = saved
    if unroll.store.consumed:
        raise _consumed_error()
    gate, U = unroll.gate, unroll.units
    dz = unroll.store.dz[t]                                    # written in place
    unroll.store.ran[t] = True
    ops = _fused.usable(g, *(d for d in (dh, dc) if d is not None))
    if ops is not None:   # dz and the previous cell's gradient in one pass
        d_c = torch.empty_like(c)
        ops.feedback_backward(g, c, tc, None if dh is None else dh.contiguous(),
                              None if dc is None else dc.contiguous(), dz, d_c, _fused.GATE_CODES[gate])
    else:
        i, f, o, cc = g[:, :U], g[:, U:2 * U], g[:, 2 * U:3 * U], g[:, 3 * U:]
        dh = torch.zeros_like(tc) if dh is None else dh
        od = torch.addcmul(o, o, tc * tc, value=-1.0)                # o (1 - tanh(c)^2)
        dct = dh * od if dc is None else torch.addcmul(dc, dh, od)
        torch.mul(dct, cc, out=dz[:, :U])
        torch.mul(dct, c, out=dz[:, U:2 * U])
        torch.mul(dh, tc, out=dz[:, 2 * U:3 * U])
        torch.mul(dct, i, out=dz[:, 3 * U:])
        if gate == "sigmoid":   # a (1 - a) on the gates, 1 - tanh^2 on the candidate: 4 passes
            d = torch.addcmul(g, g, g, value=-1.0)
            d[:, 3 * U:].add_(1.0).sub_(cc)
        else:
            d = torch.empty_like(g)
            d[:, :3 * U] = _gate_grad(g[:, :3 * U], gate)
            torch.addcmul(torch.ones_like(cc), cc, cc, value=-1.0, out=d[:, 3 * U:])
        dz.mul_(d)
        d_c = dct * f if need_c else None
    d_x = d_h = None
    if need_x or need_h:
        d_xh = unroll.backward_gemm(dz)                 # (B, F + U): [dx, dh]
        F = d_xh.shape[1] - U
        d_x = d_xh[:, :F] if need_x else None
        d_h = d_xh[:, F:] if need_h else None
    return d_x, d_h, d_c if need_c else None


class _NativeFrames:
    """The fused extension's frame loop for :meth:`FeedbackStack.sequence`: every frame (its
    input, every layer, the head) from C++, forward and backward, each layer's GEMMs on its
    ``StepGemm`` path (the same ops as :func:`_step_forward` / :func:`_step_backward` and the
    Python frame loop, so the same results, without Python between the frames). :meth:`of`
    gives None where it cannot run (not float32 CPU, no extension, a path without ``native``,
    layers of different gates)."""

    def __init__(self, ops, layers, forward, batch, code):
        self.ops, self.layers, self.batch, self.code = ops, layers, batch, code
        self.fwd = [list(col) for col in zip(*forward)]    # kinds, ws, wts
        self.bwd = None   # made by ready_backward (the backward GEMMs' weights prepared then)
        self.biases = [u.bias for u in layers]

    @classmethod
    def of(cls, layers) -> "_NativeFrames | None":
        ops = _fused.usable(layers[0].weights)
        if ops is None or len({u.gate for u in layers}) != 1 or not all(
                u.weights.dtype == torch.float32 for u in layers):
            return None
        batch = layers[0]._forward.batch
        natives = [u._forward.native() for u in layers]
        if any(n is None or n[3] != batch for n in natives):
            return None
        return cls(ops, layers, [n[:3] for n in natives], batch, _fused.GATE_CODES[layers[0].gate])

    def ready_backward(self) -> bool:
        """Prepare the layers' backward GEMMs; False where one has no native path (the Python
        steps then run the backward: what forward kept is the same)."""
        natives = []
        for u in self.layers:
            if u._backward is None:
                u._backward = _gemm.StepGemm(u.weights.t(), self.batch)
            natives.append(u._backward.native())
        if any(n is None or n[3] != self.batch for n in natives):
            return False
        self.bwd = [list(col) for col in zip(*(n[:3] for n in natives))]
        return True

    def sequence_forward(self, frames, real, condition, states, kernel, bias, residual, params, top) -> list:
        """:meth:`FeedbackStack.sequence`'s frame loop (every frame's input, layers and head) in
        one call; fills ``params`` and ``top`` and returns what the Python loop keeps per frame
        and layer (``((c, g, tc), step)``)."""
        T, L = frames.shape[1], len(self.layers)
        t0s = []
        for u in self.layers:
            s = u.store
            if s.xh is None or s.steps + T > s.xh.shape[0]:
                raise RuntimeError(f"FeedbackLSTM: step {s.steps + T} of an unroll of {u.steps} steps")
            t0s.append(s.steps)
        kinds, masks = _real_codes(real)
        flat = self.ops.feedback_sequence_forward(
            frames, kinds, masks, condition, list(states), [u.store.xh for u in self.layers], t0s, *self.fwd,
            self.biases, self.batch, self.code, kernel, bias, residual, params, top)
        for u in self.layers:
            u.store.steps += T
        self.t0s = t0s
        return [[(tuple(flat[3 * (t * L + k):3 * (t * L + k) + 3]), t0s[k] + t) for k in range(L)]
                for t in range(T)]

    def sequence_backward(self, d_frames_out, d_params_out, total, kernel_t, real, d_frames, d_condition,
                          residual, kept, D) -> None:
        """The backward's frame loop in one call: fills ``total`` (each frame's head gradient),
        ``d_frames``, ``d_condition`` and the layers' dz stores (:meth:`ready_backward` first)."""
        for u in self.layers:
            if u.store.consumed:
                raise _consumed_error()
        kinds, masks = _real_codes(real)
        flat = [tensor for frame in kept for saved, _ in frame for tensor in saved]
        self.ops.feedback_sequence_backward(
            d_frames_out, d_params_out, total, kernel_t, kinds, masks, d_frames, d_condition, residual, flat,
            [u.store.dz for u in self.layers], self.t0s, *self.bwd, self.batch, self.code, D)
        for u, t0 in zip(self.layers, self.t0s):
            u.store.ran[t0:t0 + len(kept)] = [True] * len(kept)


def _real_codes(real) -> tuple[list[int], list]:
    """``real`` as the fused extension takes it: per frame 0 (the real frame), 1 (the prediction)
    or 2 (per sequence, with its (B, 1) mask)."""
    kinds = [0 if r is True else 1 if r is False else 2 for r in real]
    return kinds, [r if k == 2 else None for r, k in zip(real, kinds)]


class _LSTMStep(torch.autograd.Function):
    """One layer's step as one autograd node; the weight gradients go to the unroll's store."""

    @staticmethod
    def forward(ctx, x, h, c, token, unroll):
        h_new, c_new, saved, t = _step_forward(unroll, x, h, c)
        ctx.unroll, ctx.t = unroll, t
        ctx.set_materialize_grads(False)
        ctx.save_for_backward(*saved)
        return h_new, c_new

    @staticmethod
    @once_differentiable
    def backward(ctx, dh, dc):
        needs = ctx.needs_input_grad
        d_x, d_h, d_c = _step_backward(ctx.unroll, ctx.t, ctx.saved_tensors, dh, dc, *needs[:3])
        d_token = ctx.saved_tensors[1].new_zeros(()) if needs[3] else None   # lets the token's backward run
        return d_x, d_h, d_c, d_token, None


class _StackStep(torch.autograd.Function):
    """One frame through every layer of a :class:`FeedbackStack` as one autograd node.

    Inputs ``(stack, x, h_0, c_0, ..., h_{L-1}, c_{L-1}, token_0, ..., token_{L-1})``; outputs
    the new states in the same order (the top layer's ``h`` is the frame's output)."""

    @staticmethod
    def forward(ctx, stack, x, *states_and_tokens):
        layers = stack.layers
        saved, steps, out, h = [], [], [], x
        for k, unroll in enumerate(layers):
            h, c, kept, t = _step_forward(unroll, h, states_and_tokens[2 * k], states_and_tokens[2 * k + 1])
            saved += kept
            steps.append(t)
            out += [h, c]
        ctx.stack, ctx.steps = stack, steps
        ctx.set_materialize_grads(False)
        ctx.save_for_backward(*saved)
        return tuple(out)

    @staticmethod
    @once_differentiable
    def backward(ctx, *grads):
        layers = ctx.stack.layers
        saved, needs, L = ctx.saved_tensors, ctx.needs_input_grad, len(ctx.stack.layers)
        d_states: list = [None] * (2 * L)
        d_below = None   # the gradient of the layer below's h from this frame's layer above
        for k in range(L - 1, -1, -1):
            dh, dc = grads[2 * k], grads[2 * k + 1]
            if d_below is not None:
                dh = d_below if dh is None else dh + d_below
            need_x = needs[1] if k == 0 else True
            d_below, d_states[2 * k], d_states[2 * k + 1] = _step_backward(
                layers[k], ctx.steps[k], saved[3 * k:3 * k + 3], dh, dc,
                need_x, needs[2 + 2 * k], needs[3 + 2 * k])
        tokens = [saved[0].new_zeros(()) if n else None for n in needs[2 + 2 * L:]]
        return (None, d_below, *d_states, *tokens)


class FeedbackLSTM:
    """One LSTM layer's frame-by-frame unroll with fused steps and deferred weight gradients.

    Args:
        kernel: (F, 4U) input weights (Keras layout, gate order i, f, c, o).
        recurrent_kernel: (U, 4U).
        bias: (4U,) or None.
        gate: ``"sigmoid"`` or ``"hard_sigmoid_keras2"``; the cell activation is tanh.
        steps: the frames of the unroll (at most this many :meth:`step` calls).
        batch: the sequences per frame.

    The per-frame products run on the machine's GEMM path for their shape
    (:class:`._gemm.StepGemm`, weights prepared once per unroll).

    Example: see the module docstring.
    """

    def __init__(self, kernel: torch.Tensor, recurrent_kernel: torch.Tensor,
                 bias: torch.Tensor | None, gate: str, steps: int, batch: int) -> None:
        if gate not in GATES:
            raise ValueError(f"FeedbackLSTM: gate must be one of {GATES}; found {gate!r}")
        self.gate, self.units, self.steps = gate, int(recurrent_kernel.shape[0]), int(steps)
        self.store = _Store()
        self.token = _WeightGrads.apply(kernel, recurrent_kernel, bias, self.store)
        # the steps see the weights without their autograd history: their gradients come
        # from the token's backward, once
        with torch.no_grad():
            self.weights = _swap_last_gates(torch.cat([kernel.detach(), recurrent_kernel.detach()], dim=0))
        self.store.allocate(self.steps, int(batch), self.weights.shape[0], self.units, self.weights)
        self.bias = None if bias is None else _swap_last_gates(bias.detach())
        self._forward = _gemm.StepGemm(self.weights, int(batch))
        self._backward = None

    def forward_gemm(self, xh: torch.Tensor) -> torch.Tensor:
        return self._forward(xh)

    def backward_gemm(self, dz: torch.Tensor) -> torch.Tensor:
        if self._backward is None:
            self._backward = _gemm.StepGemm(self.weights.t(), dz.shape[0])
        return self._backward(dz)

    def step(self, x: torch.Tensor, h: torch.Tensor, c: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(h_t, c_t)`` of one frame ``x`` (B, F) from the states ``h``, ``c`` (B, U)."""
        return _LSTMStep.apply(x, h, c, self.token, self)


class FeedbackStack:
    """Stacked :class:`FeedbackLSTM` layers stepped together: one autograd node per frame.

    A node per layer and frame costs its own dispatch in forward and backward; one node for the
    whole stack keeps the same float ops (the same products, in the same order) and the same
    stores, so the results are those of the per-layer steps, and an auto-conditioned
    ``lstm3_long_small`` step is 1.06x faster (``benchmarks/training_schemes.py``).

    Args:
        layers: the layers' unrolls, bottom first (each feeds the next).

    Example:
        >>> import torch
        >>> def layer(F, U):
        ...     return FeedbackLSTM(torch.randn(F, 4 * U, requires_grad=True),
        ...                         torch.randn(U, 4 * U, requires_grad=True), None, "sigmoid", 3, 2)
        >>> stack = FeedbackStack([layer(3, 4), layer(4, 4)])
        >>> states = [torch.zeros(2, 4)] * 4
        >>> for t in range(3):
        ...     h, states = stack.step(torch.randn(2, 3), states)
        >>> h.sum().backward(); stack.layers[0].token.grad_fn is not None
        True
    """

    def __init__(self, layers: list[FeedbackLSTM]) -> None:
        if not layers:
            raise ValueError("FeedbackStack: no layers")
        self.layers = list(layers)
        self.weights = self.layers[0].weights   # dtype of the steps (the caller casts frames to it)

    def step(self, x: torch.Tensor, states: list[torch.Tensor]) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """``(h, new_states)`` of one frame ``x`` (B, F): ``states`` are ``[h_0, c_0, h_1, ...]``,
        bottom first, and ``h`` is the top layer's output."""
        if len(states) != 2 * len(self.layers):
            raise ValueError(f"FeedbackStack: {2 * len(self.layers)} states expected (h, c per layer); "
                             f"found {len(states)}")
        new = list(_StackStep.apply(self, x, *states, *(layer.token for layer in self.layers)))
        return new[-2], new


    def sequence(self, frames: torch.Tensor, real: list, kernel: torch.Tensor, bias: torch.Tensor | None,
                 residual: bool, states: list[torch.Tensor], condition: torch.Tensor | None = None):
        """The whole unroll with a linear head as one autograd node.

        Args:
            frames: (B, T, D) the real input frames.
            real: per frame, True (the real frame is the input), False (the previous prediction
                is) or a (B, 1) bool tensor (per sequence: scheduled sampling); frame 0 is real.
            kernel, bias: the head's (U, P) and (P,) (bias may be None):
                ``y = h @ kernel + bias``; its first D values are the predicted frame (P = D
                for a deterministic head, 2D for a Gaussian one: mean, then log-variance).
            residual: the head predicts the change: the frame is ``x + y[:, :D]``.
            states: the initial ``[h_0, c_0, ...]`` (constants: no gradient flows into them).
            condition: label embeddings (B, E) or per frame (B, T, E), fed beside each frame.

        Returns:
            The predicted frames (B, T, D); for P > D also the head's outputs (B, T, P) (with
            the residual in their first D values), as ``(frames, params)``.

        Frame by frame the same float ops as :meth:`step` and the head's ``matmul`` / ``+``; the
        backward walks the frames once in Python with no autograd node per frame, and forms the
        head's weight gradients in one product over all frames (so they differ from per-frame
        accumulation by float32 rounding; a (B, E) condition's gradient likewise).
        """
        if len(states) != 2 * len(self.layers):
            raise ValueError(f"FeedbackStack: {2 * len(self.layers)} states expected (h, c per layer); "
                             f"found {len(states)}")
        if frames.shape[1] != len(real):
            raise ValueError(f"FeedbackStack.sequence: {frames.shape[1]} frames but {len(real)} "
                             f"entries in real")
        out = _Sequence.apply(self, frames, tuple(real), kernel, bias, bool(residual), tuple(states),
                              condition, *(layer.token for layer in self.layers))
        return out


class _Sequence(torch.autograd.Function):
    """:meth:`FeedbackStack.sequence`: every frame of a feedback unroll, one autograd node."""

    @staticmethod
    def forward(ctx, stack, frames, real, kernel, bias, residual, states, condition, *tokens):
        B, T, D = frames.shape
        P = kernel.shape[1]
        layers = stack.layers
        states = list(states)
        params = frames.new_empty(B, T, P)
        top = frames.new_empty(T, B, layers[-1].units)   # the head's inputs, for its weight gradient
        kept, prev = [], None
        native = _NativeFrames.of(layers)
        if native is not None:   # the frame loop below in C++, the same ops
            kept = native.sequence_forward(frames, real, condition, states, kernel, bias, residual,
                                           params, top)
        for t in range(T if native is None else 0):
            x = frames[:, t]
            if t > 0 and real[t] is not True:
                x = prev if real[t] is False else torch.where(real[t], x, prev)
            h, frame_kept = x, []
            if condition is not None:
                h = torch.cat([x, condition if condition.dim() == 2 else condition[:, t]], dim=-1)
            for k, unroll in enumerate(layers):
                h, c, saved, step = _step_forward(unroll, h, states[2 * k], states[2 * k + 1])
                states[2 * k], states[2 * k + 1] = h, c
                frame_kept.append((saved, step))
            kept.append(frame_kept)
            top[t].copy_(h)
            y = torch.matmul(h, kernel)   # the head's ops, as the per-frame path runs them
            if bias is not None:
                y = y + bias
            if residual:
                if P == D:
                    y = x + y
                else:
                    y[:, :D] = y[:, :D] + x
            params[:, t].copy_(y)
            prev = params[:, t, :D]
        ctx.stack, ctx.real, ctx.kept, ctx.residual, ctx.top = stack, real, kept, residual, top
        ctx.native = native
        ctx.has_bias, ctx.D = bias is not None, D
        ctx.condition_shape = None if condition is None else tuple(condition.shape)
        ctx.set_materialize_grads(False)
        ctx.save_for_backward(kernel)
        if P == D:
            return params
        return params[..., :D].clone(), params

    @staticmethod
    @once_differentiable
    def backward(ctx, d_frames_out, d_params_out=None):
        (kernel,) = ctx.saved_tensors
        layers, real, kept, D = ctx.stack.layers, ctx.real, ctx.kept, ctx.D
        needs = ctx.needs_input_grad
        T, B, P = ctx.top.shape[0], ctx.top.shape[1], kernel.shape[1]
        L = len(layers)
        tokens = [kernel.new_zeros(()) if n else None for n in needs[8:]]
        if d_frames_out is None and d_params_out is None:
            return (None,) * 8 + tuple(tokens)
        like = d_frames_out if d_frames_out is not None else d_params_out
        total = like.new_empty(T, B, P)                          # each frame's whole head gradient
        d_frames = like.new_zeros(B, T, D) if needs[1] else None
        d_condition = None
        if ctx.condition_shape is not None and needs[7]:
            d_condition = like.new_zeros(ctx.condition_shape)
        kernel_t = kernel.t()
        if ctx.native is not None and not ctx.native.ready_backward():
            ctx.native = None
        d_states: list = [None] * (2 * L)
        carry = None   # the gradient of frame t's prediction from its use as frame t + 1's input
        if ctx.native is not None:   # the frame loop below in C++, the same ops
            ctx.native.sequence_backward(d_frames_out, d_params_out, total, kernel_t, real, d_frames,
                                         d_condition, ctx.residual, kept, D)
        for t in range(T - 1, -1, -1) if ctx.native is None else ():
            g = total[t]
            if d_params_out is not None:
                g.copy_(d_params_out[:, t])
                if d_frames_out is not None:
                    g[:, :D].add_(d_frames_out[:, t])
            elif P == D:
                g.copy_(d_frames_out[:, t])
            else:
                g.zero_()
                g[:, :D].copy_(d_frames_out[:, t])
            if carry is not None:
                g[:, :D].add_(carry)
            d_below = torch.mm(g, kernel_t)                     # into the top layer's h
            fed = t > 0 and real[t] is not True
            need_input = fed or d_frames is not None or d_condition is not None
            for k in range(L - 1, -1, -1):
                dh, dc = d_states[2 * k], d_states[2 * k + 1]
                dh = d_below if dh is None else dh + d_below
                saved, step = kept[t][k]
                first = t == 0   # the initial states are constants
                d_below, d_states[2 * k], d_states[2 * k + 1] = _step_backward(
                    layers[k], step, saved, dh, dc, k > 0 or need_input, not first, not first)
            d_x = None if d_below is None else d_below[:, :D]
            if d_condition is not None:
                if d_condition.dim() == 2:
                    d_condition.add_(d_below[:, D:])
                else:
                    d_condition[:, t] = d_below[:, D:]
            if ctx.residual:
                d_x = g[:, :D] if d_x is None else d_x + g[:, :D]
            if not fed:
                carry = None
                if d_frames is not None:
                    d_frames[:, t] = d_x
            elif real[t] is False:
                carry = d_x
            else:   # per sequence: the real frame's rows to the frames, the others to prediction t - 1
                carry = torch.where(real[t], torch.zeros_like(d_x), d_x)
                if d_frames is not None:
                    d_frames[:, t] = torch.where(real[t], d_x, torch.zeros_like(d_x))
        d_kernel = d_bias = None
        want_bias = ctx.has_bias and needs[4]
        if needs[3]:
            d_kernel, d_bias = _gemm.weight_gradient(ctx.top.reshape(T * B, -1), total.reshape(T * B, P),
                                                     want_bias)
        if want_bias and d_bias is None:
            d_bias = total.sum((0, 1))
        ctx.kept = ctx.top = ctx.native = None
        return (None, d_frames, None, d_kernel, d_bias, None, None, d_condition, *tokens)
