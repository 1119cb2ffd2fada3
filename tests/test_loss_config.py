"""loss: {mse: 1.0, bone_length: w} in a zoo entry, and the lstm3_small_bones entry (issue 19
section 6): the same bone term and weight as training.bone_loss, checked, and kept by every
round trip."""
from __future__ import annotations

import csv
import math
import re

import keras
import numpy as np
import pytest
import torch
import yaml

import motionzoo
from motionzoo.bones import BoneLengthLoss
from motionzoo.bvh import Skeleton
from motionzoo.cli import main, parse_overrides
from motionzoo.conventions import Conventions
from motionzoo.data import Normalizer
from motionzoo.models import ConfigError, MotionModel, build, model_config, resolve_config
from motionzoo.models.losses import LOSS_TERMS, check_loss, loss_terms
from motionzoo.runs import load_run, train_run

PARENTS = [-1, 0, 1]          # a chain: root, bone 1 -> 0, bone 2 -> 1
TERMS = {"mse": 1.0, "bone_length": 0.5}


def _skeleton() -> Skeleton:
    rot = ("Zrotation", "Xrotation", "Yrotation")
    return Skeleton(["Hips", "Spine", "Head"], PARENTS, [[0, 0, 0], [0, 1, 0], [0, 2, 0]],
                    [("Xposition", "Yposition", "Zposition") + rot, rot, rot])


def _config(loss, **training) -> dict:
    cfg = {"name": "tiny", "base": "lstm3_small", "architecture": {"units": 4}, "loss": loss}
    if training:
        cfg["training"] = training
    return cfg


def _model(loss, **training) -> MotionModel:
    keras.utils.set_random_seed(0)
    model = build(_config(loss, **training), input_dim=9, window=5)
    norm = Normalizer().fit(np.random.default_rng(0).normal(size=(50, 9)) * 3 + 1)
    model.conventions = Conventions(normalizer=norm, skeleton=_skeleton(), fps=30, window=5)
    return model


def _batch():
    x = np.random.default_rng(1).normal(size=(2, 5, 9)).astype("float32")
    y = np.random.default_rng(2).normal(size=(2, 9)).astype("float32")
    return x, y


def test_the_training_loss_is_the_mse_plus_w_times_the_bone_term_on_a_fixed_batch():
    model = _model(TERMS)
    assert model.loss == "mse" and model.training_scheme.bone_loss == 0.5
    x, y = _batch()
    pred = model(x).detach()
    norm = model.conventions.normalizer
    mse = float(torch.mean((pred - torch.as_tensor(y)) ** 2))
    term = float(BoneLengthLoss(PARENTS, norm.mean_, norm.scale_)(torch.as_tensor(y), pred))
    assert term > 0.01   # the batch's bones are far from the targets': the term counts
    # train_on_batch reports the loss of the weights before its update: the whole training loss
    got = model.train_on_batch(x, y, return_dict=True)["loss"]
    assert got == pytest.approx(mse + 0.5 * term, rel=1e-5)
    # validation and evaluation stay the plain MSE
    after = model(x).detach()
    assert model.evaluate(x, y, verbose=0) == pytest.approx(
        float(torch.mean((after - torch.as_tensor(y)) ** 2)), rel=1e-5)


def test_the_mapping_and_training_bone_loss_are_one_mechanism():
    x, y = _batch()
    as_term, as_scheme = _model(TERMS), _model("mse", bone_loss=0.5)
    assert as_scheme.training_scheme == as_term.training_scheme
    assert as_term.train_on_batch(x, y) == pytest.approx(as_scheme.train_on_batch(x, y), rel=1e-6)
    both = _model(TERMS, bone_loss=0.5)            # both places, the same weight: allowed
    assert both.training_scheme.bone_loss == 0.5
    only_mse = _model({"mse": 1.0}, bone_loss=0.25)   # the mapping leaves the weight to training
    assert only_mse.training_scheme.bone_loss == 0.25
    assert _model({"mse": 1}).training_scheme.bone_loss == 0.0
    assert _model({"mse": 1.0, "bone_length": 0}).training_scheme.bone_loss == 0.0


