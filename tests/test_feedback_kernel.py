"""The fused LSTM step of feedback unrolls (motionzoo.models.layers._feedback): the same
outputs and gradients as the per-op autograd step it replaces, to float32 rounding."""
from __future__ import annotations

import keras
import numpy as np
import pytest
import torch

import motionzoo
from motionzoo.models.layers import _fused, _gemm
from motionzoo.models.layers._feedback import FeedbackLSTM, FeedbackStack


def _reference_step(x, h, c, W, U, b, gate):
    z = x @ W + h @ U + b
    i, f, g, o = z.chunk(4, dim=1)
    act = torch.sigmoid if gate == "sigmoid" else (lambda v: torch.clamp(0.2 * v + 0.5, 0.0, 1.0))
    c = act(f) * c + act(i) * torch.tanh(g)
    return act(o) * torch.tanh(c), c


@pytest.mark.parametrize("gate", ["sigmoid", "hard_sigmoid_keras2"])
@pytest.mark.parametrize("scored", [6, 4])   # 4: the last two steps' backward never runs
def test_an_unroll_with_feedback_matches_autograd_in_float64(gate, scored):
    torch.manual_seed(0)
    F, U, B, T = 5, 7, 3, 6
    params = [torch.randn(F, 4 * U, dtype=torch.float64), torch.randn(U, 4 * U, dtype=torch.float64),
              torch.randn(4 * U, dtype=torch.float64)]
    head = torch.randn(U, F, dtype=torch.float64)
    frames = torch.randn(T, B, F, dtype=torch.float64)
    grads, outs = [], []
    for fused in (True, False):
        W, Uk, b = (p.clone().requires_grad_(True) for p in params)
        x0 = frames.clone().requires_grad_(True)
        unroll = FeedbackLSTM(W, Uk, b, gate, steps=T, batch=B) if fused else None
        if fused:   # the store is not zeroed: what a step never writes must not reach the gradients
            unroll.store.dz.fill_(float("nan"))
        h = c = torch.zeros(B, U, dtype=torch.float64)
        prev, ys = None, []
        for t in range(T):
            x = x0[t] if t % 3 == 0 else prev          # frames fed back, as auto-conditioning
            h, c = unroll.step(x, h, c) if fused else _reference_step(x, h, c, W, Uk, b, gate)
            prev = torch.tanh(h @ head)
            ys.append(prev)
        y = torch.stack(ys[:scored])
        (y * torch.linspace(-1, 2, y.numel(), dtype=torch.float64).view_as(y)).sum().backward()
        outs.append(y.detach())
        grads.append([W.grad, Uk.grad, b.grad, x0.grad])
    torch.testing.assert_close(outs[0], outs[1], rtol=1e-12, atol=1e-12)
    for g_fused, g_ref in zip(*grads):
        torch.testing.assert_close(g_fused, g_ref, rtol=1e-10, atol=1e-12)
    assert float(grads[0][0].abs().sum()) > 0


def _ac_model(units=16, **over):
    return motionzoo.build("lstm3_long_small", input_dim=9, units=units, window=10, bone_loss=0.0,
                           ground_truth_frames=2, condition_frames=3, **over)


def _loss_and_grads(model, x, y):
    for w in model.trainable_weights:
        w.value.grad = None
    out = model(x, training=True)
    loss = keras.ops.mean((out - y) ** 2)
    loss.backward()
    return out.detach(), [w.value.grad.clone() for w in model.trainable_weights]


@pytest.mark.parametrize("gates", [{}, {"recurrent_activation": "hard_sigmoid_keras2"}])
def test_auto_conditioning_steps_agree_with_the_per_op_step(gates):
    keras.utils.set_random_seed(3)
    model = _ac_model(**gates)
    x, y = torch.randn(4, 10, 9), torch.randn(4, 10, 9)
    assert all(layer.feedback_unroll(10, 4) is not None for layer in model.recurrent_layers)
    fused = _loss_and_grads(model, x, y)
    for layer in model.recurrent_layers:       # the per-op autograd step of MotionLSTM.step
        layer.feedback_unroll = lambda *_: None
    plain = _loss_and_grads(model, x, y)
    torch.testing.assert_close(fused[0], plain[0], rtol=1e-5, atol=1e-6)
    assert len(fused[1]) == len(plain[1]) == len(model.trainable_weights)
    for a, b in zip(fused[1], plain[1]):
        torch.testing.assert_close(a, b, rtol=2e-4, atol=1e-6)


