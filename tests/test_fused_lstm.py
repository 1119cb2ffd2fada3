"""The fused pointwise LSTM step (motionzoo.models.layers._fused): the same results as the
unfused ops, for both kernels and both gate kinds, and the switches that turn it off."""
from __future__ import annotations

import shutil

import numpy as np
import pytest
import torch

from motionzoo.models.layers import _feedback, _fused, _rnn_kernels

T, B, F, U = 7, 5, 6, 13   # U not a multiple of the vector width: the scalar tail runs too


def _can_build() -> bool:
    from torch.utils import cpp_extension

    return (torch.backends.cpu.get_cpu_capability() in _fused.ISA_FLAGS and shutil.which("c++") is not None
            and cpp_extension.is_ninja_available())


needs_build = pytest.mark.skipif(not _can_build(),
                                 reason="no C++ compiler / ninja, or an ISA without a build")


@pytest.fixture
def fused_switch(monkeypatch):
    """set(True/False): the layers take / skip the fused op from now on."""
    def set_(on: bool) -> None:
        monkeypatch.setenv(_fused.ENV, "1" if on else "0")
        _fused.lstm_pointwise.cache_clear()

    yield set_
    _fused.lstm_pointwise.cache_clear()


def _weights(dtype=torch.float32):
    g = torch.Generator().manual_seed(1)
    shapes = {"x": (T, B, F), "h0": (B, U), "c0": (B, U), "W": (F, 4 * U), "U": (U, 4 * U), "b": (4 * U,)}
    return {k: (torch.randn(*s, generator=g, dtype=dtype) * (2.0 if k != "x" else 1.0)).requires_grad_()
            for k, s in shapes.items()}


def _sequence(w, gate):
    H, h, c = _rnn_kernels.lstm_sequence(w["x"], w["h0"], w["c0"], w["W"], w["U"], w["b"], gate)
    (H.sin().sum() + h.cos().sum() + (0.3 * c).sum()).backward()
    return [H, h, c] + [w[k].grad for k in ("x", "h0", "c0", "W", "U", "b")]


def _feedback_unroll(w, gate):
    unroll = _feedback.FeedbackLSTM(w["W"], w["U"], w["b"], gate, steps=T, batch=B)
    h, c, hs = w["h0"], w["c0"], []
    for t in range(T):
        h, c = unroll.step(w["x"][t], h, c)
        hs.append(h)
    H = torch.stack(hs)
    # only the first 5 frames reach the loss through h: later steps see dh None (dc only)
    (H[:5].sin().sum() + (0.3 * c).sum()).backward()
    return [H, c] + [w[k].grad for k in ("x", "h0", "c0", "W", "U", "b")]


@needs_build
@pytest.mark.parametrize("gate", ["sigmoid", "hard_sigmoid_keras2"])
@pytest.mark.parametrize("run", [_sequence, _feedback_unroll], ids=["sequence", "feedback"])
def test_fused_step_gives_the_unfused_results_to_float32_rounding(fused_switch, gate, run):
    fused_switch(True)
    assert _fused.lstm_pointwise() is not None
    fused = run(_weights(), gate)
    fused_switch(False)
    assert _fused.lstm_pointwise() is None
    plain = run(_weights(), gate)
    for a, b in zip(fused, plain):
        a, b = a.detach(), b.detach()
        assert a.dtype == torch.float32
        # float32 roundings apart (Sleef exp / tanh in the tail, another product order), grown
        # over 7 chained steps: 3e-6 relative at most here
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-5 * float(b.abs().max()))
        assert not torch.equal(a, torch.zeros_like(a))


@needs_build
def test_the_fused_tanh_is_within_two_ulp_of_the_exact_one_everywhere(fused_switch):
    fused_switch(True)
    ops = _fused.lstm_pointwise()
    # every 5th float32 from 1e-9 to 12 (both branches, the switch at 0.55, the saturation)
    bits = np.arange(np.float32(1e-9).view(np.int32), np.float32(12.0).view(np.int32), 5, dtype=np.int32)
    x = np.concatenate([bits.view(np.float32), -bits[::97].view(np.float32)])
    got = ops.tanh(torch.from_numpy(x)).numpy().astype(np.float64)
    exact = np.tanh(x.astype(np.float64))
    ulps = np.abs(got - exact) / np.spacing(np.abs(exact).astype(np.float32)).astype(np.float64)
    assert ulps.max() <= 2.0 and ulps.mean() < 0.25
    special = ops.tanh(torch.tensor([0.0, float("inf"), -float("inf"), 100.0, -100.0, 1e-30, float("nan")]))
    assert special[:6].tolist() == [0.0, 1.0, -1.0, 1.0, -1.0, pytest.approx(1e-30, rel=1e-6)]
    assert torch.isnan(special[6])


@needs_build
def test_the_cell_adds_a_bias_row_by_row_as_the_pre_activations_would(fused_switch):
    """A (B, 4U) bias is the step product of a GEMM that cannot add in place: the same results,
    bit for bit, as adding it to the pre-activations first."""
    fused_switch(True)
    ops = _fused.lstm_pointwise()
    g = torch.Generator().manual_seed(3)
    z, extra = torch.randn(B, 4 * U, generator=g), torch.randn(B, 4 * U, generator=g)
    c = torch.randn(B, U, generator=g)
    outs = []
    for pre, bias in ((z + extra, None), (z.clone(), extra)):
        h, cn, tc = (torch.empty(B, U) for _ in range(3))
        ops.cell_forward(pre, c, bias, h, cn, tc, 3 * U, 2 * U, _fused.GATE_CODES["sigmoid"])
        outs.append((pre, h, cn, tc))
    for a, b in zip(*outs):
        assert torch.equal(a, b)
    with pytest.raises(RuntimeError, match=r"bias must be float32 \(4U,\) or \(B, 4U\)"):
        ops.cell_forward(z, c, extra[:2], *(torch.empty(B, U) for _ in range(3)), 3 * U, 2 * U, 0)
    with pytest.raises(RuntimeError, match=r"bias must be float32 \(4U,\) or \(B, 4U\)"):
        ops.cell_forward(z, c, torch.zeros(8 * U), *(torch.empty(B, U) for _ in range(3)), 3 * U, 2 * U, 0)


