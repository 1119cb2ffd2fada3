"""The zoo's registry, in the style of timm: ``build``, ``list_models``, ``model_config``.

Every zoo entry is a YAML file ``motionzoo/zoo_configs/<name>.yaml`` (package data, read with
``importlib.resources``), the single source of truth for its hyperparameters (architecture,
optimizer, loss, data settings), that names the builder function (registered with
:func:`register_builder`) which turns it into a model. Builders read every value from the
config they are given; they hold no defaults of their own. Users' own entries come from
:func:`register_model`.

An entry usually states only what differs from another: ``base: lstm3`` deep-merges the
entry over ``lstm3``'s config (mappings merge key by key, other values replace, ``null``
removes an inherited key, a Keras object of another ``class_name`` replaces the whole
mapping; the name is never inherited). An unknown base or a cycle of bases is a
:class:`ConfigError`.

A config has these top-level fields:

    name          the entry's name
    base          optional, as written: the entry it inherits from (merged away on reading)
    builder       the registered builder that turns this config into a model
    description   one paragraph: what it is
    reference     where it comes from (paper, section)
    architecture  builder-specific fields (layers, units, activations, initialisers, ...)
    optimizer     a Keras-serialised optimizer, e.g. {class_name: RMSprop, config: {...}}
    loss          a Keras loss name, or {mse: 1.0, bone_length: w}: the MSE plus w times the
                  bone-length term, the same weight as training.bone_loss (see
                  ``motionzoo.models.losses``)
    data          window, step, batch_size, targets (and optionally representation, fps,
                  augment, root, up_axis): the data the entry is meant to be trained on
    training      optional: the training scheme (teacher_forcing, auto_conditioning,
                  scheduled_sampling; input noise), see ``motionzoo.models.schemes``
    generation    optional: ``constrain_bones`` (project every generated frame onto the
                  seed's bone lengths before feeding it back), ``temperature`` (what
                  ``generate(..., sample=True)`` draws at unless told)

Example:
    >>> import motionzoo
    >>> model = motionzoo.build("lstm3_small", input_dim=93)
    >>> motionzoo.list_models("lstm3*")
    ['lstm3', 'lstm3_fk', 'lstm3_long_small', 'lstm3_long_small_cond', 'lstm3_long_small_gauss',
     'lstm3_residual', 'lstm3_seq', 'lstm3_small', 'lstm3_small_bones']
"""
from __future__ import annotations

import copy
import difflib
import fnmatch
import importlib.resources
import os
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable, Mapping

import keras
import yaml

# ConfigError lives with the value checks (the lower layer) and is re-exported from here
from motionzoo.models.config_values import ConfigError, check_config_values
from motionzoo.models.losses import check_loss


def _zoo_config_dir():
    """``motionzoo/zoo_configs/``, the package data every install carries (a ``Path`` for a
    normal install, another ``importlib.resources`` Traversable inside a zip)."""
    # the package is in sys.modules whenever this module runs: files() imports nothing new
    return importlib.resources.files("motionzoo") / "zoo_configs"


#: Where the zoo's YAML files live: ``motionzoo/zoo_configs/`` (package data). The top-level
#: ``zoo_configs/`` of a source checkout is a copy that a test keeps identical.
ZOO_CONFIG_DIR = _zoo_config_dir()

TOP_LEVEL_FIELDS = ("name", "builder", "description", "reference", "architecture",
                    "optimizer", "loss", "data", "training", "generation")
# Overrides that address something other than an `architecture` or `data` field.
_SPECIAL_OVERRIDES = ("optimizer", "learning_rate", "loss")
# Data fields every entry accepts as overrides, whether or not its YAML sets them.
_DATA_OPTIONS = ("representation", "fps", "augment", "root", "up_axis")
# Fields of the optional `training` and `generation` sections (see models/schemes.py).
_TRAINING_FIELDS = ("scheme", "ground_truth_frames", "condition_frames", "teacher_forcing_start",
                    "teacher_forcing_end", "decay_epochs", "input_noise", "noise_ramp_epochs",
                    "monitor", "bone_loss")
_GENERATION_FIELDS = ("constrain_bones", "temperature")
# Architecture fields every entry accepts as overrides, whether or not its YAML sets them.
_ARCHITECTURE_OPTIONS = ("output_head", "mixtures")


#: Fields a written config may have besides TOP_LEVEL_FIELDS: ``base`` (merged away on reading).
_WRITTEN_FIELDS = TOP_LEVEL_FIELDS + ("base",)


