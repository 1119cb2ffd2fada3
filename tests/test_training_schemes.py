"""Training schemes (teacher forcing, auto-conditioning, scheduled sampling, input noise),
bone-constrained generation and generation in the local representation."""
from __future__ import annotations

import json

import keras
import numpy as np
import pytest
import torch

import motionzoo
from motionzoo.bones import BoneProjector, rigid_mask
from motionzoo.callbacks import TrainingSchedule
from motionzoo.data.representation import LocalRepresentation
from motionzoo.models.schemes import TrainingScheme


def _model(scheme=None, units=8, dim=6, **over):
    return motionzoo.build("lstm3_seq", input_dim=dim, units=units, window=12,
                           **({} if scheme is None else {"scheme": scheme}), **over)


def test_schedules():
    ss = TrainingScheme(scheme="scheduled_sampling", decay_epochs=4, teacher_forcing_end=0.2)
    assert [round(ss.teacher_forcing_ratio(e), 6) for e in (0, 2, 4, 9)] == [1.0, 0.6, 0.2, 0.2]
    ac = TrainingScheme(scheme="auto_conditioning", ground_truth_frames=5, condition_frames=5)
    assert ac.teacher_forcing_ratio(0) == 0.5
    assert [ac.uses_real_frame(t) for t in range(12)] == [True] * 5 + [False] * 5 + [True] * 2
    noise = TrainingScheme(input_noise=0.3, noise_ramp_epochs=3)
    assert [round(noise.noise_std(e), 6) for e in (0, 1, 3, 7)] == [0.0, 0.1, 0.3, 0.3]
    with pytest.raises(ValueError, match="training.scheme must be one of"):
        TrainingScheme(scheme="professor_forcing")
    with pytest.raises(ValueError, match="unknown field"):
        TrainingScheme.from_config({"shceme": "auto_conditioning"})


def test_feedback_schemes_need_sequence_targets():
    with pytest.raises(ValueError, match="output_mode='sequence'"):
        motionzoo.build("lstm3_small", input_dim=6, units=4, scheme="auto_conditioning")


def test_auto_conditioning_feeds_own_predictions_back_exactly():
    keras.utils.set_random_seed(0)
    model = _model("auto_conditioning", ground_truth_frames=2, condition_frames=3)
    x = torch.randn(3, 9, 6)
    y = model(x, training=True)
    # the same by hand: real frames at steps 0-1 and 5-6, the previous output at 2-4 and 7-8
    states, prev, outs = model.get_initial_state(3), None, []
    for t in range(9):
        frame = x[:, t] if t % 5 < 2 else prev
        prev, states = model.step(frame, states)
        outs.append(prev)
    np.testing.assert_allclose(keras.ops.convert_to_numpy(y), torch.stack(outs, 1).detach().numpy(),
                               atol=1e-5)
    # inference is unaffected: teacher forcing through the fast kernel
    np.testing.assert_allclose(keras.ops.convert_to_numpy(model(x, training=False)),
                               keras.ops.convert_to_numpy(_same_weights_plain(model)(x)), atol=1e-5)


def _same_weights_plain(model):
    plain = _model(None)
    plain.set_weights(model.get_weights())
    return plain


def test_teacher_forcing_and_ratio_one_equal_the_plain_forward():
    keras.utils.set_random_seed(1)
    ss = _model("scheduled_sampling", decay_epochs=10)
    x = torch.randn(2, 7, 6)
    np.testing.assert_allclose(keras.ops.convert_to_numpy(ss(x, training=True)),
                               keras.ops.convert_to_numpy(ss(x, training=False)), atol=1e-6)
    ss.training_epoch = 10          # ratio 0: every input after the first is fed back
    free = ss(x, training=True)
    x2 = x.clone()
    x2[:, 1:] = 100.0               # real frames after the first are never read
    np.testing.assert_allclose(keras.ops.convert_to_numpy(ss(x2, training=True)),
                               keras.ops.convert_to_numpy(free), atol=1e-6)


