"""The per-machine GEMM / sequence choice: every path exact to float32 rounding, the disk cache,
the environment overrides."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from motionzoo.models.layers import MotionLSTM, _gemm
from motionzoo.models.layers import _rnn_kernels as K
from motionzoo.models.layers import recurrent as R

T, B, F, U = 7, 3, 5, 6
FLOAT32_PATHS = _gemm.GEMM_PATHS[:4]
TOL = 2e-6   # relative to each array's largest magnitude: a few float32 roundings
NT = f"{torch.get_num_threads()}t"   # the thread count every shape class ends with


@pytest.fixture(autouse=True)
def gemm_env(tmp_path, monkeypatch):
    """A private cache directory, no overrides, and this process's choices forgotten."""
    monkeypatch.setenv("MOTIONZOO_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv(_gemm.GEMM_ENV, raising=False)
    monkeypatch.delenv(_gemm.SEQUENCE_ENV, raising=False)
    _gemm.clear()
    yield tmp_path / "cache"
    _gemm.clear()


def _rel_err(a, b) -> float:
    a, b = a.detach().double(), b.detach().double()
    return float((a - b).abs().max() / b.abs().max().clamp_min(1e-30))


def _inputs(seed=0, dtype=torch.float32, gates=4):
    g = torch.Generator().manual_seed(seed)
    shapes = [(T, B, F), (B, U), (B, U), (F, gates * U), (U, gates * U), (gates * U,)]
    scales = [2.0, 0.5, 0.5, 0.6, 0.6, 0.5]
    return [(torch.randn(*s, generator=g) * k).to(dtype).requires_grad_() for s, k in zip(shapes, scales)]


def _hard_sigmoid(z):
    return torch.clamp(z * 0.2 + 0.5, 0.0, 1.0)


_GATE_FNS = {"sigmoid": torch.sigmoid, "hard_sigmoid_keras2": _hard_sigmoid}


def _lstm_value_and_grads(fn, args):
    H, h, c = fn(*args)
    g = torch.Generator().manual_seed(5)
    weights = [torch.randn(t.shape, generator=g).to(t.dtype) for t in (H, h, c)]   # same draws for float64
    loss = sum((t * w).sum() for t, w in zip((H, h, c), weights))
    grads = torch.autograd.grad(loss, args)
    return [H, h, c, *grads]


def _reference(gate):
    """``lstm_sequence_autograd`` in float64: the exact result the float32 paths round."""
    def fn(*args):
        args64 = [a.double() for a in args]
        return K.lstm_sequence_autograd(*args64, torch.tanh, _GATE_FNS[gate])
    return fn


# ------------------------------------------------------------------ exactness of every path
@pytest.mark.parametrize("path", FLOAT32_PATHS)
@pytest.mark.parametrize("gate", K.GATES)
def test_every_float32_gemm_path_gives_the_reference_lstm_to_float32_rounding(path, gate, monkeypatch):
    if not _gemm.available()[path]:
        pytest.skip(f"{path} is not in this torch build")
    monkeypatch.setenv(_gemm.GEMM_ENV, path)
    args = _inputs()
    ours = _lstm_value_and_grads(lambda *a: K.lstm_sequence(*a, gate), args)
    ref = _lstm_value_and_grads(_reference(gate), args)
    names = ["H", "h", "c", "dx", "dh0", "dc0", "dW", "dU", "db"]
    errors = {n: _rel_err(o, r) for n, o, r in zip(names, ours, ref)}
    assert max(errors.values()) < TOL, errors
    # the same bound holds for the float32 autograd reference: it is float32 rounding, nothing more
    ref32 = _lstm_value_and_grads(lambda *a: K.lstm_sequence_autograd(*a, torch.tanh, _GATE_FNS[gate]), args)
    assert max(_rel_err(o, r) for o, r in zip(ref32, ref)) < TOL


@pytest.mark.parametrize("path", FLOAT32_PATHS)
@pytest.mark.parametrize("gate", K.GATES)
def test_the_c_plus_plus_step_loops_give_the_python_loops_bits_on_every_path(path, gate, monkeypatch):
    """The fused extension's sequence loops run each path's own ops: bit for bit what the Python
    loops give, values and every gradient (with and without a gradient of H)."""
    from motionzoo.models.layers import _fused

    if not _gemm.available()[path]:
        pytest.skip(f"{path} is not in this torch build")
    if _fused.lstm_pointwise() is None:
        pytest.skip("the fused extension cannot be built here")
    monkeypatch.setenv(_gemm.GEMM_ENV, path)
    args = _inputs(seed=3)
    assert _gemm.StepGemm(args[4].detach(), B, op="add").native() is not None
    runs = []
    for native in (True, False):
        if not native:
            monkeypatch.setattr(_gemm.StepGemm, "native", lambda self: None)
        full = _lstm_value_and_grads(lambda *a: K.lstm_sequence(*a, gate), args)
        H, h, c = K.lstm_sequence(*args, gate)
        last = torch.autograd.grad(h.sum() + 0.5 * c.sum(), args)   # no gradient reaches H
        runs.append([*full, *last])
    for ours, python in zip(*runs):
        assert torch.equal(ours, python)


@pytest.mark.parametrize("path", FLOAT32_PATHS)
def test_every_float32_gemm_path_gives_the_reference_gru(path, monkeypatch):
    if not _gemm.available()[path]:
        pytest.skip(f"{path} is not in this torch build")
    monkeypatch.setenv(_gemm.GEMM_ENV, path)
    x, h0, _, W, Ur, b = _inputs(seed=1, gates=3)
    bias = torch.stack([b.detach(), b.detach().flip(0)]).requires_grad_()
    args = (x, h0, W, Ur, bias)
    fns = {"ours": lambda *a: K.gru_sequence(*a, "hard_sigmoid_keras2"),
           "ref": lambda *a: K.gru_sequence_autograd(*[t.double() for t in a], torch.tanh, _hard_sigmoid)}
    results = {}
    for name, fn in fns.items():
        H, h = fn(*args)
        loss = (H * torch.linspace(-1, 1, H.numel(), dtype=H.dtype).view(H.shape)).sum() + h.sum()
        results[name] = [H, h, *torch.autograd.grad(loss, args)]
    assert max(_rel_err(o, r) for o, r in zip(results["ours"], results["ref"])) < TOL


@pytest.mark.parametrize("path", FLOAT32_PATHS)
def test_step_gemm_product_and_accumulate_for_the_packed_batch_and_another(path):
    if not _gemm.available()[path]:
        pytest.skip(f"{path} is not in this torch build")
    g = torch.Generator().manual_seed(2)
    w = torch.randn(24, 40, generator=g)
    for op, weights in (("mm", w), ("add", w.t().contiguous().t())):   # contiguous and strided
        gemm = _gemm.StepGemm(weights, batch=4, op=op, path=path)
        assert gemm.path == path
        for rows in (4, 5):   # 5: not the batch the weights were prepared for
            x = torch.randn(rows, 24, generator=g)
            exact = x.double() @ w.double()
            assert _rel_err(gemm(x), exact) < TOL
            out = torch.randn(rows, 40, generator=g)
            expected = out.double() + exact
            assert gemm.add_to(out, x) is out
            assert _rel_err(out, expected) < TOL


def test_fused_torch_lstm_gives_the_reference_to_float32_rounding():
    args = _inputs(seed=3)
    ours = _lstm_value_and_grads(R._torch_lstm, args)
    ref = _lstm_value_and_grads(_reference("sigmoid"), args)
    assert max(_rel_err(o, r) for o, r in zip(ours, ref)) < TOL
    no_bias = _lstm_value_and_grads(lambda *a: R._torch_lstm(*a[:5], None), args[:5])
    ref_nb = _lstm_value_and_grads(lambda *a: K.lstm_sequence_autograd(
        *[t.double() for t in a], None, torch.tanh, torch.sigmoid), args[:5])
    assert max(_rel_err(o, r) for o, r in zip(no_bias, ref_nb)) < TOL


@pytest.mark.parametrize("impl", _gemm.SEQUENCE_IMPLS)
def test_a_sigmoid_motion_lstm_is_the_same_layer_on_either_implementation(impl, monkeypatch):
    monkeypatch.setenv(_gemm.SEQUENCE_ENV, impl)
    layer = MotionLSTM(U, recurrent_activation="sigmoid", return_sequences=True,
                       bias_initializer="random_normal")
    x = torch.from_numpy(np.random.default_rng(4).normal(size=(B, T, F)).astype("float32"))
    y = layer(x)
    W, Ur, b = (torch.as_tensor(np.asarray(v)) for v in layer.get_weights())
    H, _, _ = K.lstm_sequence_autograd(x.transpose(0, 1).double(), torch.zeros(B, U, dtype=torch.float64),
                                       torch.zeros(B, U, dtype=torch.float64), W.double(), Ur.double(),
                                       b.double(), torch.tanh, torch.sigmoid)
    assert _rel_err(torch.as_tensor(y), H.transpose(0, 1)) < TOL


def test_hard_sigmoid_layers_never_ask_for_the_fused_lstm(monkeypatch):
    asked = []
    monkeypatch.setattr(_gemm, "choose_sequence", lambda *a, **k: asked.append(a) or "torch")
    MotionLSTM(U)(torch.ones(B, T, F))
    assert asked == []
    MotionLSTM(U, recurrent_activation="sigmoid")(torch.ones(B, T, F))
    assert asked and {a[:3] for a in asked} == {(B, F, U)}


def test_the_per_frame_step_without_grad_uses_a_prepared_gemm_and_matches_addmm(monkeypatch):
    monkeypatch.setenv(_gemm.GEMM_ENV, "packed" if _gemm.available()["packed"] else "linear")
    layer = MotionLSTM(U, bias_initializer="random_normal")
    layer.build((None, None, F))
    x = torch.from_numpy(np.random.default_rng(5).normal(size=(B, F)).astype("float32"))
    states = [torch.full((B, U), 0.3), torch.full((B, U), -0.2)]
    with torch.no_grad():
        h1, _ = layer.step(x, states)
        first = layer.__dict__["_frame_gemm"][2]
        h2, _ = layer.step(x, states)
        assert layer.__dict__["_frame_gemm"][2] is first   # prepared once for these weights
    h_ref, _ = layer.step(x, states, record_grad=True)      # the autograd path: plain addmm
    assert _rel_err(h1, h_ref) < TOL and torch.equal(h1, h2)
    layer.cell.recurrent_kernel.assign(np.zeros((U, 4 * U), "float32"))
    with torch.no_grad():
        h3, _ = layer.step(x, states)
    assert layer.__dict__["_frame_gemm"][2] is not first    # new weights, prepared again
    assert _rel_err(h3, layer.step(x, states, record_grad=True)[0]) < TOL


# ------------------------------------------------------------------ the machine key and the cache
def test_cpu_info_reads_the_model_and_the_isa_flags_that_matter(tmp_path):
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("processor\t: 0\nmodel name\t: AMD EPYC 7B13\n"
                       "flags\t\t: fpu sse2 avx avx2 fma avx512f avx512_bf16 amx_bf16 ht\n"
                       "processor\t: 1\nmodel name\t: other\nflags\t\t: fpu\n")
    assert _gemm.cpu_info(cpuinfo) == {
        "model": "AMD EPYC 7B13", "isa": ["amx_bf16", "avx", "avx2", "avx512_bf16", "avx512f", "fma"]}
    key = _gemm.machine_key()
    assert set(key) == {"cpu", "isa", "torch"} and key["torch"] == torch.__version__
    assert set(key["isa"]) <= set(_gemm.ISA_FLAGS) and key["cpu"]


def _fake_timer(calls, fastest="linear"):
    def timer(paths, batch, K_, N, dtype, op, rounds=5):
        calls.append((paths, batch, K_, N, op))
        return {p: (1.0 if p == fastest else 2.0) for p in paths}
    return timer


def test_the_fastest_path_is_cached_on_disk_and_reused_without_timing_again(gemm_env, monkeypatch):
    calls = []
    monkeypatch.setattr(_gemm, "_time_gemm", _fake_timer(calls))
    assert _gemm.choose(4, 8, 32, op="add") == "linear"
    assert len(calls) == 1 and calls[0][1:] == (4, 8, 32, "add")
    assert _gemm.choose(4, 8, 32, op="add") == "linear"
    assert len(calls) == 1                                   # this process remembers it
    path = _gemm.cache_path()
    assert path.parent == gemm_env and path.name.startswith("gemm-")
    data = json.loads(path.read_text())
    assert data == {"version": _gemm.CACHE_VERSION, "key": _gemm.machine_key(),
                    "candidates": list(_gemm.GEMM_PATHS + _gemm.SEQUENCE_IMPLS),
                    "choices": {f"gemm:add:float32:4x8x32:{NT}": "linear"}}
    _gemm.clear()                                            # as a new process would start
    assert _gemm.choose(4, 8, 32, op="add") == "linear"
    assert len(calls) == 1                                   # read from disk, not timed
    assert _gemm.choose(4, 32, 8, op="mm") == "linear"       # another shape class: timed
    assert len(calls) == 2
    assert set(json.loads(path.read_text())["choices"]) == {f"gemm:add:float32:4x8x32:{NT}",
                                                            f"gemm:mm:float32:4x32x8:{NT}"}


def test_the_kernel_times_each_shape_once(monkeypatch):
    calls = []
    monkeypatch.setattr(_gemm, "_time_gemm", _fake_timer(calls, fastest="mm"))
    for seed in (0, 1):
        args = _inputs(seed)
        H, h, c = K.lstm_sequence(*args, "hard_sigmoid_keras2")
        H.sum().backward()
    # forward (B, U) x (U, 4U) accumulated, backward (B, 4U) x (4U, U): two shape classes
    assert sorted(c[1:] for c in calls) == [(B, U, 4 * U, "add"), (B, 4 * U, U, "mm")]


def test_a_sequence_choice_is_timed_once_and_cached(monkeypatch):
    calls = []

    def timer(impls, batch, features, units, train=True, steps=16, rounds=2):
        calls.append((sorted(impls), batch, features, units, train, steps))
        return {"kernel": 2.0, "torch": 1.0}

    monkeypatch.setattr(_gemm, "_time_sequence", timer)
    layer = MotionLSTM(U, recurrent_activation="sigmoid")
    layer(torch.ones(B, T, F))
    layer(torch.ones(B, T, F))
    # timed on as many frames as the sequence's length class (16 for a short one)
    assert calls == [(["kernel", "torch"], B, F, U, True, _gemm.sequence_steps(T))]
    from motionzoo.models.layers import _fused

    fused = ":fused" if _fused.lstm_pointwise() is not None else ""   # the kernel's own contender
    steps = _gemm.sequence_steps(T)
    assert _gemm.choices() == {f"lstm:train:float32:{B}x{F}x{U}:T{steps}:{NT}{fused}": "torch"}
    with torch.no_grad():
        layer(torch.ones(B, T, F))
    assert calls[-1][-2] is False and len(calls) == 2        # inference is its own class
    layer(torch.ones(B, 40, F))                              # and a longer sequence too
    assert calls[-1][-1] == 64 and len(calls) == 3


def test_the_real_timers_time_every_candidate():
    paths = _gemm.candidates(torch.float32)
    assert {"mm", "linear"} <= set(paths) and "bf16" not in paths
    for op in ("mm", "add"):
        timings = _gemm._time_gemm(paths, 2, 8, 16, torch.float32, op, rounds=1)
        assert set(timings) == set(paths) and all(t > 0 for t in timings.values())
    impls = {"kernel": lambda *a: K.lstm_sequence(*a, "sigmoid"), "torch": R._torch_lstm}
    for train in (True, False):
        timings = _gemm._time_sequence(impls, 2, 3, 4, train, steps=3, rounds=1)
        assert set(timings) == {"kernel", "torch"} and all(t > 0 for t in timings.values())


CURRENT = {"version": _gemm.CACHE_VERSION, "candidates": list(_gemm.GEMM_PATHS + _gemm.SEQUENCE_IMPLS)}


@pytest.mark.parametrize("text", ["{not json", '[1, 2]', json.dumps({**CURRENT}),
                                  json.dumps({**CURRENT, "key": {"cpu": "elsewhere"}, "choices": {}}),
                                  None])
def test_a_corrupt_or_foreign_cache_is_ignored_with_a_warning_and_rewritten(text, monkeypatch):
    calls = []
    monkeypatch.setattr(_gemm, "_time_gemm", _fake_timer(calls))
    path = _gemm.cache_path()
    path.parent.mkdir(parents=True)
    if text is None:   # a known shape class mapped to a path that does not exist
        text = json.dumps({**CURRENT, "key": _gemm.machine_key(),
                           "choices": {f"gemm:mm:float32:4x8x32:{NT}": "turbo"}})
    path.write_text(text)
    with pytest.warns(RuntimeWarning, match="corrupt GEMM choice cache"):
        assert _gemm.choose(4, 8, 32) == "linear"
    assert len(calls) == 1
    assert json.loads(path.read_text())["choices"] == {f"gemm:mm:float32:4x8x32:{NT}": "linear"}


@pytest.mark.parametrize("old", [{"version": 1},
                                 {"version": _gemm.CACHE_VERSION, "candidates": ["mm", "linear"]}],
                         ids=["version-1", "other-candidates"])
def test_a_cache_timed_among_other_candidates_is_timed_again_without_a_warning(old, monkeypatch, recwarn):
    """A cache from before a path existed kept its choice without ever timing the new path."""
    calls = []
    monkeypatch.setattr(_gemm, "_time_gemm", _fake_timer(calls))
    path = _gemm.cache_path()
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps({**old, "key": _gemm.machine_key(),
                                "choices": {f"gemm:mm:float32:4x8x32:{NT}": "mm"}}))
    assert _gemm.choose(4, 8, 32) == "linear"                # timed: the fake timer's fastest
    assert len(calls) == 1
    assert not [w for w in recwarn if "GEMM choice cache" in str(w.message)]
    data = json.loads(path.read_text())
    assert data["candidates"] == CURRENT["candidates"] and data["version"] == _gemm.CACHE_VERSION
    assert data["choices"] == {f"gemm:mm:float32:4x8x32:{NT}": "linear"}


