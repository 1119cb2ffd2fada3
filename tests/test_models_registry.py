"""The registry: YAML agreement, build from name / path / dict, overrides and their errors."""
from __future__ import annotations

import json
from pathlib import Path

import keras
import numpy as np
import pytest
import yaml

import motionzoo
from motionzoo.models import (
    ZOO_CONFIG_DIR,
    ConfigError,
    MotionModel,
    build,
    list_models,
    model_config,
    register_model,
    registry,
    resolve_config,
    valid_overrides,
)

REPO_ROOT = Path(__file__).resolve().parents[1]
PACKAGE_CONFIGS = REPO_ROOT / "motionzoo" / "zoo_configs"
ZOO_NAMES = sorted(p.stem for p in PACKAGE_CONFIGS.glob("*.yaml"))


class StandInSkeleton:
    """What the registry needs of a Skeleton: names, parents, offsets."""

    def __init__(self):
        self.names = ["hips", "spine", "head", "leg"]
        self.parents = np.array([-1, 0, 1, 0])
        self.offsets = np.array([[0, 0, 0], [0, 10, 0], [0, 8, 0], [3, -9, 0]], dtype=float)

    @property
    def n_joints(self):
        return len(self.names)


def test_zoo_config_dir_is_the_package_data():
    assert ZOO_CONFIG_DIR == PACKAGE_CONFIGS and not PACKAGE_CONFIGS.is_symlink()


def test_the_top_level_zoo_configs_is_an_identical_copy():
    """zoo_configs/ (the folder the design card names) mirrors motionzoo/zoo_configs/, the
    files the package reads: edit those, then copy them over."""
    top = REPO_ROOT / "zoo_configs"
    assert top.is_dir() and not top.is_symlink()
    assert sorted(p.name for p in top.iterdir()) == sorted(p.name for p in PACKAGE_CONFIGS.iterdir())
    differ = [p.name for p in PACKAGE_CONFIGS.iterdir() if p.read_bytes() != (top / p.name).read_bytes()]
    assert differ == [], (f"zoo_configs/ differs from motionzoo/zoo_configs/ in {differ}: "
                          f"cp motionzoo/zoo_configs/*.yaml zoo_configs/")


def test_every_registered_name_has_a_yaml_and_vice_versa():
    assert sorted(n for n, e in registry._REGISTRY.items() if e.zoo) == ZOO_NAMES
    for expected in ("lstm1", "lstm2", "lstm3", "gru3", "lstm3_residual", "lstm3_seq",
                     "lstm3_fk", "zero_velocity", "lstm1_small", "lstm2_small", "lstm3_small"):
        assert expected in ZOO_NAMES


@pytest.mark.parametrize("name", ZOO_NAMES)
def test_yaml_files_name_their_own_entry_and_builder(name):
    raw = yaml.safe_load((PACKAGE_CONFIGS / f"{name}.yaml").read_text())
    assert raw["name"] == name and raw["description"]      # each entry describes itself
    assert set(raw) <= set(registry.TOP_LEVEL_FIELDS) | {"base"}
    cfg = model_config(name)
    optional = {"training", "generation"}
    assert set(registry.TOP_LEVEL_FIELDS) - optional <= set(cfg) <= set(registry.TOP_LEVEL_FIELDS)
    assert cfg["description"] == raw["description"] and cfg["reference"]
    assert cfg["builder"] in registry._BUILDERS          # a builder, not another entry
    assert model_config(name) == registry._inherit(raw, name)
    # the builder's docstring says what it builds
    assert registry._REGISTRY[name].builder.__doc__


#: Every entry's config as it resolved before entries named their builder and inherited
#: (generated from main at 050c357 with get_config). Back then each entry had a builder
#: function of its own name; nine of them only called stacked_rnn.
SNAPSHOT = json.loads((REPO_ROOT / "tests" / "data" / "zoo_configs_resolved.json").read_text())
OWN_BUILDERS = {"lstm3_fk": "lstm3_fk", "zero_velocity": "zero_velocity",
                "classifier_gru": "classifier_gru"}


def test_the_snapshot_covers_every_zoo_entry():
    assert sorted(SNAPSHOT) == ZOO_NAMES


@pytest.mark.parametrize("name", sorted(SNAPSHOT))
def test_every_entry_resolves_to_the_config_it_had_before_inheritance(name):
    want, got = dict(SNAPSHOT[name]), model_config(name)
    assert want.pop("builder") == name
    assert got.pop("builder") == OWN_BUILDERS.get(name, "stacked_rnn")
    assert got == want


def _leaves(tree, prefix=()):
    for key, value in tree.items():
        if isinstance(value, dict) and "class_name" not in value:
            yield from _leaves(value, prefix + (key,))
        else:
            yield prefix + (key,), value


def _at(tree, path):
    for key in path:
        if not isinstance(tree, dict) or key not in tree:
            return KeyError
        tree = tree[key]
    return tree


