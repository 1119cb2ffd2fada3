"""Config and option checks made before a run directory is touched."""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from motionzoo._io import load_yaml, yaml_error_summary
from motionzoo.runs.errors import RunError


def _whole(value: Any) -> int | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, float) and math.isfinite(value) and value.is_integer():
        return int(value)
    return None


def check_config(config: Mapping, where: str, overrides: Mapping[str, Any] | None = None) -> None:
    """Types the code relies on: string fields are strings, ``data`` is a mapping whose
    window, step and batch_size are whole numbers >= 1.

    Raises:
        RunError: naming ``where`` (or the override) and the field, expected and found.
    """
    overrides = overrides or {}
    _check_strings(config, where)
    data = config.get("data")
    if not isinstance(data, Mapping):
        found = "no data section" if data is None else type(data).__name__
        raise RunError(f"{where}: expected a 'data:' section (window, step, batch_size, ...), "
                       f"found {found}")
    for key in ("window", "step", "batch_size"):
        if key not in data:
            continue
        value = _whole(data[key])
        if value is None or value < 1:
            label = f"override {key}={overrides[key]!r}" if key in overrides else f"{where}: data.{key}"
            raise RunError(f"{label}: expected a whole number >= 1, found {data[key]!r}")


def _check_strings(config: Any, where: str) -> None:
    if not isinstance(config, Mapping):
        return  # the registry says what a config must be
    for key in ("name", "builder", "description", "reference", "loss"):
        if key in config and not isinstance(config[key], str) \
                and not (key == "loss" and isinstance(config[key], Mapping)):
            raise RunError(f"{where}: field {key!r} must be a string, found "
                           f"{type(config[key]).__name__}")


def _check_positive(name: str, value: Any) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, bool) or not (math.isfinite(number) and number > 0):
        raise RunError(f"{name} must be a positive finite number, found {value!r}")
    return number


def _check_model_argument(model: Any) -> None:
    """Refuse YAML alias bombs and mistyped string fields before the registry reads ``model``."""
    if isinstance(model, (str, os.PathLike)) and str(model).endswith((".yaml", ".yml")) \
            and Path(model).is_file():
        try:  # aliases first: the registry's plain safe_load would expand a bomb
            _check_strings(load_yaml(Path(model).read_text(encoding="utf-8")), str(model))
        except yaml.YAMLError as error:
            raise RunError(f"{model}: not a valid config: {yaml_error_summary(error)}") from None
    elif isinstance(model, Mapping):
        _check_strings(model, "config dict")