# ------------------------------------------------------------------ overrides and bf16
def test_the_environment_forces_a_path_without_timing(monkeypatch):
    calls = []
    monkeypatch.setattr(_gemm, "_time_gemm", _fake_timer(calls))
    monkeypatch.setenv(_gemm.GEMM_ENV, "mm")
    assert _gemm.choose(4, 8, 32) == "mm"
    assert _gemm.StepGemm(torch.ones(8, 32), 4).path == "mm"
    monkeypatch.setenv(_gemm.GEMM_ENV, "bf16")        # float32 tensors never go through bfloat16
    with pytest.warns(RuntimeWarning, match="MOTIONZOO_GEMM=bf16 is not available"):
        assert _gemm.choose(4, 8, 32) == "mm"
    monkeypatch.setenv(_gemm.GEMM_ENV, "fastest")
    with pytest.raises(ValueError, match=r"\$MOTIONZOO_GEMM must be one of .*got 'fastest'"):
        _gemm.choose(4, 8, 32)
    monkeypatch.setenv(_gemm.SEQUENCE_ENV, "torch")
    assert _gemm.choose_sequence(4, 8, 32, torch.float32, "cpu", {}) == "torch"
    assert calls == [] and not _gemm.cache_path().exists()


def test_bf16_is_a_candidate_only_for_bf16_tensors_on_a_cpu_with_bf16_instructions(monkeypatch):
    for isa in (False, True):
        monkeypatch.setattr(_gemm, "has_bf16_isa", lambda isa=isa: isa)
        assert "bf16" not in _gemm.candidates(torch.float32)
        assert ("bf16" in _gemm.candidates(torch.bfloat16)) is isa
    assert _gemm.candidates(torch.float64) == ("mm",)
    assert _gemm.candidates(torch.float32, "meta") == ("mm",)