def test_loss_terms_and_their_errors():
    assert LOSS_TERMS == ("mse", "bone_length")
    assert loss_terms({"mse": 1, "bone_length": 2}, "x.yaml") == ("mse", 2.0)
    assert loss_terms("mae", "x.yaml") == ("mae", None)
    keras_object = {"class_name": "MeanAbsoluteError", "config": {}}
    assert loss_terms(keras_object, "x.yaml") == (keras_object, None)
    with pytest.raises(ConfigError, match=r"^x\.yaml: loss: unknown term 'bones'; the terms are "
                                          r"\['mse', 'bone_length'\]"):
        loss_terms({"mse": 1.0, "bones": 1.0}, "x.yaml")
    with pytest.raises(ConfigError, match=r"x\.yaml: loss: the mapping needs the compiled term "
                                          r"mse: 1\.0, found the terms \['bone_length'\]"):
        loss_terms({"bone_length": 1.0}, "x.yaml")
    for bad in (0.5, 0, 2, True, "1.0", None):
        with pytest.raises(ConfigError, match=r"x\.yaml: loss\.mse: expected 1\.0 .* found "
                                              + repr(bad).replace(".", r"\.")):
            loss_terms({"mse": bad, "bone_length": 1.0}, "x.yaml")
    for bad in (-0.1, True, "0.1", None, math.nan, math.inf, [1.0]):
        with pytest.raises(ConfigError, match=r"x\.yaml: loss\.bone_length: expected a finite "
                                              r"number >= 0"):
            loss_terms({"mse": 1.0, "bone_length": bad}, "x.yaml")


def test_two_different_weights_are_refused_naming_both_fields(tmp_path):
    both = r"loss\.bone_length \(1\) and training\.bone_loss \(0\.5\) are the same weight and differ"
    with pytest.raises(ConfigError, match=r"^config dict: " + both):
        resolve_config(_config({"mse": 1.0, "bone_length": 1.0}, bone_loss=0.5))
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(_config({"mse": 1.0, "bone_length": 1.0}, bone_loss=0.5)))
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(path))}: " + both):
        build(path, input_dim=9)
    # an override names itself
    with pytest.raises(ConfigError, match=r"^override bone_loss=0\.5: " + both):
        build("lstm3_small_bones", input_dim=9, bone_loss=0.5)
    with pytest.raises(ConfigError, match=r"^overrides loss=\{'mse': 1\.0, 'bone_length': 2\.0\}, "
                                          r"bone_loss=1\.0: loss\.bone_length \(2\) and "
                                          r"training\.bone_loss \(1\)"):
        build("lstm3_small", input_dim=9, loss={"mse": 1.0, "bone_length": 2.0}, bone_loss=1.0)
    assert check_loss({"loss": {"mse": 1.0, "bone_length": 1.0}, "training": {"bone_loss": 1}}) \
        == ("mse", 1.0)


def test_bad_mappings_are_refused_where_configs_come_in(tmp_path):
    with pytest.raises(ConfigError, match=r"^config dict: loss: unknown term 'bone'"):
        resolve_config(_config({"mse": 1.0, "bone": 1.0}))
    with pytest.raises(ConfigError, match=r"^override loss=\{'mse': 0\.5\}: loss\.mse: expected 1\.0"):
        build("lstm3_small", input_dim=9, loss={"mse": 0.5})
    with pytest.raises(ConfigError, match=r"^config dict: loss\.bone_length: expected a finite number >= 0 "
                                          r".*found -1$"):
        build(_config({"mse": 1.0, "bone_length": -1}), input_dim=9)


def test_the_command_line_override_is_read_as_yaml():
    overrides = parse_overrides(["loss={mse: 1.0, bone_length: 0.25}"])
    assert overrides == {"loss": {"mse": 1.0, "bone_length": 0.25}}
    model = build("lstm3_small", input_dim=9, units=4, **overrides)
    assert model.training_scheme.bone_loss == 0.25 and model.loss == "mse"
    assert model.zoo_config["loss"] == {"mse": 1.0, "bone_length": 0.25}
    # a plain loss name on an entry with the mapping drops the term
    assert build("lstm3_small_bones", input_dim=9, units=4, loss="mse").training_scheme.bone_loss == 0.0


