"""FrameStepper: a model's step on raw torch weights must equal MotionModel.step."""
import keras
import numpy as np
import pytest
import torch

import motionzoo
from motionzoo import synthesis
from motionzoo.models.stepper import FrameStepper


def _model(name, **overrides):
    keras.utils.set_random_seed(3)
    model = motionzoo.build(name, input_dim=9, **overrides)
    # non-zero biases, so bias handling (and GRU's two bias rows) is exercised
    for w in model.weights:
        if "bias" in w.path:
            w.assign(np.random.default_rng(1).normal(0, 0.3, w.shape).astype("float32"))
    return model


CASES = [
    ("lstm3_small", {"units": 12}),
    ("lstm1_small", {"units": 7}),
    ("gru3", {"units": 10}),
    ("lstm3_residual", {"units": 8}),
    ("lstm3_long_small", {"units": 6}),
]


@pytest.mark.parametrize("name,overrides", CASES, ids=[c[0] for c in CASES])
def test_stepper_equals_model_step(name, overrides):
    model = _model(name, **overrides)
    batch = 5
    stepper = FrameStepper.from_model(model, batch)
    assert stepper is not None
    rng = np.random.default_rng(0)
    states = model.get_initial_state(batch)
    # start from non-zero states: run a few real steps first
    for _ in range(3):
        _, states = model.step(rng.normal(size=(batch, 9)).astype("float32"), states)
    stepper.set_states(states)
    frame = torch.tensor(rng.normal(size=(batch, 9)), dtype=torch.float32)
    ref_frame = frame
    for t in range(25):
        y_ref, states = model.step(ref_frame, states)
        y = stepper(frame)
        np.testing.assert_allclose(keras.ops.convert_to_numpy(y), keras.ops.convert_to_numpy(y_ref),
                                   rtol=1e-5, atol=1e-5, err_msg=f"frame {t}")
        frame, ref_frame = y, y_ref  # feed back, as generation does
    for got, want in zip(stepper.states(), states):
        np.testing.assert_allclose(got.numpy(), keras.ops.convert_to_numpy(want), rtol=1e-5, atol=1e-5)


def test_stepper_refuses_models_it_cannot_run_exactly():
    assert FrameStepper.from_model(motionzoo.build("zero_velocity", input_dim=9), 2) is None
    relu = motionzoo.build("lstm1_small", input_dim=9, units=4)
    relu.recurrent_layers[0].cell.activation = keras.activations.relu
    assert FrameStepper.from_model(relu, 2) is None
    assert FrameStepper.from_model(object(), 2) is None


def test_stepper_checks_the_frame_shape():
    stepper = FrameStepper.from_model(_model("lstm1_small", units=4), 3)
    stepper.set_states(stepper.states())
    with pytest.raises(ValueError, match=r"expected a frame of shape \(3, 9\), got \(2, 9\)"):
        stepper(torch.zeros(2, 9))
    with pytest.raises(ValueError, match="expected 2 state tensors, got 1"):
        stepper.set_states([torch.zeros(3, 4)])


def test_generate_with_and_without_the_stepper_agree(monkeypatch):
    model = _model("lstm3_small", units=12)
    seed = np.random.default_rng(2).normal(size=(4, 15, 9)).astype("float32")
    fast = motionzoo.generate(model, seed, 40, mode="stateful", verbose=0)
    monkeypatch.setattr(synthesis.FrameStepper, "from_model", classmethod(lambda cls, *a, **k: None))
    slow = motionzoo.generate(model, seed, 40, mode="stateful", verbose=0)
    np.testing.assert_allclose(fast, slow, rtol=1e-4, atol=1e-5)
    window = motionzoo.generate(model, seed, 3, mode="window", verbose=0)
    np.testing.assert_allclose(fast[:, :1], window[:, :1], rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("path", ["packed", "mm", "linear", "onednn"])
def test_each_cpu_gemm_gives_the_same_frames(monkeypatch, path):
    from motionzoo.models.layers import _gemm

    if not _gemm.available()[path]:
        pytest.skip(f"torch built without the {path} GEMM")
    monkeypatch.setenv(_gemm.GEMM_ENV, path)   # the per-machine choice, forced
    model = _model("lstm3_small", units=12)
    stepper = FrameStepper.from_model(model, 4)
    assert {layer.linear.mode for layer in stepper.layers} == {path}
    states = model.get_initial_state(4)
    stepper.set_states(states)
    frame = torch.tensor(np.random.default_rng(5).normal(size=(4, 9)), dtype=torch.float32)
    for _ in range(10):
        want, states = model.step(frame, states)
        got = stepper(frame)
        np.testing.assert_allclose(got.numpy(), keras.ops.convert_to_numpy(want), rtol=1e-5, atol=1e-5)
        frame = got


@pytest.mark.parametrize("path", ["packed", "mm", "linear", "onednn"])
@pytest.mark.parametrize("name", ["lstm3_small", "lstm3_long_small"])   # hard sigmoid, sigmoid gates
def test_the_fused_frame_gives_the_python_layers_bits_on_every_path(monkeypatch, path, name):
    """The LSTM layers of a frame in one call of the fused extension: the same frames and states,
    bit for bit, as the layers stepped from Python."""
    from motionzoo.models.layers import _fused, _gemm

    if not _gemm.available()[path] or _fused.lstm_pointwise() is None:
        pytest.skip(f"{path} or the fused extension is not available here")
    monkeypatch.setenv(_gemm.GEMM_ENV, path)
    model = _model(name, units=12)
    runs = []
    for native in (True, False):
        stepper = FrameStepper.from_model(model, 4)
        if not native:
            stepper._native = None
        stepper.set_states(model.get_initial_state(4))
        frame = torch.tensor(np.random.default_rng(5).normal(size=(4, 9)), dtype=torch.float32)
        frames = []
        for _ in range(6):
            frame = stepper(frame).clone()
            frames.append(frame)
        assert (stepper._native is not None) == native
        runs.append(frames + [s for s in stepper.states()])
    for a, b in zip(*runs):
        assert torch.equal(a, b)