def _stack_run(params, frames, head, gate, stacked, scored):
    """Two layers fed back through a tanh head: outputs and every gradient."""
    weights = [[None if p is None else p.clone().requires_grad_(True) for p in layer] for layer in params]
    x0 = frames.clone().requires_grad_(True)
    T, B = frames.shape[:2]
    unrolls = [FeedbackLSTM(*w, gate, steps=T, batch=B) for w in weights]
    stack = FeedbackStack(unrolls)
    U = params[0][1].shape[0]
    states = [torch.zeros(B, U, dtype=frames.dtype)] * 4
    prev, ys = None, []
    for t in range(T):
        x = x0[t] if t % 3 == 0 else prev
        if stacked:
            h, states = stack.step(x, states)
        else:
            new, h = [], x
            for k, unroll in enumerate(unrolls):
                h, c = unroll.step(h, states[2 * k], states[2 * k + 1])
                new += [h, c]
            states = new
        prev = torch.tanh(h @ head)
        ys.append(prev)
    y = torch.stack(ys[:scored])
    (y * torch.linspace(-1, 2, y.numel(), dtype=frames.dtype).view_as(y)).sum().backward()
    return y.detach(), [None if p is None else p.grad for w in weights for p in w] + [x0.grad]


@pytest.mark.parametrize("gate", ["sigmoid", "hard_sigmoid_keras2"])
@pytest.mark.parametrize("fused", [True, False], ids=["fused op", "torch ops"])
@pytest.mark.parametrize("scored", [7, 5])   # 5: the last two frames' backward never runs
def test_a_stack_step_gives_the_per_layer_steps_bit_for_bit(gate, fused, scored, monkeypatch):
    """One autograd node per frame for the whole stack: the same float ops in the same order as
    one node per layer and frame, so the same outputs and gradients exactly."""
    if fused and _fused.lstm_pointwise() is None:
        pytest.skip("the fused op could not be built here")
    if not fused:
        monkeypatch.setattr(_fused, "usable", lambda *tensors: None)
    torch.manual_seed(1)
    F, U, B, T = 5, 13, 3, 7
    params = [[torch.randn(F, 4 * U), torch.randn(U, 4 * U), torch.randn(4 * U)],
              [torch.randn(U, 4 * U), torch.randn(U, 4 * U), None]]
    head, frames = torch.randn(U, F), torch.randn(T, B, F)
    (y_stack, g_stack), (y_layers, g_layers) = (
        _stack_run(params, frames, head, gate, stacked, scored) for stacked in (True, False))
    assert torch.equal(y_stack, y_layers)
    assert len(g_stack) == 7 and g_stack[5] is None   # the second layer has no bias
    for a, b in zip(g_stack, g_layers):
        assert (a is None and b is None) or torch.equal(a, b)
    assert float(g_stack[0].abs().sum()) > 0 and float(g_stack[-1].abs().sum()) > 0