@dataclass
class _Entry:
    name: str
    fn: Callable[..., keras.Model] | None  # the register_model function; None: its config's builder
    config: dict | None  # the config as written; None: read zoo_configs/<name>.yaml on demand
    zoo: bool = False  # a zoo entry (its config is zoo_configs/<name>.yaml)
    resolved: dict | None = None  # the config with its base merged in (cached)

    @property
    def builder(self) -> Callable[..., keras.Model] | None:
        """The function that builds this entry."""
        return self.fn if self.fn is not None else _builder(self.name)


_REGISTRY: dict[str, _Entry] = {}
_BUILDERS: dict[str, Callable[..., keras.Model]] = {}


def register_builder(name: str | None = None, *, overwrite: bool = False) -> Callable:
    """Decorator that registers a builder function, for configs that name it (``builder:``).

    A builder is called as ``fn(config, *, input_dim, window, skeleton, normalizer)`` with the
    resolved config and returns a ``keras.Model``; one builder serves every entry whose config
    names it (the zoo's ``stacked_rnn`` builds eleven of them).

    Args:
        name: the name configs use; defaults to the function's name.
        overwrite: allow replacing an existing builder.

    Example:
        >>> @register_builder("my_stack")                              # doctest: +SKIP
        ... def my_stack(config, *, input_dim, window=None, **_):
        ...     ...
    """

    def decorator(fn: Callable) -> Callable:
        key = name or fn.__name__
        if key in _BUILDERS and not overwrite:
            raise ConfigError(f"builder {key!r} is already registered; pass overwrite=True to "
                              f"replace it")
        _BUILDERS[key] = fn
        return fn

    return decorator


def register_model(name: str | None = None, *, config: str | Path | Mapping | None = None,
                   overwrite: bool = False) -> Callable:
    """Decorator that registers a model builder under ``name`` (timm style).

    The builder is called as ``fn(config, *, input_dim, window, skeleton, normalizer)`` with the
    resolved config dict and must return a ``keras.Model`` (normally a ``MotionModel``); it must
    read its hyperparameters from ``config``, not hold its own defaults.

    Args:
        name: registry name; defaults to the function's name.
        config: the entry's config (a dict or a YAML path); it may inherit from a registered
            entry with ``base:``. Zoo entries leave it out and use ``zoo_configs/<name>.yaml``;
            users' own builders pass one.
        overwrite: allow replacing an existing registration.

    Example:
        >>> @register_model("my_lstm", config={"name": "my_lstm", "builder": "my_lstm", ...})
        ... def my_lstm(config, *, input_dim, window, skeleton, normalizer):   # doctest: +SKIP
        ...     ...
    """

    def decorator(fn: Callable) -> Callable:
        key = name or fn.__name__
        if key in _REGISTRY and not overwrite:
            raise ConfigError(f"model {key!r} is already registered; pass overwrite=True to "
                              f"replace it")
        cfg = None
        if config is not None:
            cfg = _load_config(config)
            cfg.setdefault("name", key)
        _REGISTRY[key] = _Entry(key, fn, cfg, zoo=config is None)
        for entry in _REGISTRY.values():   # entries with this one as a base resolve again
            entry.resolved = None
        return fn

    return decorator


def register_zoo_entries() -> list[str]:
    """Register every ``zoo_configs/<name>.yaml`` as the entry ``name`` (its config names its
    builder); entries already registered keep their registration. Returns the names added."""
    added = []
    for item in ZOO_CONFIG_DIR.iterdir():
        stem, dot, ext = item.name.rpartition(".")
        if dot and ext == "yaml" and stem not in _REGISTRY:
            _REGISTRY[stem] = _Entry(stem, None, None, zoo=True)
            added.append(stem)
    return sorted(added)


def list_models(pattern: str = "*") -> list[str]:
    """Sorted names of the registered models that match the shell-style ``pattern``.

    Example:
        >>> list_models("lstm?")
        ['lstm1', 'lstm2', 'lstm3']
    """
    return sorted(n for n in _REGISTRY if fnmatch.fnmatchcase(n, pattern))


def _unknown_name_error(name: str) -> ConfigError:
    close = difflib.get_close_matches(name, list(_REGISTRY), n=3, cutoff=0.5)
    hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    return ConfigError(f"unknown model {name!r}{hint} Available: {', '.join(list_models())}")


