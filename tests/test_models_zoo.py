"""Every zoo entry: step == call, save/load round trip, a short training run that learns."""
from __future__ import annotations

import subprocess
import sys
import warnings

import keras
import numpy as np
import pytest

from motionzoo.conventions import Conventions
from motionzoo.models import MotionModel, build, list_models, model_config

# next-frame models only: classifier_gru reads windows into labels (tests/test_classifier.py)
ENTRIES = [n for n in list_models() if model_config(n)["builder"] != "classifier_gru"]
D = 12  # 4 joints


class StandInSkeleton:
    """What the zoo needs of a Skeleton: names, parents, offsets."""

    def __init__(self):
        self.names = ["hips", "spine", "head", "leg"]
        self.parents = np.array([-1, 0, 1, 0])
        self.offsets = np.array([[0, 0, 0], [0, 1.0, 0], [0, 0.8, 0], [0.3, -0.9, 0]])


def small(name: str, units: int = 8, **kwargs) -> MotionModel:
    """The entry with few units (the zoo's settings otherwise)."""
    over = {"units": units} if "units" in model_config(name)["architecture"] else {}
    skeleton = StandInSkeleton() if name == "lstm3_fk" else None
    return build(name, input_dim=D, skeleton=skeleton, **over, **kwargs)


def motion_windows(n: int = 64, T: int = 12, seed: int = 0):
    """Smooth synthetic motion: per-feature sinusoids plus a slow random walk."""
    rng = np.random.default_rng(seed)
    t = np.arange(T + 1)[None, :, None]
    freq, phase = rng.uniform(0.2, 0.5, (n, 1, D)), rng.uniform(0, 2 * np.pi, (n, 1, D))
    walk = np.cumsum(rng.normal(0, 0.05, (n, T + 1, D)), axis=1)
    x = (np.sin(freq * t + phase) + walk).astype("float32")
    return x[:, :T], x[:, T], x[:, 1:]


def inputs(model, x):
    """What the model takes: the frames, with one label row per sequence when it is conditioned."""
    if not model.conditioned:
        return x
    return {"frames": x, "labels": model.conditioning.ids({"content": "walk", "style": "old"}, len(x))}


def step_kwargs(model, n):
    if not model.conditioned:
        return {}
    return {"condition": model.label_condition(inputs(model, np.zeros((n, 1, D)))["labels"])}


def predict(model, x):
    return keras.ops.convert_to_numpy(model(inputs(model, x)))


@pytest.mark.parametrize("name", ENTRIES)
def test_step_by_step_equals_call(name):
    keras.utils.set_random_seed(1)
    model = small(name)
    x, _, _ = motion_windows(n=3, T=9)
    full = predict(model, x)
    states = model.get_initial_state(3)
    steps = []
    for t in range(x.shape[1]):
        frame, states = model.step(keras.ops.convert_to_tensor(x[:, t]), states, **step_kwargs(model, 3))
        steps.append(keras.ops.convert_to_numpy(frame))
    if model.output_mode == "sequence":
        assert full.shape == x.shape
        np.testing.assert_allclose(np.stack(steps, axis=1), full, atol=1e-5)
    else:
        assert full.shape == (3, D)
        np.testing.assert_allclose(steps[-1], full, atol=1e-5)


@pytest.mark.parametrize("name", ENTRIES)
def test_save_and_load_gives_identical_predictions(name, tmp_path):
    keras.utils.set_random_seed(2)
    model = small(name)
    x, _, _ = motion_windows(n=4, T=7)
    path = tmp_path / f"{name}.keras"
    model.save(path)
    loaded = keras.saving.load_model(path)  # no custom_objects
    assert type(loaded) is MotionModel and loaded.name == name
    np.testing.assert_array_equal(predict(loaded, x), predict(model, x))
    assert loaded.output_mode == model.output_mode and loaded.residual == model.residual
    assert loaded.zoo_config == model.zoo_config
    assert loaded.window == model.zoo_config["data"]["window"] == model.window
    assert loaded.count_params() == model.count_params()
    # the generation interface survives loading
    frame, _ = loaded.step(keras.ops.convert_to_tensor(x[:, 0]), loaded.get_initial_state(4),
                           **step_kwargs(loaded, 4))
    assert tuple(frame.shape) == (4, D)