def test_a_stack_step_matches_autograd_in_float64():
    torch.manual_seed(2)
    F, U, B, T = 4, 6, 2, 6
    d = torch.float64
    params = [[torch.randn(F, 4 * U, dtype=d), torch.randn(U, 4 * U, dtype=d), torch.randn(4 * U, dtype=d)],
              [torch.randn(U, 4 * U, dtype=d), torch.randn(U, 4 * U, dtype=d), torch.randn(4 * U, dtype=d)]]
    head, frames = torch.randn(U, F, dtype=d), torch.randn(T, B, F, dtype=d)
    y, grads = _stack_run(params, frames, head, "sigmoid", True, T)
    weights = [[p.clone().requires_grad_(True) for p in layer] for layer in params]
    x0 = frames.clone().requires_grad_(True)
    states = [torch.zeros(B, U, dtype=d)] * 4
    prev, ys = None, []
    for t in range(T):
        h = x0[t] if t % 3 == 0 else prev
        new = []
        for k, (W, Uk, b) in enumerate(weights):
            h, c = _reference_step(h, states[2 * k], states[2 * k + 1], W, Uk, b, "sigmoid")
            new += [h, c]
        states = new
        prev = torch.tanh(h @ head)
        ys.append(prev)
    ref = torch.stack(ys)
    (ref * torch.linspace(-1, 2, ref.numel(), dtype=d).view_as(ref)).sum().backward()
    torch.testing.assert_close(y, ref.detach(), rtol=1e-12, atol=1e-12)
    for a, b in zip(grads, [p.grad for w in weights for p in w] + [x0.grad]):
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-12)


def test_a_stack_step_wants_two_states_per_layer():
    W, U = torch.randn(3, 8, requires_grad=True), torch.randn(2, 8, requires_grad=True)
    stack = FeedbackStack([FeedbackLSTM(W, U, None, "sigmoid", steps=2, batch=1)])
    with pytest.raises(ValueError, match="2 states expected .* found 3"):
        stack.step(torch.randn(1, 3), [torch.zeros(1, 2)] * 3)
    with pytest.raises(ValueError, match="no layers"):
        FeedbackStack([])


def test_an_unroll_serves_one_backward_and_counts_its_steps():
    W, U = torch.randn(3, 8, requires_grad=True), torch.randn(2, 8, requires_grad=True)
    unroll = FeedbackLSTM(W, U, None, "sigmoid", steps=2, batch=1)
    h = c = torch.zeros(1, 2)
    for _ in range(2):
        h, c = unroll.step(torch.randn(1, 3), h, c)
    with pytest.raises(RuntimeError, match="step 3 of an unroll of 2 steps"):
        unroll.step(torch.randn(1, 3), h, c)
    h.sum().backward(retain_graph=True)
    assert W.grad is not None and U.grad is not None
    with pytest.raises(RuntimeError, match="backward was already run"):
        h.sum().backward()
    with pytest.raises(ValueError, match="gate must be one of"):
        FeedbackLSTM(W, U, None, "relu", steps=2, batch=1)


def test_layers_outside_the_kernel_keep_the_per_op_step():
    keras.utils.set_random_seed(4)
    model = _ac_model()
    model(torch.randn(2, 10, 9), training=True)
    for layer in model.recurrent_layers:
        layer.fast_path = "keras"
    assert all(layer.feedback_unroll(10, 2) is None for layer in model.recurrent_layers)


def test_the_unroll_computes_a_dense_head_as_keras_does_bit_for_bit(monkeypatch):
    """The feedback unroll's head runs as torch ops (a Keras layer call a frame cost more than
    its product): the same losses and weights as through the Keras Dense call (frame by frame;
    the whole-unroll node, which sums the head's weight gradient in one product, is off here)."""
    monkeypatch.setattr(motionzoo.models.MotionModel, "_whole_unroll_head", lambda *args: None)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(8, 20, 12)).astype("float32")
    y = rng.normal(size=x.shape).astype("float32")
    results = []
    for torch_head in (True, False):
        keras.utils.set_random_seed(0)
        model = motionzoo.build("lstm3_long_small", input_dim=12, units=16, window=20, bone_loss=0.0)
        if torch_head:
            model.train_on_batch(x, y)          # builds the head
            assert model._feedback_head() is not None
        else:
            model._feedback_head = lambda: None
            model.train_on_batch(x, y)
        loss = model.train_on_batch(x, y)
        results.append((loss, model.get_weights()))
    assert results[0][0] == results[1][0]
    for a, b in zip(results[0][1], results[1][1]):
        np.testing.assert_array_equal(a, b)