@pytest.mark.parametrize("name", ZOO_NAMES)
def test_no_entry_repeats_what_its_base_says(name):
    """An entry states only what differs from its base, so the two cannot drift apart."""
    raw = yaml.safe_load((PACKAGE_CONFIGS / f"{name}.yaml").read_text())
    if "base" not in raw:
        return
    base = model_config(raw["base"])
    repeated = [".".join(path) for path, value in _leaves(raw)
                if path[0] not in ("name", "base") and _at(base, path) == value]
    assert repeated == []


def test_configs_written_before_builders_had_names_still_build():
    old = dict(SNAPSHOT["lstm3_small"])          # builder: lstm3_small (an entry, not a builder)
    old["architecture"] = {**old["architecture"], "units": 4}
    model = build(old, input_dim=6, compile=False)
    assert [layer.units for layer in model.recurrent_layers] == [4, 4, 4]
    assert resolve_config(old)["builder"] == "lstm3_small"


def test_base_is_deep_merged_null_removes_and_another_keras_class_replaces():
    cfg = resolve_config({
        "name": "mine", "base": "lstm3_small",
        "architecture": {"units": 8, "unit_forget_bias": None,
                         "kernel_initializer": {"class_name": "Orthogonal", "config": {"seed": 1}},
                         "recurrent_initializer": {"class_name": "Orthogonal", "config": {}}},
        "optimizer": {"class_name": "Adam", "config": {"beta_1": 0.8}},
        "data": {"fps": 30}})
    base = model_config("lstm3_small")
    assert cfg["name"] == "mine" and "base" not in cfg
    arch = cfg["architecture"]
    assert arch["units"] == 8 and arch["layers"] == 3 and "unit_forget_bias" not in arch
    # the same class merges its config; another class replaces it (GlorotNormal's config is not
    # Orthogonal's); RMSprop's learning_rate is not carried into Adam
    assert arch["kernel_initializer"] == {"class_name": "Orthogonal", "config": {"gain": 1.0, "seed": 1}}
    assert arch["recurrent_initializer"] == {"class_name": "Orthogonal", "config": {}}
    assert cfg["optimizer"] == {"class_name": "Adam", "config": {"beta_1": 0.8}}
    assert cfg["data"] == {**base["data"], "fps": 30}
    assert model_config("lstm3_small") == base       # the base is not changed


def test_a_name_is_not_inherited(tmp_path):
    with pytest.raises(ConfigError, match="missing field 'name'"):
        resolve_config({"base": "lstm3_small"})
    path = tmp_path / "mine.yaml"
    path.write_text("name: mine\nbase: lstm1_small\narchitecture: {units: 5}\n")
    model = build(path, input_dim=6, compile=False)
    assert model.name == "mine" and [layer.units for layer in model.recurrent_layers] == [5]


def test_unknown_base_and_base_cycles_are_clear_errors(tmp_path):
    with pytest.raises(ConfigError, match=r"config dict: base 'lstm3_smal' is not a registered "
                                          r"entry \(did you mean 'lstm3_small'"):
        resolve_config({"name": "x", "base": "lstm3_smal"})
    with pytest.raises(ConfigError, match="field 'base' must name a registered entry, found list"):
        resolve_config({"name": "x", "base": ["lstm3"]})

    def builder(config, **kwargs):
        return None

    try:
        register_model("cycle_a", config={"base": "cycle_b"})(builder)
        register_model("cycle_b", config={"base": "cycle_c"})(builder)
        register_model("cycle_c", config={"base": "cycle_a"})(builder)
        with pytest.raises(ConfigError, match="model 'cycle_a': base cycle cycle_a -> cycle_b "
                                              "-> cycle_c -> cycle_a"):
            model_config("cycle_a")
        with pytest.raises(ConfigError, match="base cycle cycle_b -> cycle_c -> cycle_a -> cycle_b"):
            build("cycle_b", input_dim=6)
    finally:
        for name in ("cycle_a", "cycle_b", "cycle_c"):
            registry._REGISTRY.pop(name, None)


def test_replacing_a_base_reaches_the_entries_that_inherit_from_it():
    def builder(config, **kwargs):
        return None

    small = {**model_config("lstm3_small"), "name": "my_base"}
    try:
        register_model("my_base", config=small)(builder)
        register_model("my_child", config={"base": "my_base", "data": {"fps": 30}})(builder)
        assert model_config("my_child")["architecture"]["units"] == 256
        small["architecture"] = {**small["architecture"], "units": 64}
        register_model("my_base", config=small, overwrite=True)(builder)
        assert model_config("my_child")["architecture"]["units"] == 64
    finally:
        for name in ("my_base", "my_child"):
            registry._REGISTRY.pop(name, None)


def test_get_config_is_a_deprecated_alias_of_model_config():
    assert motionzoo.model_config is model_config
    with pytest.warns(DeprecationWarning, match=r"use motionzoo.model_config\(name\)"):
        old = motionzoo.get_config("lstm3")
    assert old == model_config("lstm3")


def test_small_entries_are_cpu_sized():
    for n in (1, 2, 3):
        arch = model_config(f"lstm{n}_small")["architecture"]
        assert arch["units"] == 256 and arch["layers"] == n


