"""Stochastic output heads: more than one answer per seed (issue 19 section 2)."""
from __future__ import annotations

import math

import keras
import numpy as np
import pytest
import torch

import motionzoo
from motionzoo.bvh import Skeleton
from motionzoo.conventions import Conventions
from motionzoo.data import Normalizer
from motionzoo.models import ConfigError, MotionModel, model_config
from motionzoo.models.heads import LOG_VAR_RANGE, GaussianHead, MixtureDensityHead, make_generator
from motionzoo.models.layers import MotionLSTM

X = np.sin(np.arange(2 * 7 * 6, dtype="float32").reshape(2, 7, 6) / 5.0)


def _np(t):
    return keras.ops.convert_to_numpy(t).astype("float64")


def _gauss_nll(y, mu, lv):
    """Closed form, per value: mean over frames of 0.5 * sum_d (log 2pi + lv + (y-mu)^2 / e^lv) / D."""
    per = 0.5 * np.sum(np.log(2 * np.pi) + lv + (y - mu) ** 2 / np.exp(lv), axis=-1)
    return float(np.mean(per) / y.shape[-1])


def _mdn_nll(y, logits, mu, lv):
    log_pi = logits - np.log(np.sum(np.exp(logits), axis=-1, keepdims=True))
    comp = -0.5 * np.sum(np.log(2 * np.pi) + lv + (y[..., None, :] - mu) ** 2 / np.exp(lv), axis=-1)
    a = log_pi + comp
    peak = a.max(axis=-1, keepdims=True)
    loglik = peak[..., 0] + np.log(np.sum(np.exp(a - peak), axis=-1))
    return float(-np.mean(loglik) / y.shape[-1])


def test_gaussian_nll_is_the_closed_form():
    rng = np.random.default_rng(0)
    mu, lv, y = rng.normal(size=(5, 3)), rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    params = torch.tensor(np.concatenate([mu, lv], -1), dtype=torch.float32)
    head = GaussianHead(3)
    assert float(head.nll(torch.tensor(y, dtype=torch.float32), params)) == pytest.approx(
        _gauss_nll(y, mu, lv), rel=1e-5)
    np.testing.assert_allclose(_np(head.frame(params)), mu, rtol=1e-6)


def test_mdn_nll_is_the_closed_form_through_logsumexp():
    rng = np.random.default_rng(1)
    K, D = 3, 4
    logits, mu, lv = rng.normal(size=(6, K)), rng.normal(size=(6, K, D)), rng.normal(size=(6, K, D))
    y = rng.normal(size=(6, D))
    params = torch.tensor(np.concatenate([logits, mu.reshape(6, -1), lv.reshape(6, -1)], -1),
                          dtype=torch.float32)
    head = MixtureDensityHead(D, mixtures=K)
    assert float(head.nll(torch.tensor(y, dtype=torch.float32), params)) == pytest.approx(
        _mdn_nll(y, logits, mu, lv), rel=1e-5)
    # the deterministic frame is the mean of the most likely component
    best = logits.argmax(-1)
    np.testing.assert_allclose(_np(head.frame(params)), mu[np.arange(6), best], rtol=1e-6)
    # one component is the Gaussian
    one = MixtureDensityHead(D, mixtures=1)
    p1 = torch.tensor(np.concatenate([logits[:, :1], mu[:, 0], lv[:, 0]], -1), dtype=torch.float32)
    assert float(one.nll(torch.tensor(y, dtype=torch.float32), p1)) == pytest.approx(
        _gauss_nll(y, mu[:, 0], lv[:, 0]), rel=1e-5)


def test_extreme_log_variances_are_clamped_so_the_loss_stays_finite():
    params = torch.tensor([[0.0, 0.0, -1e4, 1e4]], requires_grad=True)
    y = torch.tensor([[1e3, -1e3]])
    loss = GaussianHead(2).nll(y, params)
    loss.backward()
    lv = np.array(LOG_VAR_RANGE)
    want = _gauss_nll(y.numpy().astype("float64"), np.zeros(2), lv)
    assert float(loss.detach()) == pytest.approx(want, rel=1e-5)
    assert torch.isfinite(params.grad).all()
    mdn = MixtureDensityHead(2, mixtures=2)
    far = torch.tensor([[80.0, -80.0, 0, 0, 0, 0] + [-1e4] * 4])
    assert math.isfinite(float(mdn.nll(y, far)))