def test_a_stochastic_head_keeps_its_keras_calls():
    model = motionzoo.build("lstm3_long_small", input_dim=12, units=16, window=20, bone_loss=0.0,
                            output_head="gaussian")
    model(np.zeros((2, 20, 12), dtype="float32"))
    assert model._feedback_head() is None


def _sequence_reference(params, head, frames, real, residual, condition=None):
    """The feedback unroll through plain autograd ops, frame by frame: (frames, head outputs)."""
    kernel, bias = head
    B, T, D = frames.shape
    U = params[0][1].shape[0]
    states = [torch.zeros(B, U, dtype=frames.dtype)] * (2 * len(params))
    prev, ys = None, []
    for t in range(T):
        x = frames[:, t]
        if t > 0 and real[t] is not True:
            x = prev if real[t] is False else torch.where(real[t], x, prev)
        h, new = x, []
        if condition is not None:
            h = torch.cat([x, condition if condition.dim() == 2 else condition[:, t]], dim=-1)
        for k, (W, Uk, b) in enumerate(params):
            h, c = _reference_step(h, states[2 * k], states[2 * k + 1], W, Uk, b, "sigmoid")
            new += [h, c]
        states = new
        y = h @ kernel + bias
        if residual:
            y = torch.cat([x + y[:, :D], y[:, D:]], dim=-1)
        prev = y[:, :D]
        ys.append(y)
    out = torch.stack(ys, dim=1)
    return out[..., :D], out


@pytest.mark.parametrize("residual", [True, False])
@pytest.mark.parametrize("pattern", ["auto-conditioning", "per sequence"])
@pytest.mark.parametrize("head", ["deterministic", "gaussian, labels per take", "gaussian, labels per frame"])
def test_the_whole_unroll_matches_autograd_in_float64(residual, pattern, head):
    """FeedbackStack.sequence (every frame in one node, the head's weight gradient in one
    product): outputs and the gradients of the layers, the head, the real frames and the labels'
    embeddings."""
    torch.manual_seed(3)
    d, F, U, B, T, E = torch.float64, 5, 6, 3, 8, 4
    labels = head != "deterministic"
    P = 2 * F if labels else F
    params = [[torch.randn(F + (E if labels else 0), 4 * U, dtype=d), torch.randn(U, 4 * U, dtype=d),
               torch.randn(4 * U, dtype=d)],
              [torch.randn(U, 4 * U, dtype=d), torch.randn(U, 4 * U, dtype=d), torch.randn(4 * U, dtype=d)]]
    head_w = [torch.randn(U, P, dtype=d) * 0.3, torch.randn(P, dtype=d)]
    frames = torch.randn(B, T, F, dtype=d)
    condition = None
    if labels:
        condition = torch.randn(B, E, dtype=d) if "per take" in head else torch.randn(B, T, E, dtype=d)
    if pattern == "auto-conditioning":
        real = [True, True, False, False, True, False, False, False]
    else:
        gen = torch.Generator().manual_seed(0)
        real = [True] + [torch.rand(B, 1, generator=gen) < 0.5 for _ in range(T - 1)]
        assert any(bool(r.any()) and not bool(r.all()) for r in real[1:])
    w_frames = torch.linspace(-1, 2, B * T * F, dtype=d).view(B, T, F)
    w_params = torch.linspace(1, -0.5, B * T * P, dtype=d).view(B, T, P)
    results = []
    for whole in (True, False):
        ps = [[p.clone().requires_grad_(True) for p in layer] for layer in params]
        hd = [p.clone().requires_grad_(True) for p in head_w]
        x = frames.clone().requires_grad_(True)
        cond = None if condition is None else condition.clone().requires_grad_(True)
        if whole:
            stack = FeedbackStack([FeedbackLSTM(*p, "sigmoid", steps=T, batch=B) for p in ps])
            out = stack.sequence(x, real, hd[0], hd[1], residual, [torch.zeros(B, U, dtype=d)] * 4, cond)
            y, y_params = out if labels else (out, out)
            assert isinstance(out, tuple) == labels
        else:
            y, y_params = _sequence_reference(ps, hd, x, real, residual, cond)
        loss = (y * w_frames).sum() + ((y_params * w_params).sum() if labels else 0)
        loss.backward()
        grads = [p.grad for layer in ps for p in layer] + [g.grad for g in hd] + [x.grad]
        grads += [] if cond is None else [cond.grad]
        results.append((y.detach(), y_params.detach(), grads))
    torch.testing.assert_close(results[0][0], results[1][0], rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(results[0][1], results[1][1], rtol=1e-12, atol=1e-12)
    assert len(results[0][2]) == len(results[1][2])
    for a, b in zip(results[0][2], results[1][2]):
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-12)
    assert float(results[0][2][8].abs().sum()) > 0   # the real frames got their gradient
    if labels:
        assert float(results[0][2][9].abs().sum()) > 0