@pytest.mark.parametrize("path", ["mm", "packed", "bf16"])
def test_bf16_tensors_on_the_float32_paths_round_a_float32_product(path):
    if path == "packed" and not _gemm.available()["packed"]:
        pytest.skip("no MKL packed GEMM in this torch build")
    g = torch.Generator().manual_seed(6)
    w, x = torch.randn(16, 24, generator=g).bfloat16(), torch.randn(3, 16, generator=g).bfloat16()
    gemm = _gemm.StepGemm(w, 3, path=path)
    assert gemm.cast is (path != "bf16")
    y = gemm(x)
    exact = x.double() @ w.double()
    assert y.dtype == torch.bfloat16 and _rel_err(y, exact) < 2 ** -7   # bfloat16 rounding
    if gemm.cast:   # float32 compute, rounded once
        assert torch.equal(y, (x.float() @ w.float()).bfloat16())


def test_a_path_must_beat_the_default_by_the_margin_to_be_chosen(monkeypatch):
    times = {"mm": 1.0, "linear": 0.99, "packed": 1.2, "onednn": 1.1}   # 1% is timing jitter
    monkeypatch.setattr(_gemm, "_time_gemm", lambda paths, *a: {p: times[p] for p in paths})
    assert _gemm.choose(4, 8, 32) == "mm"
    times["linear"] = 0.9
    assert _gemm.choose(4, 8, 33) == "linear"