def _seq_model(head, residual=False):
    keras.utils.set_random_seed(0)
    model = MotionModel([MotionLSTM(8, return_sequences=True)], [head], output_mode="sequence",
                        residual=residual, input_dim=6)
    model.compile(optimizer=keras.optimizers.Adam(0.01), loss="mse")
    return model


@pytest.mark.parametrize("head", [GaussianHead(6), MixtureDensityHead(6, mixtures=3)],
                         ids=["gaussian", "mdn"])
def test_the_model_loss_is_the_heads_nll_and_the_output_a_frame(head):
    model = _seq_model(head)
    x, y = torch.tensor(X), torch.tensor(np.roll(X, -1, axis=1))
    pred = model(x)
    assert tuple(pred.shape) == (2, 7, 6)                       # a frame per step, as before
    params = model.distribution(x)
    np.testing.assert_allclose(_np(pred), _np(head.frame(params)), atol=1e-7)
    want = float(head.nll(y, params))
    assert float(model.compute_loss(x, y, pred, training=True)) == pytest.approx(want, rel=1e-6)
    # a y_pred from elsewhere: its parameters are computed again
    assert float(model.compute_loss(x, y, pred + 0, training=False)) == pytest.approx(want, rel=1e-6)
    assert model.evaluate(X, np.roll(X, -1, axis=1), verbose=0) == pytest.approx(want, rel=1e-5)


def test_a_residual_head_adds_the_input_frame_to_every_mean():
    for head in (GaussianHead(6), MixtureDensityHead(6, mixtures=2)):
        plain, res = _seq_model(head), _seq_model(type(head).from_config(head.get_config()), residual=True)
        res.set_weights(plain.get_weights())
        np.testing.assert_allclose(_np(res(X)), _np(plain(X)) + X, atol=1e-6)


# Outputs of these entries before stochastic heads existed (main at b0c93dc, same script):
# sum, sum of |y| of model(X) and the sum of 3 stateful generated frames, seed 0, units=5.
BEFORE = {"lstm3_small": (0.019857052713632584, 0.031168146058917046, 0.059382837265729904),
          "lstm3_long_small": (-0.0493437759578228, 0.18532517552375793, 0.038888219743967056),
          "lstm3_residual": (3.4279894828796387, 7.9653730392456055, 10.283967018127441),
          "gru3": (-0.07644801586866379, 0.29900655150413513, -0.13108035922050476)}


@pytest.mark.parametrize("name", sorted(BEFORE))
def test_deterministic_entries_give_the_output_they_gave_before(name):
    keras.utils.set_random_seed(0)
    model = motionzoo.build(name, input_dim=6, units=5, compile=False)
    y = _np(model(X))
    g = motionzoo.generate(model, X, 3, mode="stateful")
    got = (float(y.sum()), float(np.abs(y).sum()), float(g.sum()))
    np.testing.assert_allclose(got, BEFORE[name], rtol=1e-5, atol=1e-7)
    assert model.output_distribution is None
    assert type(model.head_layers[0]) is keras.layers.Dense
    assert sorted(model.get_config()) == ['conventions', 'dtype', 'head', 'input_dim', 'name',
                                          'output_mode', 'recurrent', 'residual', 'trainable',
                                          'training_scheme', 'window', 'zoo_config']


def test_no_existing_entry_config_names_a_head():
    for name in motionzoo.list_models():
        if name not in ("lstm3_long_small_gauss", "lstm3_long_small_cond"):
            assert "output_head" not in model_config(name)["architecture"], name
    arch = model_config("lstm3_long_small_gauss")["architecture"]
    assert arch["output_head"] == "gaussian"
    base = model_config("lstm3_long_small")
    gauss = model_config("lstm3_long_small_gauss")
    for field in ("data", "training", "optimizer", "loss"):
        assert gauss[field] == base[field]


def _fit_losses(model, x, y, steps=25):
    hist = model.fit(x, y, epochs=steps, batch_size=len(x), verbose=0, shuffle=False)
    return hist.history["loss"]


