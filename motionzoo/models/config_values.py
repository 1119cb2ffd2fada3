"""The numbers a model config holds, checked before anything is built or trained.

A config (a zoo YAML, a dict, a preset card's config, a run's config.yaml after overrides)
names its layer sizes, window and optimizer hyperparameters as plain data. These checks run
where configs are resolved, so that ``units: abc``, ``layers: 0`` or ``learning_rate=-0.5`` get one
line naming where the config came from, the field, what was expected and what was found,
instead of an ``int()`` error deep in a builder or a NaN loss an epoch later.

Example:
    >>> try:
    ...     check_config_values({"architecture": {"units": "abc"}}, "my.yaml")
    ... except ValueError as error:
    ...     print(error)
    my.yaml: architecture.units: expected a whole number >= 1 (or one per layer), found 'abc'
"""
from __future__ import annotations

import math
from typing import Any, Mapping

__all__ = ["ConfigError", "check_config_values"]


class ConfigError(ValueError):
    """A zoo config or an override is invalid; the message names the source and the field."""


# optimizer hyperparameters that must be finite and > 0, or in [0, 1)
_POSITIVE = ("learning_rate", "epsilon", "clipnorm", "global_clipnorm", "clipvalue", "weight_decay")
_UNIT_INTERVAL = ("beta_1", "beta_2", "rho", "momentum", "ema_momentum")


def _error(where: Any, field: str, expected: str, found: Any) -> Exception:
    if isinstance(where, Mapping):   # overrides: name the one that set this field
        key = field.rsplit(".", 1)[-1]
        if key in where:
            return ConfigError(f"override {key}={where[key]!r}: expected {expected}, found {found!r}")
        given = ", ".join(f"{k}={v!r}" for k, v in where.items())
        where = f"config with override{'s' if len(where) > 1 else ''} {given}"
    return ConfigError(f"{where}: {field}: expected {expected}, found {found!r}")


def _whole(value: Any) -> int | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    if isinstance(value, float) and math.isfinite(value) and value.is_integer():
        return int(value)
    return None


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value)


_OUTPUT_HEADS = ("deterministic", "gaussian", "mdn")   # motionzoo.models.heads.OUTPUT_HEADS


def _check_head(arch: Mapping, where: Any) -> None:
    head = arch.get("output_head", "deterministic")
    if head not in _OUTPUT_HEADS:
        raise _error(where, "architecture.output_head", f"one of {', '.join(_OUTPUT_HEADS)}", head)
    mixtures = arch.get("mixtures")
    if head == "mdn" and (_whole(mixtures) is None or _whole(mixtures) < 1):
        raise _error(where, "architecture.mixtures",
                     "a whole number >= 1 of Gaussian components (output_head: mdn)", mixtures)
    if head != "mdn" and mixtures is not None:
        raise _error(where, "architecture.mixtures",
                     f"no value: only output_head: mdn reads it (output_head is {head!r})", mixtures)


def _check_architecture(arch: Mapping, where: Any) -> None:
    _check_head(arch, where)
    layers = arch.get("layers")
    if layers is not None and (_whole(layers) is None or _whole(layers) < 1):
        raise _error(where, "architecture.layers", "a whole number >= 1", layers)
    units = arch.get("units")
    if units is None:
        return
    if isinstance(units, (list, tuple)):
        bad = [u for u in units if _whole(u) is None or _whole(u) < 1]
        if not units or bad:
            raise _error(where, "architecture.units", "whole numbers >= 1, one per layer", units)
        if layers is not None and len(units) != _whole(layers):
            raise _error(where, "architecture.units", f"one int or one per layer ({layers} layers)", units)
    elif _whole(units) is None or _whole(units) < 1:
        raise _error(where, "architecture.units", "a whole number >= 1 (or one per layer)", units)


def _check_optimizer(optimizer: Any, where: Any) -> None:
    if not isinstance(optimizer, Mapping):
        return  # a name such as "adam": Keras' defaults
    config = optimizer.get("config") or {}
    if not isinstance(config, Mapping):
        raise _error(where, "optimizer.config", "a mapping of hyperparameters", config)
    for key, value in config.items():
        if key not in _POSITIVE + _UNIT_INTERVAL or value is None:
            continue
        number = _number(value)
        if key in _POSITIVE:
            if number is None or not (math.isfinite(number) and number > 0) \
                    and not (key == "weight_decay" and number == 0):
                raise _error(where, f"optimizer.{key}", "a finite number > 0", value)
        elif number is None or not (0 <= number < 1):
            raise _error(where, f"optimizer.{key}", "a number in [0, 1)", value)


def _check_data(data: Mapping, where: Any) -> None:
    for key in ("window", "step", "batch_size"):
        if key in data and (_whole(data[key]) is None or _whole(data[key]) < 1):
            raise _error(where, f"data.{key}", "a whole number >= 1", data[key])
    fps = data.get("fps")
    if fps is not None:
        number = _number(fps)
        if number is None or not (math.isfinite(number) and number > 0):
            raise _error(where, "data.fps", "a finite frame rate > 0 (or null for the data's own)", fps)


def check_config_values(config: Mapping, where: str | Mapping[str, Any]) -> None:
    """Check a config's layer sizes, data window and optimizer numbers.

    Args:
        config: a model config (any of ``architecture``, ``data``, ``optimizer`` may be absent).
        where: where it came from (a file path, ``"config dict"``), put at the start of the
            message; or the overrides just applied, so the message names the one at fault
            (``override units='abc': expected ...``).

    Raises:
        ConfigError: naming ``where``, the field, what was expected and what was found.
    """
    if isinstance(config.get("architecture"), Mapping):
        _check_architecture(config["architecture"], where)
    if isinstance(config.get("data"), Mapping):
        _check_data(config["data"], where)
    if "optimizer" in config:
        _check_optimizer(config["optimizer"], where)