@pytest.mark.slow
def test_feedback_gradients_reach_every_layer_and_fit_lowers_the_loss():
    keras.utils.set_random_seed(2)
    model = _model("auto_conditioning", learning_rate=0.01)
    t = np.linspace(0, 6 * np.pi, 200, dtype=np.float32)
    series = np.stack([np.sin(t + k) for k in range(6)], axis=1)
    X = np.stack([series[i:i + 12] for i in range(0, 180, 3)])
    Y = np.stack([series[i + 1:i + 13] for i in range(0, 180, 3)])
    x = torch.as_tensor(X[:4])
    loss = keras.ops.mean((model(x, training=True) - torch.as_tensor(Y[:4])) ** 2)
    loss.backward()
    grads = [w.value.grad for w in model.trainable_weights]
    assert all(g is not None and float(g.abs().sum()) > 0 for g in grads)
    model.zero_grad()
    before = float(model.evaluate(X, Y, verbose=0))
    model.fit(X, Y, epochs=30, batch_size=16, verbose=0, callbacks=[TrainingSchedule()])
    assert float(model.evaluate(X, Y, verbose=0)) < 0.5 * before


def test_input_noise_only_in_training():
    keras.utils.set_random_seed(3)
    model = _model(None, input_noise=0.5)
    x = torch.zeros(2, 5, 6)
    a = keras.ops.convert_to_numpy(model(x, training=True))
    b = keras.ops.convert_to_numpy(model(x, training=False))
    assert np.abs(a - b).max() > 1e-4
    np.testing.assert_array_equal(b, keras.ops.convert_to_numpy(model(x, training=False)))


def test_training_schedule_sets_the_epoch():
    model = _model("scheduled_sampling")
    cb = TrainingSchedule()
    cb.set_model(model)
    cb.on_epoch_begin(7)
    assert model.training_epoch == 7


def test_schemes_survive_saving(tmp_path):
    model = _model("auto_conditioning", condition_frames=4, input_noise=0.1)
    model.save(tmp_path / "m.keras")
    loaded = keras.saving.load_model(tmp_path / "m.keras")
    assert loaded.training_scheme == model.training_scheme


def test_bone_projector_restores_every_rigid_length_and_leaves_translation_links():
    rng = np.random.default_rng(0)
    parents = np.array([-1, 0, 1, 2, 1, 4])
    rest = rng.normal(size=(6, 3)) * 10
    seed = np.repeat(rest[None, None], 5, axis=1)                  # (1, 5, 6, 3)
    seed[0, :, 1:] += np.arange(5)[:, None, None] * np.array([3.0, 0, 0])   # link 0->1 translates
    seed = seed.reshape(1, 5, 18)
    rigid = rigid_mask(seed, parents)
    assert rigid.tolist() == [False, False, True, True, True, True]
    proj = BoneProjector(parents, seed)
    noisy = torch.as_tensor(seed[:, -1] + rng.normal(size=(1, 18)))
    out = proj(noisy).numpy().reshape(6, 3)
    ref = seed[0, -1].reshape(6, 3)
    for j in range(2, 6):
        assert np.linalg.norm(out[j] - out[parents[j]]) == pytest.approx(
            np.linalg.norm(ref[j] - ref[parents[j]]), rel=1e-9)
    np.testing.assert_allclose(out[:2], noisy.numpy().reshape(6, 3)[:2])   # root and Hips as predicted


def test_generate_with_constrained_bones_keeps_the_seed_bone_lengths():
    keras.utils.set_random_seed(4)
    parents = np.array([-1, 0, 1, 1])
    model = motionzoo.build("lstm3_seq", input_dim=12, units=8)
    rng = np.random.default_rng(1)
    rest = rng.normal(size=(4, 3))
    seed = np.repeat(rest.reshape(1, 1, 12), 10, axis=1) + 0.0
    seed = np.concatenate([seed, seed + 1.0])                   # two samples
    free = motionzoo.generate(model, seed, 20, parents=parents, constrain_bones=False)
    fixed = motionzoo.generate(model, seed, 20, parents=parents, constrain_bones=True)

    def lengths(f):
        P = f.reshape(f.shape[:-1] + (4, 3))
        return np.linalg.norm(P[..., 1:, :] - P[..., parents[1:], :], axis=-1)
    np.testing.assert_allclose(lengths(fixed), np.broadcast_to(lengths(seed[:, :1]), lengths(fixed).shape),
                               rtol=1e-5)
    assert np.abs(lengths(free) - lengths(seed[:, :1])).max() > 1e-2
    with pytest.raises(ValueError, match="parents="):
        motionzoo.generate(model, seed, 2, constrain_bones=True)