@pytest.mark.parametrize("head,extra", [("gaussian", {}), ("mdn", {"mixtures": 3})])
def test_a_tiny_model_with_each_head_trains(head, extra):
    keras.utils.set_random_seed(0)
    t = np.arange(40, dtype="float32")[:, None] / 4.0
    seq = np.concatenate([np.sin(t + k) for k in range(6)], axis=1)          # (40, 6)
    x = np.stack([seq[i:i + 10] for i in range(0, 28, 2)])                   # (14, 10, 6)
    y = np.stack([seq[i + 10] for i in range(0, 28, 2)])
    model = motionzoo.build("lstm3_small", input_dim=6, units=8, output_head=head,
                            learning_rate=0.01, **extra)
    losses = _fit_losses(model, x, y)
    assert all(math.isfinite(v) for v in losses)
    assert losses[-1] < losses[0] - 0.3


@pytest.mark.parametrize("head,extra", [("gaussian", {}), ("mdn", {"mixtures": 3})])
def test_a_stochastic_model_is_built_once_not_again_before_every_step(head, extra):
    """The compiled loss is never called for a stochastic head (its NLL replaces it); left
    unbuilt, Keras ran the whole model again on meta tensors before every train_on_batch and
    every evaluate (about 1 s at lstm3_long_small's size)."""
    model = motionzoo.build("lstm3_small", input_dim=6, units=8, output_head=head, **extra)
    x = np.random.default_rng(0).normal(size=(4, 10, 6)).astype("float32")
    y = x[:, -1]
    model.train_on_batch(x, y)
    devices = []
    forward = model._forward

    def spy(inputs, training=None):
        devices.append(inputs.device.type)
        return forward(inputs, training)

    model._forward = spy
    model.train_on_batch(x, y)
    model.evaluate(x, y, verbose=0)
    assert devices and "meta" not in devices, devices


def _skeleton():
    rot = ("Zrotation", "Xrotation", "Yrotation")
    return Skeleton(["Hips", "Spine"], [-1, 0], [[0, 0, 0], [0, 1, 0]],
                    [("Xposition", "Yposition", "Zposition") + rot, rot])


def test_the_recipe_entry_trains_with_feedback_and_the_bone_term_on_the_mean_frame():
    keras.utils.set_random_seed(0)
    model = motionzoo.build("lstm3_long_small_gauss", input_dim=6, units=8, window=12)
    assert isinstance(model.output_distribution, GaussianHead)
    assert model.training_scheme.scheme == "auto_conditioning" and model.training_scheme.bone_loss == 1.0
    norm = Normalizer().fit(np.random.default_rng(0).normal(size=(50, 6)))
    model.conventions = Conventions(normalizer=norm, skeleton=_skeleton(), fps=30, window=12)
    x = torch.tensor(np.random.default_rng(3).normal(size=(3, 12, 6)), dtype=torch.float32)
    y = torch.roll(x, -1, 1)
    pred = model(x, training=True)      # the feedback pass (auto-conditioning)
    nll = float(model.output_distribution.nll(y, model._last_params[1]))
    from motionzoo.bones import BoneLengthLoss
    term = float(BoneLengthLoss([-1, 0], norm.mean_, norm.scale_)(y, pred))
    assert term > 0
    assert float(model.compute_loss(x, y, pred, training=True)) == pytest.approx(nll + term, rel=1e-5)
    losses = _fit_losses(model, x.numpy(), y.numpy(), steps=4)
    assert all(math.isfinite(v) for v in losses)


@pytest.fixture(scope="module")
def models():
    keras.utils.set_random_seed(0)
    out = {"gaussian": motionzoo.build("lstm3_small", input_dim=6, units=8, output_head="gaussian"),
           "mdn": motionzoo.build("lstm3_small", input_dim=6, units=8, output_head="mdn", mixtures=3)}
    for model in out.values():   # a spread that shows: the log-variance bias at 0 is std 1
        head = model.output_distribution
        assert head.n_params == model.head_layers[-1].bias.shape[0]
    return out


