"""Hand-written LSTM / GRU sequence kernels for CPU training (torch autograd Functions).

Why these exist: Keras' torch backend runs a non-cuDNN LSTM as a Python loop that indexes
``x_proj[t]``; autograd then materialises a full-size zero tensor per read and the
backward pass grows with T^2. oneDNN / cuDNN fused kernels only know sigmoid gates, and
the paper's models use Keras 2's hard sigmoid. These Functions compute exactly what
``keras.layers.LSTM`` / ``keras.layers.GRU(reset_after=True)`` compute, with

- the input projection ``x @ W + b`` as one (T*B, F) x (F, nU) matmul;
- a forward loop of one GEMM per step (on the path this machine runs fastest, see ``_gemm``)
  plus in-place elementwise gate math (for hard sigmoid, ``0.2 z + 0.5`` is folded into the
  weights so a gate is one ``clamp_``); with the fused op both loops run in C++;
- a manual backward that walks the steps once (one fused pass over the step's saved gates and
  one matmul a step; without the fused op, every gradient factor that does not depend on the
  incoming gradient is formed for all steps at once first) to get the pre-activation gradients
  ``dZ`` (T, B, nU), then forms ``dW = X^T dZ``, ``dU = H_prev^T dZ`` and ``dX = dZ W^T``
  as single large matmuls over all time steps;
- ``dZ`` written in place over the saved gate activations, so backward allocates no
  (T, B, nU) buffer of its own (a second backward through the same graph raises).

Tensors are time-major (T, B, F). The code is device-agnostic torch and runs on CUDA
tensors too (there cuDNN is faster for sigmoid gates; hard-sigmoid gates can never use it).

Supported gates: ``"hard_sigmoid_keras2"`` (clip(0.2 x + 0.5, 0, 1); derivative 0.2 inside
(-2.5, 2.5), 0 outside) and ``"sigmoid"``; the cell activation is tanh.

Example:
    >>> import torch
    >>> x = torch.randn(5, 2, 3)                       # (T, B, F)
    >>> W, U, b = torch.randn(3, 16), torch.randn(4, 16), torch.zeros(16)
    >>> h0 = c0 = torch.zeros(2, 4)
    >>> H, h, c = lstm_sequence(x, h0, c0, W, U, b, "hard_sigmoid_keras2")
    >>> H.shape, h.shape
    (torch.Size([5, 2, 4]), torch.Size([2, 4]))
"""
from __future__ import annotations

import torch
from torch.autograd.function import once_differentiable

from motionzoo.models.layers import _fused, _gemm

GATES = ("hard_sigmoid_keras2", "sigmoid")


def _has_mkl_packed_gemm() -> bool:
    return _gemm.available()["packed"]


_MKL_PACKED = _has_mkl_packed_gemm()

#: ``x @ w`` for many small ``x`` of one batch size against a fixed ``w`` (K, N): each step's
#: recurrent product, on the GEMM path this machine runs fastest for the shape (MKL packed
#: GEMM, oneDNN, mm, ...; timed once and cached, see :mod:`._gemm`).
StepMatmul = _gemm.StepGemm


def _gate_(z: torch.Tensor, gate: str) -> torch.Tensor:
    """Apply the gate activation in place (same float ops as Keras' definitions)."""
    if gate == "hard_sigmoid_keras2":
        return z.mul_(0.2).add_(0.5).clamp_(0.0, 1.0)
    return z.sigmoid_()


def _gate_grad(a: torch.Tensor, gate: str) -> torch.Tensor:
    """Derivative of the gate from its output ``a``."""
    if gate == "hard_sigmoid_keras2":
        # 0.2 strictly inside the linear part, 0 where clipped: a - a^2 > 0 exactly when 0 < a < 1
        # (three passes, no boolean temporaries).
        return torch.addcmul(a, a, a, value=-1.0).gt_(0.0).mul_(0.2)
    return a * (1.0 - a)


def _consumed_error() -> RuntimeError:
    return RuntimeError(
        "motionzoo recurrent kernel: backward was already run through this graph; its saved "
        "gate buffer is reused for the gradients, so retain_graph / a second backward is not "
        "supported. Use fast_path='keras' on the layer if you need it."
    )