# ------------------------------------------------------------------ sequence-level products
def _operand(rows, cols, transposed, seed):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(cols, rows, generator=g).t() if transposed else torch.randn(rows, cols, generator=g)


@pytest.mark.parametrize("path", _gemm.MATMUL_PATHS)
@pytest.mark.parametrize("layout", ["NN", "NT", "TN", "TT"])
def test_every_matmul_path_gives_the_product_to_float32_rounding_in_every_layout(path, layout, monkeypatch):
    if not _gemm.available()[path]:
        pytest.skip(f"{path} is not in this torch build")
    monkeypatch.setenv(_gemm.GEMM_ENV, path)
    a, b = _operand(37, 300, layout[0] == "T", 0), _operand(300, 21, layout[1] == "T", 1)
    bias = torch.linspace(-1, 1, 21)
    assert _gemm._layout(a) + _gemm._layout(b) == layout
    ref = a.double() @ b.double()
    assert _rel_err(_gemm.matmul(a, b), ref) < TOL
    assert _rel_err(_gemm.matmul(a, b, bias), ref + bias.double()) < TOL
    out = torch.ones(37, 21)
    assert _gemm.addmm_(out, a, b) is out and _rel_err(out, ref + 1) < TOL
    assert _gemm.choose_matmul(37, 300, 21, layout) == path