@needs_build
@pytest.mark.parametrize("rows, cols", [(1, 1), (3, 5), (16, 16), (17, 33), (64, 1024), (3840, 66), (0, 7)])
def test_the_fused_transpose_is_torchs_copy_bit_for_bit_with_rows_of_ones_below(fused_switch, rows, cols):
    """Tiles of 16 and blocks of 64 with every kind of edge, a source with a row stride larger than
    its width (a column slice), and the ``ones`` rows of the weight-and-bias product."""
    fused_switch(True)
    ops = _fused.lstm_pointwise()
    g = torch.Generator().manual_seed(4)
    wide = torch.randn(rows, cols + 9, generator=g)
    for src in (wide[:, :cols].contiguous(), wide[:, 4:4 + cols]):
        out = ops.transpose(src)
        assert out.is_contiguous() and torch.equal(out, src.t().contiguous())
        both = ops.transpose(src, 2)
        assert both.shape == (cols + 2, rows) and torch.equal(both[:cols], out)
        assert torch.equal(both[cols:], torch.ones(2, rows))
    with pytest.raises(RuntimeError, match="ones must be >= 0"):
        ops.transpose(wide, -1)
    with pytest.raises(RuntimeError, match="2-D float32 CPU tensor with unit stride"):
        ops.transpose(wide.t())


@needs_build
def test_float64_and_a_switched_off_op_run_the_unfused_ops(fused_switch):
    fused_switch(True)
    x = torch.zeros(2, 8, dtype=torch.float64)
    assert _fused.usable(x) is None                      # float64: the exact reference path
    assert _fused.usable(x.float()) is not None
    fused_switch(False)
    assert _fused.usable(x.float()) is None


def test_the_switch_refuses_other_values(monkeypatch, fused_switch):
    monkeypatch.setenv(_fused.ENV, "yes")
    _fused.lstm_pointwise.cache_clear()          # the fixture clears it again afterwards
    with pytest.raises(ValueError, match="MOTIONZOO_FUSED must be 0 .off., 1 .on; a failed build is an "
                                         "error. or auto; found 'yes'"):
        _fused.lstm_pointwise()


@pytest.mark.parametrize("setting", ["auto", "1"])
def test_a_failed_build_warns_and_falls_back_or_raises_when_asked(setting, monkeypatch, tmp_path,
                                                                   fused_switch):
    monkeypatch.setenv("CXX", str(tmp_path / "no-such-compiler"))
    monkeypatch.setattr(torch.backends.cpu, "get_cpu_capability", lambda: "AVX2")
    monkeypatch.setenv(_fused.ENV, setting)
    _fused.lstm_pointwise.cache_clear()
    if setting == "auto":
        with pytest.warns(RuntimeWarning, match="unfused pointwise ops: no C\\+\\+ compiler"):
            assert _fused.lstm_pointwise() is None
    else:
        with pytest.raises(RuntimeError, match="MOTIONZOO_FUSED=1 but the fused LSTM step cannot be "
                                               "used: no C\\+\\+ compiler"):
            _fused.lstm_pointwise()


def test_the_build_directory_is_keyed_by_isa_torch_and_source(monkeypatch, tmp_path):
    monkeypatch.setenv("MOTIONZOO_CACHE_DIR", str(tmp_path))
    a, b = _fused.build_directory("AVX2"), _fused.build_directory("AVX512")
    assert a.parent == tmp_path / "extensions" and a != b
    assert a.name.startswith("lstm_pointwise-avx2-") and b.name.startswith("lstm_pointwise-avx512-")


@needs_build
def test_a_finished_build_is_imported_from_its_ready_mark_and_a_bad_mark_is_ignored(fused_switch, tmp_path):
    fused_switch(True)
    module = _fused.lstm_pointwise()
    directory = _fused.build_directory(torch.backends.cpu.get_cpu_capability())
    from pathlib import Path

    assert (directory / _fused.READY).read_text().strip() == Path(module.__file__).name
    again = _fused._import_built(directory)
    assert again is not None and Path(again.__file__) == Path(module.__file__)
    (tmp_path / _fused.READY).write_text("../elsewhere.so\n")          # not a library of this build
    assert _fused._import_built(tmp_path) is None
    (tmp_path / _fused.READY).unlink()
    assert _fused._import_built(tmp_path) is None             # a build still in progress


@needs_build
def test_a_build_others_can_write_is_not_imported(fused_switch, tmp_path):
    """The build is code: a library, mark or directory writable by others is refused."""
    import shutil as sh

    fused_switch(True)
    assert _fused.lstm_pointwise() is not None
    built = _fused.build_directory(torch.backends.cpu.get_cpu_capability())
    copy = tmp_path / "build"
    sh.copytree(built, copy)
    copy.chmod(0o700)
    assert _fused._import_built(copy) is not None                     # private: imported
    library = copy / (copy / _fused.READY).read_text().strip()
    library.chmod(0o666)
    with pytest.raises(PermissionError, match="writable by others; the fused LSTM step is not imported"):
        _fused._import_built(copy)
    library.chmod(0o755)
    copy.chmod(0o777)
    with pytest.raises(PermissionError, match="is not owned by this user or is writable by others"):
        _fused._import_built(copy)