def _hard_sigmoid_affine(kernel, recurrent_kernel, bias, U: int):
    """Fold hard sigmoid's ``0.2 z + 0.5`` into the weights of the i, f, o gates.

    The forward pass then needs one ``clamp_`` per gate slice instead of three ops per step.
    """
    scale = torch.full((4 * U,), 0.2, dtype=kernel.dtype, device=kernel.device)
    scale[2 * U : 3 * U] = 1.0  # the cell candidate keeps tanh
    shift = torch.full((4 * U,), 0.5, dtype=kernel.dtype, device=kernel.device)
    shift[2 * U : 3 * U] = 0.0
    b = shift if bias is None else torch.addcmul(shift, bias, scale)
    return kernel * scale, recurrent_kernel * scale, b


class LSTMSequence(torch.autograd.Function):
    """Whole-sequence LSTM, Keras gate order (i, f, c, o); see the module docstring."""

    @staticmethod
    def forward(ctx, x, h0, c0, kernel, recurrent_kernel, bias, gate):
        T, B, F = x.shape
        U = recurrent_kernel.shape[0]
        opts = dict(dtype=x.dtype, device=x.device)
        hard = gate == "hard_sigmoid_keras2"
        k, rk, b = (_hard_sigmoid_affine(kernel, recurrent_kernel, bias, U) if hard
                    else (kernel, recurrent_kernel, bias))
        # pre-activations, then activated gates
        G = _gemm.matmul(x.reshape(T * B, F), k, b).view(T, B, 4 * U)
        C = torch.empty(T, B, U, **opts)
        TC = torch.empty(T, B, U, **opts)  # tanh(c), kept: backward would otherwise redo it
        H = torch.empty(T, B, U, **opts)
        h, c = h0, c0
        step_mm = StepMatmul(rk, B, op="add")
        ops = _fused.usable(G, c0)
        if ops is not None:   # each step's pointwise work in one pass (float32 rounding apart)
            c = c0.contiguous()
            code = _fused.GATE_CODES["clamp" if hard else "sigmoid"]   # hard: 0.2 z + 0.5 is folded in
        in_place = step_mm.adds_in_place
        native = None if ops is None else step_mm.native()
        if native is not None:   # the same loop in C++: no Python between the steps
            ops.sequence_forward(G, h0, c, H, C, TC, *native, code)
        for t in range(T if native is None else 0):
            g = G[t]
            if ops is not None:   # a product that is not added in place is added in the fused op's pass
                product = None if in_place else step_mm(h)
                if in_place:
                    step_mm.add_to(g, h)
                ops.cell_forward(g, c, product, H[t], C[t], TC[t], 3 * U, 2 * U, code)
                h, c = H[t], C[t]
                continue
            step_mm.add_to(g, h)
            if hard:
                g[:, : 2 * U].clamp_(0.0, 1.0)
                g[:, 3 * U :].clamp_(0.0, 1.0)
            else:
                g[:, : 2 * U].sigmoid_()
                g[:, 3 * U :].sigmoid_()
            g[:, 2 * U : 3 * U].tanh_()
            ct, ht, tct = C[t], H[t], TC[t]
            torch.mul(g[:, U : 2 * U], c, out=ct)  # f * c_prev
            ct.addcmul_(g[:, :U], g[:, 2 * U : 3 * U])  # + i * tanh(z_c)
            torch.tanh(ct, out=tct)
            torch.mul(g[:, 3 * U :], tct, out=ht)  # o * tanh(c)
            h, c = ht, ct
        ctx.gate = gate
        ctx.has_bias = bias is not None
        ctx.consumed = False
        ctx.set_materialize_grads(False)
        ctx.save_for_backward(x, h0, c0, kernel, recurrent_kernel, G, C, TC, H)
        return H, H[-1].clone(), C[-1].clone()

    @staticmethod
    @once_differentiable
    def backward(ctx, dH, dh_last, dc_last):
        if ctx.consumed:
            raise _consumed_error()
        ctx.consumed = True
        x, h0, c0, kernel, recurrent_kernel, G, C, TC, H = ctx.saved_tensors
        gate = ctx.gate
        T, B, F = x.shape
        U = recurrent_kernel.shape[0]
        i, f, cc, o = G[..., :U], G[..., U : 2 * U], G[..., 2 * U : 3 * U], G[..., 3 * U :]
        dh = dh_last.clone() if dh_last is not None else torch.zeros_like(h0)
        dc = dc_last.clone() if dc_last is not None else torch.zeros_like(c0)
        step_mm = StepMatmul(recurrent_kernel.t(), B)  # packed (or contiguous) once, used T times
        ops = _fused.usable(G, C, TC, c0, dh, dc, *(() if dH is None else (dH,)))
        if ops is not None:
            # each step's factors and gradients in one pass over its saved gates, while they are
            # in cache (the same float ops as the factors pass and step loop below)
            dH = None if dH is None else dH.contiguous()
            dh, dc, c0 = dh.contiguous(), dc.contiguous(), c0.contiguous()
            code = _fused.GATE_CODES[gate]
            native = step_mm.native()
            if native is not None:   # the same loop in C++
                dh = ops.sequence_backward(G, C, TC, c0, dh, dH, dc, *native, code)
            for t in range(T - 1, -1, -1) if native is None else ():
                ops.sequence_backward_cell(G[t], C[t - 1] if t > 0 else c0, TC[t], dh,
                                           None if dH is None else dH[t], dc, code)
                dh = step_mm(G[t])  # dh for step t-1
        else:
            # Every factor that does not depend on the incoming gradient is formed for all steps
            # at once, in place over the saved buffers, so the sequential loop is six small ops a
            # step: G's slots become K_i = tanh(z_c) g'(i), K_f = c_prev g'(f),
            # K_c = i (1 - tanh(z_c)^2), K_o = tanh(c) g'(o); C becomes f; OD = o (1 - tanh(c)^2).
            OD = torch.addcmul(o, o, TC * TC, value=-1.0)
            torch.mul(TC, _gate_grad(o, gate), out=o)
            k_c = torch.addcmul(i, i, cc * cc, value=-1.0)
            torch.mul(_gate_grad(i, gate), cc, out=i)
            cc.copy_(k_c)
            del k_c
            k_f = _gate_grad(f, gate)
            k_f[0].mul_(c0)
            if T > 1:
                k_f[1:].mul_(C[:-1])
            C.copy_(f)
            f.copy_(k_f)
            del k_f
            for t in range(T - 1, -1, -1):
                g = G[t]
                if dH is not None:
                    dh.add_(dH[t])
                dc.addcmul_(dh, OD[t])  # dc_t = dc_next + dh o (1 - tanh(c)^2)
                g[:, 3 * U :].mul_(dh)  # dz_o
                g[:, : 3 * U].view(B, 3, U).mul_(dc.unsqueeze(1))  # dz_i, dz_f, dz_c
                dc.mul_(C[t])  # dc for step t-1: dc_t * f_t
                dh = step_mm(g)  # dh for step t-1
        dZ = G.view(T * B, 4 * U)
        d_x = d_h0 = d_c0 = d_kernel = d_rec = d_bias = None
        needs = ctx.needs_input_grad
        if needs[0]:
            d_x = _gemm.matmul(dZ, kernel.t()).view(T, B, F)
        if needs[1]:
            d_h0 = dh
        if needs[2]:
            d_c0 = dc
        if needs[3]:   # the bias's gradient in the same product where it can
            d_kernel, d_bias = _gemm.weight_gradient(x.reshape(T * B, F), dZ, ctx.has_bias and needs[5])
        if needs[4]:
            d_rec = _gemm.matmul(h0.t(), G[0])
            if T > 1:
                _gemm.addmm_(d_rec, H[:-1].reshape((T - 1) * B, U).t(), G[1:].reshape((T - 1) * B, 4 * U))
        if ctx.has_bias and needs[5] and d_bias is None:
            d_bias = dZ.sum(0)
        return d_x, d_h0, d_c0, d_kernel, d_rec, d_bias, None


