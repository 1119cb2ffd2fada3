"""training.bone_loss: a bone-length term in the training loss (issue 18 section 5)."""
from __future__ import annotations

import keras
import numpy as np
import pytest
import torch

import motionzoo
from motionzoo.bones import BoneLengthLoss
from motionzoo.bvh import Skeleton
from motionzoo.conventions import Conventions
from motionzoo.data import Normalizer
from motionzoo.models import MotionModel
from motionzoo.models.layers import MotionLSTM
from motionzoo.models.registry import apply_overrides
from motionzoo.models.schemes import TrainingScheme

PARENTS = np.array([-1, 0, 1])          # a chain: root, bone 1 -> 0, bone 2 -> 1


def _skeleton():
    rot = ("Zrotation", "Xrotation", "Yrotation")
    return Skeleton(["Hips", "Spine", "Head"], list(PARENTS), [[0, 0, 0], [0, 1, 0], [0, 2, 0]],
                    [("Xposition", "Yposition", "Zposition") + rot, rot, rot])


def test_the_term_is_the_squared_length_error_in_units_of_the_position_spread():
    mean = np.array([1.0] * 9)
    scale = np.array([2.0] * 9)
    loss = BoneLengthLoss(PARENTS, mean, scale)
    raw_true = np.array([0, 0, 0, 0, 1, 0, 0, 3, 0.0])      # lengths 1, 2
    raw_pred = np.array([0, 0, 0, 0, 2, 0, 0, 2, 0.0])      # lengths 2, 0
    norm = lambda raw: torch.tensor((raw - mean) / scale)[None]   # noqa: E731
    # ((2 - 1) / 2)^2 and ((0 - 2) / 2)^2, mean over the two links
    assert float(loss(norm(raw_true), norm(raw_pred))) == pytest.approx((0.25 + 1.0) / 2, abs=1e-6)


def test_only_lengths_count_not_directions_and_features_after_the_positions_are_ignored():
    loss = BoneLengthLoss(PARENTS)
    true = torch.tensor([[0, 0, 0, 0, 1, 0, 0, 3, 0, 5.0]])      # one extra (root-motion) feature
    turned = torch.tensor([[4, 4, 4, 5, 4, 4, 5, 6, 4, -9.0]])   # moved, bones turned, lengths kept
    assert float(loss(true, turned)) == pytest.approx(0.0, abs=1e-10)
    turned.requires_grad_(True)
    loss(true, turned).backward()
    assert torch.all(turned.grad.abs() < 1e-5)


def test_validation_of_the_weight_and_its_default():
    assert TrainingScheme().bone_loss == 0.0
    assert TrainingScheme.from_config({"bone_loss": 1}).get_config()["bone_loss"] == 1.0
    for bad in (-0.1, True, "0.1", float("nan")):
        with pytest.raises(ValueError, match="training.bone_loss must be a number >= 0"):
            TrainingScheme(bone_loss=bad)


def _model(weight, conventions=True):
    keras.utils.set_random_seed(0)
    model = MotionModel([MotionLSTM(4, return_sequences=True)], [keras.layers.Dense(9)],
                        output_mode="sequence", input_dim=9, training_scheme={"bone_loss": weight})
    if conventions:
        norm = Normalizer().fit(np.random.default_rng(0).normal(size=(50, 9)) * 3 + 1)
        model.conventions = Conventions(normalizer=norm, skeleton=_skeleton(), fps=30, window=5)
    model.compile(optimizer="adam", loss="mse")
    return model


def test_compute_loss_adds_the_weighted_term_in_training_only():
    x = torch.tensor(np.random.default_rng(1).normal(size=(2, 5, 9)), dtype=torch.float32)
    y = torch.tensor(np.random.default_rng(2).normal(size=(2, 5, 9)), dtype=torch.float32)
    plain, weighted = _model(0.0), _model(0.5)
    pred = plain(x)
    mse = float(plain.compute_loss(x, y, pred, training=True).detach())
    assert mse == pytest.approx(float(torch.mean((pred - y) ** 2)), rel=1e-5)
    conv = weighted.conventions
    term = BoneLengthLoss(PARENTS, conv.normalizer.mean_, conv.normalizer.scale_)(y, pred)
    assert float(weighted.compute_loss(x, y, pred, training=True)) == pytest.approx(
        mse + 0.5 * float(term), rel=1e-5)
    assert float(weighted.compute_loss(x, y, pred, training=False)) == pytest.approx(mse, rel=1e-5)


def test_a_model_without_conventions_says_how_to_attach_them():
    x = torch.zeros((1, 5, 9))
    model = _model(0.1, conventions=False)
    with pytest.raises(ValueError, match="bone_loss needs the model's conventions.*MotionSequence"):
        model.compute_loss(x, x, model(x), training=True)


def test_fit_with_the_term_holds_bones_closer_than_without():
    rng = np.random.default_rng(3)
    angle = rng.uniform(0, 2 * np.pi, size=(64, 6, 2))
    P = np.zeros((64, 6, 3, 3))
    P[..., 1, 0], P[..., 1, 1] = np.cos(angle[..., 0]), np.sin(angle[..., 0])          # bone 1 long 1
    P[..., 2, :2] = P[..., 1, :2] + 2 * np.stack([np.cos(angle[..., 1]), np.sin(angle[..., 1])], -1)
    frames = P.reshape(64, 6, 9).astype("float32")
    x, y = frames[:, :-1], frames[:, 1:]
    errors = {}
    for weight in (0.0, 10.0):
        model = _model(weight)
        model.conventions = Conventions(skeleton=_skeleton(), fps=30, window=5)   # raw units
        model.compile(optimizer=keras.optimizers.Adam(0.03), loss="mse")
        model.fit(x, y, epochs=100, batch_size=64, verbose=0)
        pred = torch.as_tensor(np.asarray(model.predict(x, verbose=0)))
        lengths = BoneLengthLoss(PARENTS).lengths(pred).numpy()
        errors[weight] = float(np.abs(lengths - [1.0, 2.0]).mean())
    assert errors[10.0] < 0.5 * errors[0.0]


def test_the_long_horizon_recipe_trains_with_the_term_and_the_paper_recipes_without():
    assert motionzoo.build("lstm3_long_small", input_dim=9, compile=False).training_scheme.bone_loss == 1.0
    for name in ("lstm3_small", "aclstm_small", "lstm3"):
        assert motionzoo.build(name, input_dim=9, compile=False).training_scheme.bone_loss == 0.0
    cfg = apply_overrides(motionzoo.model_config("lstm3_long_small"), {"bone_loss": 0})
    assert cfg["training"]["bone_loss"] == 0


def test_the_weight_survives_saving_and_older_files_without_it_load_with_it_off(tmp_path):
    model = _model(0.5)
    model.save(tmp_path / "m.keras")
    assert keras.saving.load_model(tmp_path / "m.keras").training_scheme.bone_loss == 0.5
    config = model.get_config()
    del config["training_scheme"]["bone_loss"]                 # as written before the option
    assert MotionModel.from_config(config).training_scheme.bone_loss == 0.0