def _where(name: str) -> str:
    entry = _REGISTRY[name]
    return str(ZOO_CONFIG_DIR / f"{name}.yaml") if entry.zoo else f"model {name!r}"


def _written_config(name: str) -> dict:
    entry = _REGISTRY[name]
    if entry.config is None:
        path = ZOO_CONFIG_DIR / f"{name}.yaml"
        if not path.is_file():
            raise ConfigError(f"model {name!r} is registered but {path} does not exist; every zoo "
                              f"entry needs its YAML file")
        entry.config = _load_config(path)
    return entry.config


def _entry_config(name: str, chain: tuple[str, ...] = ()) -> dict:
    """The registered entry's config with its bases merged in (cached; do not change it)."""
    if name in chain:
        raise ConfigError(f"{_where(chain[0])}: base cycle {' -> '.join(chain + (name,))}")
    entry = _REGISTRY[name]
    if entry.resolved is None:
        written = _written_config(name)
        cfg = _inherit(written, _where(name), chain + (name,))
        if entry.fn is not None and "builder" not in written:
            cfg["builder"] = name  # a register_model function builds its own entry
        entry.resolved = cfg
    return entry.resolved


def _merge(base: Mapping, over: Mapping) -> dict:
    """``over`` deep-merged onto ``base``: mappings merge key by key, anything else replaces,
    a null value removes the key, and a Keras object (``class_name``) of another class
    replaces the whole mapping (its config is not the other class's)."""
    out = copy.deepcopy(dict(base))
    for key, value in over.items():
        old = out.get(key)
        if value is None:
            out.pop(key, None)
        elif isinstance(value, Mapping) and isinstance(old, Mapping) \
                and value.get("class_name", old.get("class_name")) == old.get("class_name"):
            out[key] = _merge(old, value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _inherit(written: Mapping, where: str, chain: tuple[str, ...] = ()) -> dict:
    """``written`` with its ``base`` entry's config merged under it (recursively)."""
    cfg = {k: copy.deepcopy(v) for k, v in written.items() if k != "base"}
    if "base" not in written:
        return cfg
    base = written["base"]
    if not isinstance(base, str):
        raise ConfigError(f"{where}: field 'base' must name a registered entry, found "
                          f"{type(base).__name__}")
    if base not in _REGISTRY:
        close = difflib.get_close_matches(base, list(_REGISTRY), n=3, cutoff=0.5)
        hint = f" (did you mean {', '.join(repr(c) for c in close)}?)" if close else ""
        raise ConfigError(f"{where}: base {base!r} is not a registered entry{hint}; available: "
                          f"{', '.join(list_models())}")
    merged = _merge(_entry_config(base, chain), cfg)
    if "name" not in cfg:
        merged.pop("name", None)  # a name is never inherited
    _check_sections(merged, where)
    return merged


def model_config(name: str) -> dict:
    """A copy of the registered entry ``name``'s config: its ``zoo_configs/<name>.yaml`` with
    the entry it names as ``base`` merged in.

    Args:
        name: a registered name (``list_models()``).

    Raises:
        ConfigError: an unknown name, a missing or invalid YAML file, an unknown base or a
            cycle of bases.

    Example:
        >>> model_config("lstm3")["architecture"]["units"]
        1000
        >>> model_config("lstm1")["architecture"]["layers"]     # lstm1.yaml: base: lstm3
        1
    """
    if name not in _REGISTRY:
        raise _unknown_name_error(name)
    return copy.deepcopy(_entry_config(name))


def get_config(name: str) -> dict:
    """Deprecated alias of :func:`model_config` (the name collides with Keras' ``get_config()``).

    Example:
        >>> import warnings
        >>> with warnings.catch_warnings():
        ...     warnings.simplefilter("ignore", DeprecationWarning)
        ...     get_config("lstm3")["architecture"]["units"]
        1000
    """
    warnings.warn("motionzoo.get_config(name) is deprecated and will be removed in the next "
                  "release; use motionzoo.model_config(name)", DeprecationWarning, stacklevel=2)
    return model_config(name)


def _check_sections(cfg: Mapping, where: str) -> None:
    for field, kind in (("architecture", dict), ("data", dict), ("training", dict),
                        ("generation", dict)):
        if field in cfg and not isinstance(cfg[field], kind):
            raise ConfigError(f"{where}: field {field!r} must be a mapping, found "
                              f"{type(cfg[field]).__name__}")


def _load_config(source: str | Path | Mapping) -> dict:
    """Read and check a config as written (``base`` not merged yet) from a YAML path (or
    package resource) or a mapping."""
    if isinstance(source, Mapping):
        cfg, where = copy.deepcopy(dict(source)), "config dict"
    else:
        path = Path(source) if isinstance(source, (str, os.PathLike)) else source
        where = str(path)
        try:
            cfg = yaml.safe_load(path.read_text(encoding="utf-8"))
        except FileNotFoundError as error:
            raise ConfigError(f"config file {path} does not exist") from error
        except UnicodeDecodeError as error:
            raise ConfigError(f"{path}: not a text file (byte {error.start} is not UTF-8); a "
                              "config is a YAML text file") from None
        except yaml.YAMLError as error:
            raise ConfigError(f"{path}: not valid YAML: {error}") from error
        if not isinstance(cfg, dict):
            raise ConfigError(f"{path}: expected a mapping of fields, found {type(cfg).__name__}")
    unknown = sorted(set(cfg) - set(_WRITTEN_FIELDS))
    if unknown:
        raise ConfigError(f"{where}: unknown field(s) {unknown}; valid fields are "
                          f"{list(_WRITTEN_FIELDS)}")
    _check_sections(cfg, where)
    return cfg


def _builder(name: str) -> Callable[..., keras.Model] | None:
    """The function a config's ``builder: name`` calls: a registered builder, or the one a
    registered entry of that name uses (configs written before entries named ``stacked_rnn``
    say ``builder: lstm3``); None when there is none."""
    if name in _BUILDERS:
        return _BUILDERS[name]
    entry = _REGISTRY.get(name)
    if entry is None:
        return None
    if entry.fn is not None:
        return entry.fn
    inner = _entry_config(name).get("builder")
    return _builder(inner) if isinstance(inner, str) and inner != name else None


def resolve_config(name_or_config: str | Path | Mapping) -> dict:
    """The full config of a registered name, a YAML path or a config dict, checked.

    A name gives a copy of its registered config; a path or dict is read, its ``base`` entry
    (if any) merged in, and must have the fields a build needs (name, builder, architecture,
    optimizer, loss, data) and name a registered builder.

    Args:
        name_or_config: a registered name (``"lstm3"``), a path to a YAML config, or a dict.

    Returns:
        A new dict the caller may change.

    Raises:
        ConfigError: unknown name, unreadable file, unknown or missing field, an unknown base
            or a cycle of bases, or an unregistered builder.

    Example:
        >>> resolve_config("lstm3")["builder"]
        'stacked_rnn'
        >>> resolve_config({"base": "lstm3_small", "name": "mine",
        ...                 "architecture": {"units": 64}})["architecture"]["units"]
        64
    """
    if isinstance(name_or_config, Mapping):
        written = _load_config(name_or_config)
        cfg = _inherit(written, "config dict")
    elif isinstance(name_or_config, Path) or str(name_or_config).endswith((".yaml", ".yml")):
        written = _load_config(name_or_config)
        cfg = _inherit(written, str(name_or_config))
    elif name_or_config in _REGISTRY:
        return model_config(name_or_config)
    else:
        raise _unknown_name_error(str(name_or_config))
    for field in ("name", "builder", "architecture", "optimizer", "loss", "data"):
        if field not in cfg:
            raise ConfigError(f"config {cfg.get('name', name_or_config)!r}: missing field "
                              f"{field!r}")
    if not isinstance(cfg["builder"], str) or _builder(cfg["builder"]) is None:
        known = ", ".join(sorted(_BUILDERS))
        raise ConfigError(f"config {cfg['name']!r}: builder {cfg['builder']!r} is not "
                          f"registered; builders: {known}")
    where = "config dict" if isinstance(name_or_config, Mapping) else str(name_or_config)
    check_config_values(cfg, where)
    check_loss(cfg, where)
    return cfg


def valid_overrides(config: Mapping) -> list[str]:
    """The override keys ``build`` accepts for ``config``: its architecture and data fields,
    the optional data, training and generation fields, plus ``optimizer``, ``learning_rate``
    and ``loss``."""
    return sorted(set(config.get("architecture", {})) | set(config.get("data", {}))
                  | set(_DATA_OPTIONS) | set(_ARCHITECTURE_OPTIONS) | set(_TRAINING_FIELDS)
                  | set(_GENERATION_FIELDS)
                  | set(_SPECIAL_OVERRIDES))


def apply_overrides(config: dict, overrides: Mapping[str, Any]) -> dict:
    """Return ``config`` with flat ``overrides`` applied; unknown keys raise ``ConfigError``."""
    cfg = copy.deepcopy(config)
    valid = valid_overrides(cfg)
    for key, value in overrides.items():
        if key not in valid:
            close = difflib.get_close_matches(key, valid, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(f"unknown override {key!r} for model {cfg['name']!r}{hint}; "
                              f"valid keys are: {', '.join(valid)}")
        if key == "learning_rate":
            opt = cfg["optimizer"]
            if isinstance(opt, str):
                opt = {"class_name": opt, "config": {}}
            opt = dict(opt)
            opt["config"] = {**opt.get("config", {}), "learning_rate": value}
            cfg["optimizer"] = opt
        elif key in ("optimizer", "loss"):
            cfg[key] = value
        elif key in cfg["architecture"] or key in _ARCHITECTURE_OPTIONS:
            cfg["architecture"][key] = value
        elif key in _TRAINING_FIELDS:
            cfg.setdefault("training", {})[key] = value
        elif key in _GENERATION_FIELDS:
            cfg.setdefault("generation", {})[key] = value
        else:
            cfg["data"][key] = value
    if overrides:
        check_config_values(cfg, dict(overrides))
        check_loss(cfg, dict(overrides))
    return cfg


def _skeleton_input_dim(skeleton, cfg: Mapping) -> int:
    """Values per frame of ``skeleton``'s motion in the entry's representation (``data``):
    3J global positions, or the local representation's joints below the pelvis plus its
    ground motion (3J + 3 where the pelvis is the root)."""
    names = getattr(skeleton, "names", None)
    if names is None:
        raise ConfigError(f"skeleton must have .names, .parents and .offsets; got "
                          f"{type(skeleton).__name__}")
    from motionzoo.data.representation import make_representation

    local = make_representation(str(cfg.get("data", {}).get("representation", "global")),
                                list(names), getattr(skeleton, "parents", None))
    return 3 * len(names) if local is None else int(local.n_features)


def build(name_or_config: str | Path | Mapping, *, input_dim: int | None = None,
          window: int | None = None, compile: bool = True, dataset=None, skeleton=None,
          normalizer=None, **overrides) -> keras.Model:
    """Build a zoo model from a name, a YAML path or a config dict.

    Args:
        name_or_config: a registered name (``"lstm3"``), a path to a YAML config, or a dict.
        input_dim: values per frame. Defaults to ``dataset.n_features``, else to the width of
            ``skeleton``'s motion in the entry's representation (``3 * n_joints`` for global
            positions), else to the paper's 64 joints (192 for global positions), so that
            ``build("lstm3")`` gives the paper's model; ``fit`` on data of another width says so.
        window: window length recorded on the model; defaults to ``dataset.window``, else to
            the config's ``data.window``.
        compile: compile with the config's optimizer and loss (``loss: {mse: 1.0,
            bone_length: w}`` compiles the MSE; ``w`` goes into ``model.training_scheme``'s
            ``bone_loss`` whether or not the model is compiled).
        dataset: optional ``MotionSequence`` (the training data); gives ``input_dim``, the
            window, the skeleton and the normaliser when they are not passed, and the model
            carries its conventions (``model.conventions``: normaliser, representation, skeleton,
            fps, window, cm per unit), so ``motionzoo.generate(model, "take.bvh", n)`` works
            and ``model.save`` / ``ModelCheckpoint`` files keep them. A warning says when its
            representation, fps or targets differ from the entry's ``data`` section.
        skeleton: optional ``Skeleton`` (``.names``, ``.parents``, ``.offsets``); needed by
            ``lstm3_fk``.
        normalizer: optional fitted ``Normalizer`` the data are in (``lstm3_fk`` maps its
            positions into those units); defaults to ``dataset.normalizer``.
        **overrides: flat config overrides, e.g. ``units=256``, ``layers=2``,
            ``learning_rate=1e-4``; see :func:`valid_overrides`.

    Returns:
        The model, built (its weights exist) and, unless ``compile=False``, compiled.

    Example:
        >>> model = build("lstm3", input_dim=192, units=256)           # doctest: +SKIP
        >>> model.count_params()                                       # doctest: +SKIP
        >>> model = build("lstm3_small", dataset=train)                # doctest: +SKIP
        >>> model.fit(train, epochs=10)                                # doctest: +SKIP
        >>> motionzoo.generate(model, "take.bvh", 400)                 # doctest: +SKIP
    """
    cfg = apply_overrides(resolve_config(name_or_config), overrides)
    # loss: {mse: 1.0, bone_length: w} compiles the MSE; w becomes training_scheme.bone_loss
    registered = isinstance(name_or_config, str) and name_or_config in _REGISTRY
    where = _where(name_or_config) if registered else f"config {cfg['name']!r}"
    loss, bone_weight = check_loss(cfg, where)
    if dataset is not None:
        skeleton = skeleton if skeleton is not None else getattr(dataset, "skeleton", None)
        normalizer = normalizer if normalizer is not None else getattr(dataset, "normalizer", None)
        if input_dim is None:
            input_dim = int(dataset.n_features)
        if window is None and getattr(dataset, "window", None) is not None:
            window = int(dataset.window)   # the windows the model is trained on
        _warn_data_differences(cfg, dataset)
        if cfg["data"].get("labels") is not None and getattr(dataset, "labels", None) is not None:
            # the label fields and vocabularies the model's ids index: the training data's
            cfg["data"]["labels"] = dataset.labels.get_config()
    if input_dim is None:
        from motionzoo.data.synthetic import synthetic_skeleton

        # nothing says which data: the paper's 64 joints (192 values a frame for the paper's
        # global positions); fit() names the mismatch if the data are other
        input_dim = _skeleton_input_dim(skeleton if skeleton is not None else synthetic_skeleton(), cfg)
    if window is None:
        window = cfg["data"].get("window")
    else:
        cfg["data"]["window"] = int(window)  # the model's zoo_config says what it was built for
    builder = _builder(cfg["builder"])
    model = builder(cfg, input_dim=int(input_dim), window=window, skeleton=skeleton,
                    normalizer=normalizer)
    if bone_weight is not None:
        _set_bone_weight(model, bone_weight, cfg["name"])
    if compile:
        model.compile(optimizer=keras.optimizers.get(copy.deepcopy(cfg["optimizer"])),
                      loss=loss)
        # Build the optimizer's slots now: a model saved before training then reloads its
        # optimizer state without Keras' "Skipping variable loading for optimizer" warning.
        model.optimizer.build(model.trainable_variables)
    if dataset is not None and hasattr(type(model), "conventions"):
        from motionzoo.conventions import Conventions

        # what generation needs (normaliser, skeleton, fps, ...), saved in every .keras file
        model.conventions = Conventions.from_dataset(dataset, cfg)
    return model


def _set_bone_weight(model: keras.Model, weight: float, name: str) -> None:
    """Put ``loss.bone_length`` into the model's training scheme: the one place the term's
    weight lives (``MotionModel.compute_loss`` reads it, ``get_config`` saves it)."""
    scheme = getattr(model, "training_scheme", None)
    if scheme is None:
        if weight > 0:
            raise ConfigError(f"config {name!r}: loss.bone_length needs a MotionModel (its "
                              f"training scheme adds the term); the builder returned a "
                              f"{type(model).__name__}")
        return
    model.training_scheme = replace(scheme, bone_loss=weight)


def _warn_data_differences(cfg: Mapping, dataset: Any) -> None:
    """Warn when ``dataset`` is not the data the entry's ``data`` section asks for (the model
    is trained on, and its conventions record, the dataset's)."""
    data = cfg.get("data") or {}
    found = []
    for key in ("representation", "fps", "targets"):
        want, have = data.get(key), getattr(dataset, key, None)
        if want is None or have is None:
            continue
        same = abs(float(want) - float(have)) <= 1e-6 * abs(float(want)) if key == "fps" \
            else str(want) == str(have)
        if not same:
            found.append(f"{key} {have!r} (the entry's: {want!r})")
    if found:
        # other targets are not another recipe but data the model cannot fit: fit refuses them
        targets = any(f.startswith("targets ") for f in found)
        warnings.warn(f"build({cfg.get('name')!r}): the dataset has {', '.join(found)}; the model "
                      f"is trained on the dataset's data and its conventions record them"
                      + (", but it predicts the entry's targets, so fit() refuses this dataset"
                         if targets else "")
                      + f". Make the dataset as the entry says (MotionSequence(..., "
                      f"{', '.join(f'{k.split()[0]}=...' for k in found)}), or all three parts "
                      f"with motionzoo.runs.make_splits(motionzoo.model_config({cfg.get('name')!r}), "
                      f"paths)) to get the recipe",
                      stacklevel=3)