class GRUSequence(torch.autograd.Function):
    """Whole-sequence GRU as ``keras.layers.GRU(reset_after=True)``, gate order (z, r, h).

    ``bias`` is Keras' (2, 3U) array (row 0 input bias, row 1 recurrent bias) or None.
    """

    @staticmethod
    def forward(ctx, x, h0, kernel, recurrent_kernel, bias, gate):
        T, B, F = x.shape
        U = recurrent_kernel.shape[0]
        opts = dict(dtype=x.dtype, device=x.device)
        x2 = x.reshape(T * B, F)
        if bias is not None:
            Xp = _gemm.matmul(x2, kernel, bias[0]).view(T, B, 3 * U)
            b_rec = bias[1]
        else:
            Xp = _gemm.matmul(x2, kernel).view(T, B, 3 * U)
            b_rec = None
        # per step, saved for backward: [z, r, recurrent_h, hh] (hh = tanh candidate)
        S = torch.empty(T, B, 4 * U, **opts)
        H = torch.empty(T, B, U, **opts)
        h = h0
        step_mm = StepMatmul(recurrent_kernel, B)
        for t in range(T):
            s, xp = S[t], Xp[t]
            rh = step_mm(h)
            if b_rec is not None:
                rh.add_(b_rec)
            zr = s[:, : 2 * U]
            torch.add(xp[:, : 2 * U], rh[:, : 2 * U], out=zr)
            _gate_(zr, gate)
            z, r = s[:, :U], s[:, U : 2 * U]
            s[:, 2 * U : 3 * U].copy_(rh[:, 2 * U :])
            hh = s[:, 3 * U :]
            torch.addcmul(xp[:, 2 * U :], r, rh[:, 2 * U :], out=hh)  # x_h + r * recurrent_h
            hh.tanh_()
            ht = H[t]
            torch.mul(z, h, out=ht)  # z * h_prev + (1 - z) * hh, as Keras writes it
            ht.addcmul_(1.0 - z, hh)
            h = ht
        ctx.gate = gate
        ctx.has_bias = bias is not None
        ctx.consumed = False
        ctx.set_materialize_grads(False)
        ctx.save_for_backward(x, h0, kernel, recurrent_kernel, S, H)
        return H, H[-1].clone()

    @staticmethod
    @once_differentiable
    def backward(ctx, dH, dh_last):
        if ctx.consumed:
            raise _consumed_error()
        ctx.consumed = True
        x, h0, kernel, recurrent_kernel, S, H = ctx.saved_tensors
        gate = ctx.gate
        T, B, F = x.shape
        U = recurrent_kernel.shape[0]
        dh = dh_last.clone() if dh_last is not None else torch.zeros_like(h0)
        step_mm = StepMatmul(recurrent_kernel.t(), B)
        for t in range(T - 1, -1, -1):
            if dH is not None:
                dh.add_(dH[t])
            s = S[t]
            z, r, rec_h, hh = s[:, :U], s[:, U : 2 * U], s[:, 2 * U : 3 * U], s[:, 3 * U :]
            h_prev = H[t - 1] if t > 0 else h0
            d_hh = (dh * (1.0 - z)).mul_(1.0 - hh * hh)  # grad of the candidate's pre-activation
            d_az = (dh * (h_prev - hh)).mul_(_gate_grad(z, gate))
            d_ar = (d_hh * rec_h).mul_(_gate_grad(r, gate))
            d_rec_h = d_hh * r
            dh_direct = dh * z
            # slots become [dz, dr, d recurrent_h, d x_h]
            z.copy_(d_az)
            r.copy_(d_ar)
            rec_h.copy_(d_rec_h)
            hh.copy_(d_hh)
            dh = dh_direct.add_(step_mm(s[:, : 3 * U].contiguous()))
        needs = ctx.needs_input_grad
        d_x = d_h0 = d_kernel = d_rec = d_bias = None
        S2 = S.view(T * B, 4 * U)
        d_zr, d_xh, d_rec_all = S2[:, : 2 * U], S2[:, 3 * U :], S2[:, : 3 * U]
        if needs[0]:
            d_x = torch.mm(d_zr, kernel[:, : 2 * U].t())
            d_x.addmm_(d_xh, kernel[:, 2 * U :].t())
            d_x = d_x.view(T, B, F)
        if needs[1]:
            d_h0 = dh
        if needs[2]:
            x2t = x.reshape(T * B, F).t()
            d_kernel = torch.cat([torch.mm(x2t, d_zr), torch.mm(x2t, d_xh)], dim=1)
        if needs[3]:
            d_rec = torch.mm(h0.t(), S[0][:, : 3 * U])
            if T > 1:
                d_rec.addmm_(H[:-1].reshape((T - 1) * B, U).t(),
                             S[1:].reshape((T - 1) * B, 4 * U)[:, : 3 * U])
        if ctx.has_bias and needs[4]:
            d_bias = torch.stack([torch.cat([d_zr.sum(0), d_xh.sum(0)]), d_rec_all.sum(0)])
        return d_x, d_h0, d_kernel, d_rec, d_bias, None