@pytest.mark.parametrize("kind", ["gaussian", "mdn"])
@pytest.mark.parametrize("mode", ["stateful", "window"])
def test_sampling_is_reproducible_with_a_random_state_and_differs_with_another(models, kind, mode):
    model = models[kind]
    a = motionzoo.generate(model, X, 6, mode=mode, sample=True, random_state=0)
    b = motionzoo.generate(model, X, 6, mode=mode, sample=True, random_state=0)
    c = motionzoo.generate(model, X, 6, mode=mode, sample=True, random_state=1)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).mean() > 0.1
    # numpy RandomState and torch.Generator follow the same convention
    r1 = motionzoo.generate(model, X, 4, mode=mode, sample=True, random_state=np.random.RandomState(5))
    r2 = motionzoo.generate(model, X, 4, mode=mode, sample=True, random_state=np.random.RandomState(5))
    np.testing.assert_array_equal(r1, r2)
    g1 = motionzoo.generate(model, X, 4, mode=mode, sample=True,
                            random_state=torch.Generator().manual_seed(3))
    g2 = motionzoo.generate(model, X, 4, mode=mode, sample=True, random_state=make_generator(3))
    np.testing.assert_array_equal(g1, g2)


@pytest.mark.parametrize("kind", ["gaussian", "mdn"])
def test_a_small_temperature_gives_nearly_the_mean_and_sample_false_the_mean(models, kind):
    model = models[kind]
    mean = motionzoo.generate(model, X, 6)
    # sample=False is the deterministic frame predict gives, fed back
    first = _np(model(X))
    np.testing.assert_allclose(mean[:, 0], first, atol=1e-5)
    cold = motionzoo.generate(model, X, 6, sample=True, temperature=1e-6, random_state=0)
    np.testing.assert_allclose(cold, mean, atol=1e-4)
    warm = motionzoo.generate(model, X, 6, sample=True, temperature=1.0, random_state=0)
    assert np.abs(warm - mean).mean() > 10 * np.abs(cold - mean).mean()
    half = motionzoo.generate(model, X, 1, sample=True, temperature=0.5, random_state=0)
    assert np.abs(half - mean[:, :1]).mean() < np.abs(warm[:, :1] - mean[:, :1]).mean()


def test_the_gaussian_draw_has_the_heads_spread():
    head = GaussianHead(2)
    params = torch.tensor([[1.0, -2.0, math.log(4.0), math.log(0.25)]]).repeat(20000, 1)
    draws = _np(head.sample(params, 0.5, make_generator(0)))
    np.testing.assert_allclose(draws.mean(0), [1.0, -2.0], atol=0.02)
    np.testing.assert_allclose(draws.std(0), [0.5 * 2.0, 0.5 * 0.5], rtol=0.03)


def test_the_mdn_temperature_sharpens_the_mixture_weights():
    head = MixtureDensityHead(1, mixtures=2)
    # weights 0.75 / 0.25, means 0 / 10, tiny spread: the draw tells the component
    logits = [math.log(0.75), math.log(0.25)]
    params = torch.tensor([logits + [0.0, 10.0, -12.0, -12.0]]).repeat(20000, 1)
    share = lambda t: float((_np(head.sample(params, t, make_generator(0))) > 5).mean())   # noqa: E731
    assert share(1.0) == pytest.approx(0.25, abs=0.015)
    # softmax(logits / 0.5): 0.25^2 / (0.75^2 + 0.25^2) = 0.1
    assert share(0.5) == pytest.approx(0.1, abs=0.01)


@pytest.mark.parametrize("kind", ["gaussian", "mdn"])
def test_save_and_load_keep_the_head(models, kind, tmp_path):
    model = models[kind]
    path = tmp_path / f"{kind}.keras"
    model.save(path)
    loaded = keras.saving.load_model(path)
    assert type(loaded.output_distribution) is type(model.output_distribution)
    assert loaded.output_distribution.get_config() == model.output_distribution.get_config()
    np.testing.assert_allclose(_np(loaded(X)), _np(model(X)), atol=1e-6)
    np.testing.assert_allclose(_np(loaded.distribution(X)), _np(model.distribution(X)), atol=1e-6)
    np.testing.assert_array_equal(
        motionzoo.generate(loaded, X, 4, sample=True, random_state=7),
        motionzoo.generate(model, X, 4, sample=True, random_state=7))


def test_sampling_a_deterministic_model_says_how_to_get_a_stochastic_one():
    model = motionzoo.build("lstm3_small", input_dim=6, units=5)
    with pytest.raises(ValueError, match="has none.*output_head='gaussian'.*lstm3_long_small_gauss"):
        motionzoo.generate(model, X, 2, sample=True)


@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), "hot"])
def test_a_temperature_that_is_not_positive_is_refused_naming_it(models, bad):
    with pytest.raises(ValueError, match=f"temperature must be a finite number > 0.*found {bad!r}"):
        motionzoo.generate(models["gaussian"], X, 2, sample=True, temperature=bad)