@pytest.mark.parametrize("fused", [True, False])
def test_contiguous_copies_transposed_views_exactly_and_leaves_others_to_torch(fused, monkeypatch):
    from motionzoo.models.layers import _fused

    if not fused:
        monkeypatch.setattr(_fused, "lstm_pointwise", lambda: None)
    a = torch.randn(70, 45)
    assert _gemm.contiguous(a) is a
    for view in (a.t(), a[:, 3:40].t(), a.double().t(), a.view(70, 5, 9).transpose(1, 2)):
        out = _gemm.contiguous(view)
        assert out.is_contiguous() and out.dtype == view.dtype and torch.equal(out, view)
    w = torch.randn(5, 8, requires_grad=True)   # recorded by autograd: torch's differentiable copy
    _gemm.contiguous(w.t()).sum().backward()
    assert torch.equal(w.grad, torch.ones(5, 8))


@pytest.mark.parametrize("fused", [True, False])
def test_the_weight_gradient_carries_the_bias_gradient_to_float32_rounding(fused, monkeypatch):
    from motionzoo.models.layers import _fused

    if not fused:
        monkeypatch.setattr(_fused, "lstm_pointwise", lambda: None)
    g = torch.Generator().manual_seed(2)
    x, dz = torch.randn(301, 37, generator=g), torch.randn(301, 52, generator=g)
    dw, db = _gemm.weight_gradient(x, dz, bias=True)
    assert dw.shape == (37, 52) and db.shape == (52,)
    assert _rel_err(dw, x.double().t() @ dz.double()) < TOL
    assert _rel_err(db, dz.double().sum(0)) < TOL
    dw_alone, none = _gemm.weight_gradient(x, dz)
    assert none is None and _rel_err(dw_alone, dw) < TOL