def lstm_sequence(x, h0, c0, kernel, recurrent_kernel, bias, gate="hard_sigmoid_keras2"):
    """Run an LSTM over a time-major sequence.

    Args:
        x: (T, B, F) inputs, time-major.
        h0, c0: (B, U) initial states.
        kernel: (F, 4U); recurrent_kernel: (U, 4U); bias: (4U,) or None (Keras layout).
        gate: one of ``GATES``.

    Returns:
        ``(H (T, B, U), h_T, c_T)``.
    """
    if gate not in GATES:
        raise ValueError(f"lstm_sequence: gate must be one of {GATES}, got {gate!r}")
    if not x.is_contiguous():
        x = x.contiguous()
    return LSTMSequence.apply(x, h0, c0, kernel, recurrent_kernel, bias, gate)


def gru_sequence(x, h0, kernel, recurrent_kernel, bias, gate="hard_sigmoid_keras2"):
    """Run a GRU (Keras ``reset_after=True``) over a time-major sequence.

    Args:
        x: (T, B, F) inputs, time-major.
        h0: (B, U) initial state.
        kernel: (F, 3U); recurrent_kernel: (U, 3U); bias: (2, 3U) or None (Keras layout).
        gate: one of ``GATES``.

    Returns:
        ``(H (T, B, U), h_T)``.
    """
    if gate not in GATES:
        raise ValueError(f"gru_sequence: gate must be one of {GATES}, got {gate!r}")
    if not x.is_contiguous():
        x = x.contiguous()
    return GRUSequence.apply(x, h0, kernel, recurrent_kernel, bias, gate)