def _whole_or_frame_by_frame(model, whole):
    """Turn the whole-unroll node off, or check that it is taken."""
    from motionzoo.models import MotionModel

    found = MotionModel._whole_unroll_head
    calls = []
    model._whole_unroll_head = (lambda *args: calls.append(found(model, *args)) or calls[-1]) if whole else (
        lambda *args: None)
    return calls


@pytest.mark.parametrize("scheme", [{}, {"scheme": "scheduled_sampling", "teacher_forcing_start": 0.5,
                                         "teacher_forcing_end": 0.5}], ids=["auto-conditioning", "scheduled"])
@pytest.mark.parametrize("residual", [True, False])
def test_a_training_step_through_the_whole_unroll_matches_the_frame_by_frame_one(scheme, residual):
    """The model's feedback unroll as one node gives the per-frame path's predictions bit for
    bit, and its gradients to float32 rounding (the head's weight gradient is one product)."""
    x, y = torch.randn(4, 10, 9), torch.randn(4, 10, 9)
    results = []
    for whole in (True, False):
        keras.utils.set_random_seed(5)
        model = _ac_model(residual=residual, **scheme)
        model(x[:, :2])
        calls = _whole_or_frame_by_frame(model, whole)
        keras.utils.set_random_seed(6)   # scheduled sampling's coins: the same stream both times
        results.append(_loss_and_grads(model, x, y))
        assert (calls and calls[0] is not None) if whole else not calls
    assert torch.equal(results[0][0], results[1][0])
    for a, b in zip(results[0][1], results[1][1]):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("per_frame_labels", [False, True])
def test_the_conditioned_gaussian_recipe_trains_the_same_through_the_whole_unroll(per_frame_labels):
    """``lstm3_long_small_cond`` (labels beside every frame, a Gaussian head, its NLL): the same
    loss, and weights after a step to float32 rounding, as frame by frame."""
    rng = np.random.default_rng(2)
    x = rng.normal(size=(4, 12, 9)).astype("float32")
    y = rng.normal(size=x.shape).astype("float32")
    results = []
    for whole in (True, False):
        keras.utils.set_random_seed(7)
        model = motionzoo.build("lstm3_long_small_cond", input_dim=9, units=16, window=12, bone_loss=0.0,
                                ground_truth_frames=2, condition_frames=3)
        ids = model.conditioning.ids({"content": ["run", "bow", "walk", "dash"], "style": "old"}, 4)
        if per_frame_labels:   # a switch mid-window, as the transition augmentation makes
            ids = np.repeat(np.asarray(ids)[:, None], 12, axis=1)
            ids[:, 7:, 0] = ids[::-1, 7:, 0]
        inputs = {"frames": x, "labels": np.asarray(ids)}
        model(inputs)
        calls = _whole_or_frame_by_frame(model, whole)
        losses = [float(model.train_on_batch(inputs, y)) for _ in range(2)]
        assert (calls and calls[0] is not None) if whole else not calls
        results.append((losses, model.get_weights()))
    np.testing.assert_allclose(results[0][0], results[1][0], rtol=1e-5)
    assert results[0][0][0] == results[1][0][0]   # before any update: the same forward, bit for bit
    for a, b in zip(results[0][1], results[1][1]):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-6)