def test_generate_in_local_representation_integrates_root_motion():
    names = ["Hips", "LeftUpLeg", "RightUpLeg"]
    rep = LocalRepresentation(names, [-1, 0, 0])
    t = np.arange(10.0)
    seed = np.zeros((10, 9))
    seed[:, 0::3] = 3 * t[:, None] + np.array([0, 10, -10])     # walks along +x, facing +z
    seed[:, 1::3] = 90
    zv = motionzoo.build("zero_velocity", input_dim=rep.n_features)
    out = motionzoo.generate(zv, seed, 5, representation=rep)
    # repeating the last local frame keeps pose, speed and heading: 3 units per frame along +x
    expect = seed[-1] + np.outer(np.arange(1, 6), np.tile([3.0, 0, 0], 3))
    np.testing.assert_allclose(out, expect, atol=1e-5)


def test_a_run_can_pick_its_best_epoch_by_generated_motion(tmp_path):
    from motionzoo.runs import load_run, train_run

    paths = [str(p) for p in motionzoo.datasets.make_synthetic(tmp_path / "data", n_files=3,
                                                              n_frames=480, seed=0)]
    over = {"units": 8, "window": 20, "step": 10, "monitor": "val_retention_gap", "fps": 30}
    run = train_run("lstm3_long_small", tmp_path / "run", data=paths, epochs=2, overrides=over,
                    quality_frames=40, quality_seeds=2, verbose=0)
    state = json.loads((tmp_path / "run" / "state.json").read_text())
    assert state["monitor"] == "val_retention_gap"
    header = (tmp_path / "run" / "history.csv").read_text().splitlines()[0].split(",")
    assert "val_retention_gap" in header and "val_loss" in header
    assert load_run(tmp_path / "run").representation is not None
    assert run.model.training_scheme.monitor == "val_retention_gap"


class _Exploding(keras.Model):
    """Doubles its last frame, then turns it into NaN from the fourth step on."""

    def __init__(self):
        super().__init__()
        self.output_mode = "last"
        self.calls = 0

    def call(self, x, training=None):
        self.calls += 1
        y = x[:, -1] * 2.0
        return y * float("nan") if self.calls > 3 else y


def test_non_finite_generation_raises_and_evaluation_marks_the_model_diverged(tmp_path):
    from motionzoo.evaluation import evaluate_models
    from motionzoo.synthesis import GenerationDiverged, save_npz

    seed = np.ones((2, 5, 6), "float32")
    with pytest.raises(GenerationDiverged, match="generated frame 3") as info:
        motionzoo.generate(_Exploding(), seed, 8, mode="window")
    assert info.value.frame == 3 and np.isnan(info.value.frames[:, 3:]).all()
    with pytest.raises(ValueError, match="NaN or infinity"):
        save_npz(tmp_path / "x.npz", info.value.frames, fps=30)
    assert not (tmp_path / "x.npz").exists()
    truth = np.ones((2, 8, 6), "float32")
    report = evaluate_models({"boom": _Exploding(), "zv": motionzoo.build("zero_velocity", input_dim=6)},
                             (seed, truth, np.array([-1, 0])), n_frames=8, n_seeds=2, mode="window",
                             fps=30)
    assert report.settings["diverged"] == {"boom": 3}
    assert np.isnan(report.table["boom"]["MID_avg"]) and np.isfinite(report.table["zv"]["MID_avg"])
    assert "boom: diverged (NaN or infinite output) at generated frame 3" in report.to_markdown()
