"""Config numbers are checked before anything is built or trained (issue 21 #9, #10, #18)."""
from __future__ import annotations

import json
import shutil

import pytest

import motionzoo
from motionzoo.models import ConfigError
from motionzoo.models.registry import apply_overrides, model_config, resolve_config
from motionzoo.presets import PresetError, load_preset, preset_dir


@pytest.mark.parametrize("override, message", [
    ({"learning_rate": -0.5}, "override learning_rate=-0.5: expected a finite number > 0, found -0.5"),
    ({"learning_rate": float("nan")}, "override learning_rate=nan: expected a finite number > 0, found nan"),
    ({"learning_rate": "fast"}, "override learning_rate='fast': expected a finite number > 0, found 'fast'"),
    ({"units": "abc"}, "override units='abc': expected a whole number >= 1"),
    ({"layers": 0}, "override layers=0: expected a whole number >= 1, found 0"),
    ({"window": 2.5}, "override window=2.5: expected a whole number >= 1, found 2.5"),
    ({"fps": -5}, "override fps=-5: expected a finite frame rate > 0"),
    ({"layers": 3, "units": [4, 4]}, "override units=[4, 4]: expected one int or one per layer (3 layers)"),
    ({"learning_rate": 1e-3, "units": 8, "beta_1": 2}, None),
])
def test_bad_override_numbers_are_refused_naming_the_override(override, message):
    if message is None:   # beta_1 is not an override key: refused as an unknown override
        with pytest.raises(ConfigError, match="unknown override 'beta_1'"):
            apply_overrides(model_config("lstm1_small"), override)
        return
    with pytest.raises(ConfigError) as info:
        apply_overrides(model_config("lstm1_small"), override)
    assert message in str(info.value)


def test_a_bad_number_the_overrides_did_not_set_names_them_and_the_field():
    cfg = model_config("lstm1_small")
    cfg["optimizer"] = {"class_name": "Adam", "config": {"learning_rate": 1e-3, "beta_1": 2}}
    with pytest.raises(ConfigError, match=r"^config with override units=8: optimizer.beta_1: expected a "
                                          r"number in \[0, 1\), found 2$"):
        apply_overrides(cfg, {"units": 8})


def test_good_overrides_pass():
    cfg = apply_overrides(model_config("lstm1_small"), {"learning_rate": 5e-4, "units": 64, "window": 30})
    assert cfg["architecture"]["units"] == 64 and cfg["optimizer"]["config"]["learning_rate"] == 5e-4


@pytest.mark.parametrize("body, message", [
    ("architecture: {units: abc}", "architecture.units: expected a whole number >= 1 (or one per layer), "
                                   "found 'abc'"),
    ("architecture: {layers: 0}", "architecture.layers: expected a whole number >= 1, found 0"),
    ("architecture: {layers: 2, units: [64, 0]}", "architecture.units: expected whole numbers >= 1"),
    ("optimizer: {class_name: Adam, config: {learning_rate: 0.001, beta_1: 1.5}}",
     "optimizer.beta_1: expected a number in [0, 1), found 1.5"),
])
def test_yaml_config_errors_name_the_file_and_the_field(tmp_path, body, message):
    path = tmp_path / "mine.yaml"
    path.write_text(f"base: lstm1_small\nname: mine\n{body}\n")
    with pytest.raises(ConfigError) as info:
        resolve_config(path)
    assert str(info.value).startswith(f"{path}: ") and message in str(info.value)


def test_a_binary_config_file_is_named_not_a_codec_error(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_bytes(b"\x00\xff\xfe\x00 not text")
    with pytest.raises(ConfigError, match=r"mine\.yaml: not a text file \(byte 1 is not UTF-8\)"):
        resolve_config(path)


def _copied_preset(tmp_path, change):
    directory = tmp_path / "copied"
    shutil.copytree(preset_dir("lstm3_long_small"), directory)
    card = json.loads((directory / "card.json").read_text())
    change(card)
    (directory / "card.json").write_text(json.dumps(card))
    return directory


@pytest.mark.parametrize("change, message", [
    (lambda c: c["conventions"].update(fps=-5), "conventions.fps: expected a finite number > 0, found -5"),
    (lambda c: c["conventions"].update(window=0), "conventions.window: expected a whole number >= 1"),
    (lambda c: c["config"]["architecture"].update(units="many"), "config: architecture.units: expected"),
    (lambda c: c.update(input_dim=65), "input_dim: expected a whole multiple of 3"),
    (lambda c: c["config"]["architecture"].update(units=999999),
     "needs at least 2,999,994,000,003 weights"),
], ids=["fps", "window", "units_text", "input_dim", "units_huge"])
def test_a_copied_preset_card_is_validated_before_anything_is_built(tmp_path, change, message):
    directory = _copied_preset(tmp_path, change)
    with pytest.raises(PresetError) as info:
        load_preset(directory, quiet=True)
    assert str(directory / "card.json") in str(info.value) and message in str(info.value)


def test_an_unchanged_copy_of_a_preset_loads(tmp_path):
    model = load_preset(_copied_preset(tmp_path, lambda c: None), quiet=True)
    assert model.conventions.fps == 30.0
    assert motionzoo.load(str(tmp_path / "copied")).conventions.window == 60