def test_other_heads_keep_the_frame_by_frame_unroll():
    for over in ({"output_head": "mdn", "mixtures": 2}, {}):
        model = motionzoo.build("lstm3_long_small", input_dim=12, units=16, window=20, bone_loss=0.0, **over)
        model(np.zeros((2, 20, 12), dtype="float32"))
        if not over:   # a non-linear head
            model.head_layers[0].activation = keras.activations.tanh
        stack = FeedbackStack([layer.feedback_unroll(20, 2) for layer in model.recurrent_layers])
        assert model._whole_unroll_head(stack, model._feedback_head(), None, model.get_initial_state(2),
                                        torch.zeros(2, 20, 12)) is None
    plain = _ac_model()
    plain(torch.zeros(2, 10, 9))
    stack = FeedbackStack([layer.feedback_unroll(10, 2) for layer in plain.recurrent_layers])
    assert plain._whole_unroll_head(stack, plain._feedback_head(), None, plain.get_initial_state(2),
                                    torch.zeros(2, 10, 9))


@pytest.mark.parametrize("path", _gemm.GEMM_PATHS[:4])
@pytest.mark.parametrize("pattern", ["auto-conditioning, residual", "per sequence, labels per frame",
                                     "auto-conditioning, labels per take, residual"])
def test_the_frames_in_c_plus_plus_give_the_python_steps_bits_on_every_path(path, pattern, monkeypatch):
    """The unroll's frame loop in the fused extension (``_NativeFrames``: every frame's input,
    layers and head): the same outputs and gradients, bit for bit, as the Python frame loop and
    layer steps, on each GEMM path."""
    from motionzoo.models.layers import _feedback

    if not _gemm.available()[path] or _fused.lstm_pointwise() is None:
        pytest.skip(f"{path} or the fused extension is not available here")
    monkeypatch.setenv(_gemm.GEMM_ENV, path)
    torch.manual_seed(5)
    F, U, B, T, E = 5, 7, 3, 9, 4
    labels, residual = "labels" in pattern, "residual" in pattern
    P = 2 * F if labels else F
    params = [[torch.randn(F + (E if labels else 0), 4 * U), torch.randn(U, 4 * U), torch.randn(4 * U)]]
    params += [[torch.randn(U, 4 * U) * 0.5, torch.randn(U, 4 * U) * 0.5, torch.randn(4 * U)]
               for _ in range(2)]
    head_w = [torch.randn(U, P) * 0.3, torch.randn(P)]
    frames = torch.randn(B, T, F)
    condition = None
    if labels:
        condition = torch.randn(B, E) if "per take" in pattern else torch.randn(B, T, E)
    if pattern.startswith("auto"):
        real = [True, True, False, False, True, False, False, False, True]
    else:
        gen = torch.Generator().manual_seed(0)
        real = [True] + [torch.rand(B, 1, generator=gen) < 0.5 for _ in range(T - 1)]
    results = []
    for native in (True, False):
        if not native:
            monkeypatch.setattr(_feedback._NativeFrames, "of", classmethod(lambda cls, layers: None))
        ps = [[p.clone().requires_grad_(True) for p in layer] for layer in params]
        hd = [p.clone().requires_grad_(True) for p in head_w]
        x = frames.clone().requires_grad_(True)
        cond = None if condition is None else condition.clone().requires_grad_(True)
        stack = FeedbackStack([FeedbackLSTM(*p, "sigmoid", steps=T, batch=B) for p in ps])
        if native:
            assert _feedback._NativeFrames.of(stack.layers) is not None
        out = stack.sequence(x, real, hd[0], hd[1], residual, [torch.zeros(B, U)] * 6, cond)
        y, y_params = out if labels else (out, out)
        loss = (y * torch.linspace(-1, 2, y.numel()).view_as(y)).sum()
        loss = loss + (y_params.sin().sum() if labels else 0)
        loss.backward()
        grads = [p.grad for layer in ps for p in layer] + [g.grad for g in hd] + [x.grad]
        results.append([y, y_params, *grads, *([] if cond is None else [cond.grad])])
    for a, b in zip(*results):
        assert torch.equal(a, b)