def test_a_matmul_choice_is_timed_once_per_shape_and_layout_and_cached(gemm_env, monkeypatch):
    calls = []

    def timer(paths, M, K_, N, layout, rounds=3):
        calls.append((paths, M, K_, N, layout))
        return {"mm": 2.0, "onednn": 1.0}

    monkeypatch.setattr(_gemm, "_time_matmul", timer)
    monkeypatch.setattr(_gemm, "available", lambda: {"packed": False, "mm": True, "linear": True,
                                                     "onednn": True})
    a, b = torch.ones(6, 4), torch.ones(4, 5)
    for _ in range(2):
        assert _gemm.choose_matmul(6, 4, 5, "NN") == "onednn"
        assert _gemm.choose_matmul(6, 4, 5, "TN") == "onednn"
    assert [c[-1] for c in calls] == ["NN", "TN"] and calls[0][:4] == (("mm", "onednn"), 6, 4, 5)
    cached = json.loads(_gemm.cache_path().read_text())["choices"]
    assert cached == {f"matmul:NN:float32:6x4x5:{NT}": "onednn", f"matmul:TN:float32:6x4x5:{NT}": "onednn"}
    _gemm.clear()                                    # a new process reads the disk instead of timing
    assert _gemm.choose_matmul(6, 4, 5, "NN") == "onednn" and len(calls) == 2
    # neither a strided operand, nor float64, nor a forced path is timed
    strided = torch.ones(6, 8)[:, ::2]
    assert _gemm._layout(strided) == "S" and torch.equal(_gemm.matmul(strided, b), strided @ b)
    assert _gemm.choose_matmul(6, 4, 5, "NN", torch.float64) == "mm"
    monkeypatch.setenv(_gemm.GEMM_ENV, "packed")
    assert _gemm.choose_matmul(9, 4, 5, "NN") == "mm"
    assert torch.equal(_gemm.matmul(a, b), a @ b) and len(calls) == 2


def test_the_real_matmul_timer_and_rates_cover_every_path():
    paths = _gemm.MATMUL_PATHS if _gemm.available()["onednn"] else ("mm",)
    for layout in ("NN", "TN", "NT", "TT"):
        timings = _gemm._time_matmul(paths, 8, 16, 32, layout, rounds=1)
        assert set(timings) == set(paths) and all(t > 0 for t in timings.values())
    rates = _gemm.matmul_rates(32, 32, 32, reps=1)
    assert set(rates) == set(paths) and all(r > 0 for r in rates.values())


def test_a_sequence_choice_is_timed_on_its_length_class():
    assert [_gemm.sequence_steps(n) for n in (1, 16, 17, 32, 33, 60, 200)] == [16, 16, 32, 32, 64, 64, 64]