@pytest.mark.slow
def test_load_in_a_fresh_process_needs_no_custom_objects(tmp_path):
    model = small("lstm3_fk")
    x, _, _ = motion_windows(n=2, T=5)
    model.save(tmp_path / "fk.keras")
    np.save(tmp_path / "x.npy", x)
    code = (
        "import sys, numpy as np, motionzoo.models, keras\n"
        f"m = keras.saving.load_model({str(tmp_path / 'fk.keras')!r})\n"
        f"np.save({str(tmp_path / 'y.npy')!r}, keras.ops.convert_to_numpy(m(np.load("
        f"{str(tmp_path / 'x.npy')!r}))))\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=120)
    np.testing.assert_array_equal(np.load(tmp_path / "y.npy"), predict(model, x))


def training_loss(model, x, y) -> float:
    """What ``fit`` minimises on (x, y): the compiled loss, plus the bone term where the entry
    has one (``evaluate`` reports the compiled loss alone)."""
    x, y = keras.ops.convert_to_tensor(x), keras.ops.convert_to_tensor(y)
    fed = inputs(model, x)
    return float(keras.ops.convert_to_numpy(model.compute_loss(fed, y, model(fed), training=True)))


@pytest.mark.parametrize("name", [n for n in ENTRIES if n != "zero_velocity"])
def test_short_training_run_lowers_the_loss(name):
    keras.utils.set_random_seed(3)
    model = small(name, units=16, learning_rate=0.01)  # a higher rate: few steps
    x, y_next, y_seq = motion_windows(n=48, T=10)
    y = y_seq if model.output_mode == "sequence" else y_next
    if model.training_scheme.bone_loss > 0:
        # the bone term reads the skeleton (raw units here); on these non-rigid stand-in links
        # it pulls against the MSE, so what must fall is the sum fit minimises
        model.conventions = Conventions(skeleton=StandInSkeleton(), fps=30, window=10)
        measure = lambda: training_loss(model, x, y)   # noqa: E731
    else:
        measure = lambda: model.evaluate(inputs(model, x), y, batch_size=64, verbose=0)   # noqa: E731
    before = measure()
    # lstm3_residual starts at the zero-velocity loss (zero-initialised head): give it longer
    epochs = 24 if name == "lstm3_residual" else 8
    history = model.fit(inputs(model, x), y, batch_size=16, epochs=epochs, verbose=0)
    after = measure()
    assert np.isfinite(history.history["loss"]).all()
    assert after < 0.9 * before, (before, after)


def test_zero_velocity_repeats_the_last_frame_and_fit_changes_nothing():
    model = small("zero_velocity")
    assert model.count_params() == 0 and model.trainable_weights == []
    x, y, _ = motion_windows(n=8, T=5)
    np.testing.assert_array_equal(predict(model, x), x[:, -1])
    before = model.evaluate(x, y, verbose=0)
    np.testing.assert_allclose(before, np.mean((x[:, -1] - y) ** 2), rtol=1e-5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Keras: "no trainable weights"
        model.fit(x, y, epochs=1, batch_size=4, verbose=0)
    assert model.evaluate(x, y, verbose=0) == pytest.approx(before)


def test_residual_predicts_the_change_from_the_last_frame():
    model = small("lstm3_residual")
    assert model.residual
    head = model.head_layers[0]
    head.set_weights([np.zeros_like(w) for w in head.get_weights()])
    x, _, _ = motion_windows(n=3, T=6)
    np.testing.assert_array_equal(predict(model, x), x[:, -1])  # zero change: the last frame
    head.set_weights([np.zeros_like(head.get_weights()[0]), np.full(D, 0.5, "float32")])
    np.testing.assert_allclose(predict(model, x), x[:, -1] + 0.5, atol=1e-6)


def test_sequence_entry_returns_every_step_and_trains_on_sequence_targets():
    model = small("lstm3_seq")
    assert model.output_mode == "sequence"
    assert all(layer.return_sequences for layer in model.recurrent_layers)
    assert model.zoo_config["data"]["targets"] == "sequence"


def test_gru3_is_a_gru_stack_with_the_paper_settings():
    from motionzoo.models import MotionGRU

    model = small("gru3")
    assert [type(layer) for layer in model.recurrent_layers] == [MotionGRU] * 3
    cfg = model.recurrent_layers[0].get_config()
    assert cfg["kernel_initializer"]["class_name"] == "Orthogonal"
    assert cfg["recurrent_initializer"]["class_name"] == "GlorotNormal"


def test_residual_entry_starts_as_the_zero_velocity_baseline():
    model = small("lstm3_residual", units=8)
    x, _, _ = motion_windows(n=4, T=6)
    np.testing.assert_array_equal(predict(model, x), x[:, -1])