def test_a_random_state_of_another_kind_is_refused(models):
    with pytest.raises(ValueError, match="random_state must be .*found 'abc'"):
        motionzoo.generate(models["gaussian"], X, 2, sample=True, random_state="abc")
    with pytest.raises(ValueError, match="found -3"):
        make_generator(-3)


@pytest.mark.parametrize("arch,match", [
    ({"output_head": "gauss"},
     "architecture.output_head: expected one of deterministic, gaussian, mdn, found 'gauss'"),
    ({"output_head": "mdn"}, "architecture.mixtures: expected a whole number >= 1.*found None"),
    ({"output_head": "mdn", "mixtures": 0}, "architecture.mixtures.*found 0"),
    ({"output_head": "gaussian", "mixtures": 3}, "only output_head: mdn reads it.*found 3"),
])
def test_config_errors_name_the_field_and_the_value(arch, match):
    with pytest.raises(ConfigError, match=match):
        motionzoo.build({"base": "lstm3_small", "name": "mine", "architecture": arch}, input_dim=6)


def test_override_errors_name_the_override():
    with pytest.raises(ConfigError, match="override output_head='normal'"):
        motionzoo.build("lstm3_small", input_dim=6, output_head="normal")


def test_lstm3_fk_refuses_a_stochastic_head():
    with pytest.raises(ConfigError, match="lstm3_fk's head is forward kinematics"):
        motionzoo.build("lstm3_fk", skeleton=_skeleton(), output_head="gaussian")


@pytest.mark.parametrize("kind", ["gaussian", "mdn"])
@pytest.mark.parametrize("residual", [False, True])
def test_the_frame_stepper_runs_stochastic_heads_as_model_step_does(kind, residual):
    from motionzoo.models.heads import FrameSampler
    from motionzoo.models.stepper import FrameStepper

    keras.utils.set_random_seed(0)
    extra = {"mixtures": 3} if kind == "mdn" else {}
    model = motionzoo.build("lstm3_small", input_dim=6, units=8, output_head=kind, residual=residual,
                            **extra)
    for sampled in (False, True):
        make = (lambda: FrameSampler(model.output_distribution, 0.8, 11)) if sampled else (lambda: None)  # noqa: E731
        stepper = FrameStepper.from_model(model, 2, sampler=make())
        assert stepper is not None
        states, reference = model.get_initial_state(2), make()
        stepper.set_states(states)
        frame = torch.tensor(X[:, 0])
        a = b = frame
        for _ in range(5):
            with torch.no_grad():
                a, states = model.step(a, states, **({"sampler": reference} if sampled else {}))
            b = stepper(b)
            np.testing.assert_allclose(_np(b), _np(a), rtol=1e-5, atol=1e-5)


def test_evaluate_models_draws_for_stochastic_models_only(models):
    from motionzoo.evaluation import evaluate_models

    keras.utils.set_random_seed(1)
    plain = motionzoo.build("lstm3_small", input_dim=6, units=8)
    rng = np.random.default_rng(0)
    seed = rng.normal(size=(4, 5, 6)).astype("float32")
    seed[..., 3:] = seed[..., :3] + [0.0, 1.0, 0.0]   # one rigid link of length 1
    truth = seed[:, :3] + 0.01
    data = (seed, truth, [-1, 0])

    def table(**kw):
        report = evaluate_models({"gauss": models["gaussian"], "plain": plain}, data, n_frames=6,
                                 truth_frames=3, n_seeds=4, verbose=0, **kw)
        return report, {n: report.table[n]["MID_avg"] for n in ("gauss", "plain")}

    drawn, a = table(sample=True, random_state=0)
    _, b = table(sample=True, random_state=0)
    _, c = table(sample=True, random_state=1)
    mean, d = table()
    assert drawn.settings["sampled"] == ["gauss"] and mean.settings["sampled"] == []
    assert a == b and a["gauss"] != c["gauss"] and a["gauss"] != d["gauss"]
    assert a["plain"] == c["plain"] == d["plain"]       # a deterministic head generates as before
    frames = motionzoo.generate(models["gaussian"], seed, 6, sample=True, random_state=0)
    assert np.isclose(a["gauss"], float(np.mean(motionzoo.metrics.mid(frames))), rtol=1e-5)