def test_the_mapping_survives_get_config_saving_and_rebuilding(tmp_path):
    model = _model(TERMS)
    again = MotionModel.from_config(model.get_config())
    assert again.training_scheme.bone_loss == 0.5 and again.zoo_config["loss"] == TERMS
    model.save(tmp_path / "m.keras")
    loaded = keras.saving.load_model(tmp_path / "m.keras")
    assert loaded.training_scheme.bone_loss == 0.5 and loaded.zoo_config["loss"] == TERMS
    assert loaded.loss == "mse"
    x, y = (torch.as_tensor(a) for a in _batch())
    assert float(loaded.compute_loss(x, y, loaded(x), training=True)) == pytest.approx(
        float(model.compute_loss(x, y, model(x), training=True)), rel=1e-6)
    # the recorded config builds the same model again (what run directories and presets do)
    rebuilt = build(loaded.zoo_config, input_dim=9)
    assert rebuilt.training_scheme == model.training_scheme and rebuilt.zoo_config["loss"] == TERMS


def test_the_entry_is_lstm3_small_plus_the_term():
    cfg, base = model_config("lstm3_small_bones"), model_config("lstm3_small")
    assert cfg["loss"] == {"mse": 1.0, "bone_length": 1.0}
    assert "bone_length" in cfg["description"] or "bone-length" in cfg["description"]
    assert "semantically-rooted regularization" in cfg["reference"]
    for key in ("architecture", "optimizer", "data", "builder"):
        assert cfg[key] == base[key], key
    assert "lstm3_small_bones" in motionzoo.list_models("lstm3*")
    model = motionzoo.build("lstm3_small_bones", input_dim=9, units=4)
    assert model.training_scheme.bone_loss == 1.0 and model.loss == "mse"
    assert model.training_scheme.scheme == "teacher_forcing"
    # an entry on top of it changes the weight alone (mappings merge), or writes a plain loss
    child = resolve_config({"name": "mine", "base": "lstm3_small_bones", "loss": {"bone_length": 0.5}})
    assert child["loss"] == {"mse": 1.0, "bone_length": 0.5}
    assert resolve_config({"name": "mine", "base": "lstm3_small_bones", "loss": "mse"})["loss"] == "mse"


@pytest.mark.slow
def test_the_entry_trains_an_epoch_on_synthetic_data_and_its_run_keeps_the_term(tmp_path, synthetic_paths):
    out = tmp_path / "bones"
    run = train_run("lstm3_small_bones", out, data=synthetic_paths, epochs=1, verbose=0,
                    overrides={"units": 8, "window": 30, "step": 15})
    assert run.model.training_scheme.bone_loss == 1.0
    with open(out / "history.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 1 and math.isfinite(float(rows[0]["loss"]))
    recorded = yaml.safe_load((out / "config.yaml").read_text())["config"]
    assert recorded["loss"] == {"mse": 1.0, "bone_length": 1.0}
    loaded = load_run(out)
    assert loaded.model.training_scheme.bone_loss == 1.0
    assert loaded.config["loss"] == {"mse": 1.0, "bone_length": 1.0}
    # the command line: a loss override is recorded in the run as the mapping
    cli_out = tmp_path / "cli"
    rc = main(["train", "lstm3_small_bones", "--data", *synthetic_paths, "--out", str(cli_out),
               "--epochs", "1", "--verbose", "0", "units=8", "window=30", "step=15",
               "loss={mse: 1.0, bone_length: 0.25}"])
    assert rc == 0
    assert load_run(cli_out).model.training_scheme.bone_loss == 0.25
    assert yaml.safe_load((cli_out / "config.yaml").read_text())["config"]["loss"] == \
        {"mse": 1.0, "bone_length": 0.25}


def test_the_command_line_names_both_fields_when_they_differ(tmp_path, synthetic_paths, capsys):
    rc = main(["train", "lstm3_small_bones", "--data", *synthetic_paths, "--out",
               str(tmp_path / "r"), "--epochs", "1", "--verbose", "0", "units=8", "bone_loss=0.5"])
    assert rc != 0
    err = capsys.readouterr().err
    assert "loss.bone_length (1)" in err and "training.bone_loss (0.5)" in err
    assert not (tmp_path / "r" / "model.keras").exists()