def test_list_models_pattern():
    assert list_models("lstm?") == ["lstm1", "lstm2", "lstm3"]
    assert "lstm3_fk" in list_models("lstm3*") and "gru3" not in list_models("lstm3*")
    assert list_models() == sorted(list_models())
    assert motionzoo.list_models is list_models


def test_model_config_returns_a_copy():
    cfg = model_config("lstm3")
    cfg["architecture"]["units"] = 7
    assert model_config("lstm3")["architecture"]["units"] == 1000


def test_unknown_model_suggests_close_names():
    with pytest.raises(ConfigError, match=r"unknown model 'lstm4'.*did you mean.*'lstm1'"):
        build("lstm4", input_dim=6)
    with pytest.raises(ConfigError, match=r"did you mean 'lstm3_residual'"):
        model_config("lstm3_resid")


def test_unknown_override_names_it_and_lists_valid_keys():
    with pytest.raises(ConfigError) as info:
        build("lstm3", input_dim=6, unitz=8)
    message = str(info.value)
    assert "'unitz'" in message and "did you mean 'units'" in message
    for key in ("units", "layers", "learning_rate", "optimizer", "loss", "window", "batch_size"):
        assert key in message
    assert "units" not in valid_overrides(model_config("zero_velocity"))


def test_overrides_reach_the_model_and_its_config():
    model = build("lstm2", input_dim=6, units=[5, 7], learning_rate=0.01, batch_size=8)
    assert [layer.units for layer in model.recurrent_layers] == [5, 7]
    assert float(keras.ops.convert_to_numpy(model.optimizer.learning_rate)) == pytest.approx(0.01)
    assert model.zoo_config["data"]["batch_size"] == 8
    assert model.zoo_config["architecture"]["units"] == [5, 7]
    assert model.name == "lstm2" and model.window == 200
    with pytest.raises(ConfigError, match="one per layer"):
        build("lstm2", input_dim=6, units=[5, 7, 9])
    model = build("lstm1", input_dim=6, units=4, optimizer="adam", loss="mae", window=50)
    assert isinstance(model.optimizer, keras.optimizers.Adam) and model.loss == "mae"
    assert model.window == 50 and model.zoo_config["data"]["window"] == 50


def test_build_from_yaml_path_and_dict(tmp_path):
    cfg = model_config("lstm3_small")
    cfg["name"] = "my_small"
    cfg["architecture"].update(units=6, layers=2)
    path = tmp_path / "my_small.yaml"
    path.write_text(yaml.safe_dump(cfg))
    for source in (path, str(path), cfg):
        model = build(source, input_dim=9, compile=False)
        assert isinstance(model, MotionModel) and model.name == "my_small"
        assert [layer.units for layer in model.recurrent_layers] == [6, 6]
        assert not model.compiled


def test_bad_config_files_are_reported_with_the_field(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nbuilder: lstm3\narchitecture: {}\nextra: 1\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: unknown field\(s\) \['extra'\]"):
        build(bad, input_dim=6)
    cfg = model_config("lstm3")
    del cfg["architecture"]["recurrent_initializer"]
    with pytest.raises(ConfigError, match="missing field 'recurrent_initializer'"):
        build(cfg, input_dim=6)
    cfg = model_config("lstm3")
    cfg["builder"] = "lstm33"
    with pytest.raises(ConfigError, match="builder 'lstm33' is not registered"):
        build(cfg, input_dim=6)
    with pytest.raises(ConfigError, match="does not exist"):
        build(tmp_path / "missing.yaml", input_dim=6)


def test_input_dim_from_dataset_or_skeleton():
    class StandInDataset:
        n_features = 15
        skeleton = None
        normalizer = None

    assert build("lstm1_small", dataset=StandInDataset(), units=4).input_dim == 15
    assert build("lstm1_small", skeleton=StandInSkeleton(), units=4).input_dim == 12
    # nothing given: the paper's 64 joints, so build("lstm3") is the paper's model
    assert build("lstm1_small", units=4).input_dim == 192
    # a skeleton's width follows the entry's representation: the local one adds the ground motion
    assert build("lstm3_long_small", skeleton=StandInSkeleton(), units=4).input_dim == 15
    assert build("lstm3_long_small", units=4).input_dim == 195


def test_register_model_for_users_own_builder():
    cfg = model_config("lstm1_small")
    cfg.update(name="user_lstm", builder="user_lstm")
    calls = []

    @register_model("user_lstm", config=cfg)
    def user_lstm(config, *, input_dim, window, skeleton, normalizer):
        """A user's builder."""
        calls.append(config["architecture"]["units"])
        return registry._REGISTRY["lstm1_small"].builder(config, input_dim=input_dim,
                                                         window=window)

    try:
        assert "user_lstm" in list_models()
        model = build("user_lstm", input_dim=6, units=3)
        assert calls == [3] and model.recurrent_layers[0].units == 3
        with pytest.raises(ConfigError, match="already registered"):
            register_model("user_lstm", config=cfg)(user_lstm)
    finally:
        registry._REGISTRY.pop("user_lstm", None)