def lstm_sequence_autograd(x, h0, c0, kernel, recurrent_kernel, bias, activation, recurrent_activation):
    """Any-activation LSTM with autograd, iterating ``x_proj.unbind(0)`` (no T^2 indexing)."""
    xp = torch.matmul(x, kernel)
    if bias is not None:
        xp = xp + bias
    h, c, outs = h0, c0, []
    for xp_t in xp.unbind(0):
        z = xp_t + torch.matmul(h, recurrent_kernel)
        z_i, z_f, z_c, z_o = torch.chunk(z, 4, dim=1)
        c = recurrent_activation(z_f) * c + recurrent_activation(z_i) * activation(z_c)
        h = recurrent_activation(z_o) * activation(c)
        outs.append(h)
    return torch.stack(outs, 0), h, c


def gru_sequence_autograd(x, h0, kernel, recurrent_kernel, bias, activation, recurrent_activation):
    """Any-activation GRU (reset_after=True) with autograd over ``x_proj.unbind(0)``."""
    xp = torch.matmul(x, kernel)
    if bias is not None:
        xp = xp + bias[0]
    h, outs = h0, []
    for xp_t in xp.unbind(0):
        hp = torch.matmul(h, recurrent_kernel)
        if bias is not None:
            hp = hp + bias[1]
        x_z, x_r, x_h = torch.chunk(xp_t, 3, dim=1)
        h_z, h_r, h_h = torch.chunk(hp, 3, dim=1)
        z = recurrent_activation(x_z + h_z)
        r = recurrent_activation(x_r + h_r)
        hh = activation(x_h + r * h_h)
        h = z * h + (1.0 - z) * hh
        outs.append(h)
    return torch.stack(outs, 0), h
