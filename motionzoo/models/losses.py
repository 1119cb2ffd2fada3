"""A zoo entry's ``loss:``: a Keras loss name, or the MSE plus a weighted bone-length term.

``loss: mse`` (any Keras loss name, or a Keras-serialised loss with a ``class_name``) is what
``model.compile`` gets, as before. The mapping form names weighted terms::

    loss: {mse: 1.0, bone_length: 1.0}

- ``mse``: the compiled loss, at weight 1.0 (the only weight supported: ``val_loss`` stays the
  plain MSE every entry reports, so runs with and without the term compare).
- ``bone_length`` (a finite number >= 0; left out: ``training.bone_loss`` decides, 0 by
  default): the weight of :class:`motionzoo.bones.BoneLengthLoss`, added while training.

This is the same mechanism as ``training: {bone_loss: w}``, not a second one: ``build`` compiles
the MSE and puts the weight into the model's ``training_scheme.bone_loss``, which
``MotionModel.compute_loss`` reads. One model has one weight, so a config whose
``loss.bone_length`` and ``training.bone_loss`` are both set to different values is refused.

The term, as ``training.bone_loss`` has always computed it: per sample and frame, the length of
every link ``j -> parent(j)`` in the de-normalised prediction against its length in the target
frame, squared and divided by the mean spread of the position features (so it is in the MSE's
normalised units), averaged over links, frames and samples. Issue 19 words it as the mean
*absolute* change against the seed's skeleton; the two differ in that (a) it is squared, which
keeps its gradient smooth at zero and scales like the MSE beside it, and (b) it compares with
the target frame's lengths: on the rigid links those are the training skeleton's rest lengths
(the same value), and on a link whose length changes in the data (Bandai-Namco's root -> Hips)
the target's is still the right one where the seed's would not be. IJV_bones, the metric, stays
the absolute error against the seed.

Example:
    >>> loss_terms({"mse": 1.0, "bone_length": 0.5}, "my.yaml")
    ('mse', 0.5)
    >>> loss_terms("mae", "my.yaml")
    ('mae', None)
    >>> try:
    ...     loss_terms({"mse": 1.0, "bones": 1.0}, "my.yaml")
    ... except ValueError as error:
    ...     print(error)
    my.yaml: loss: unknown term 'bones'; the terms are ['mse', 'bone_length'] (e.g. loss:
    {mse: 1.0, bone_length: 1.0}; a plain Keras loss is written loss: NAME)
"""
from __future__ import annotations

import math
from typing import Any, Mapping

from motionzoo.models.config_values import ConfigError

__all__ = ["LOSS_TERMS", "check_loss", "loss_terms"]

#: The terms of the mapping form, in the order they are described.
LOSS_TERMS = ("mse", "bone_length")
_EXAMPLE = "loss: {mse: 1.0, bone_length: 1.0}"


def _prefix(where: str | Mapping[str, Any], keys: tuple[str, ...] = ("loss",)) -> str:
    """``where`` for a message: a source (``"my.yaml"``), or the overrides among ``keys`` that
    set the values at fault (``override loss={...}``)."""
    if not isinstance(where, Mapping):
        return str(where)
    named = [f"{k}={where[k]!r}" for k in keys if k in where]
    if not named:
        named = [f"{k}={v!r}" for k, v in where.items()]
        return f"config with override{'s' if len(named) > 1 else ''} {', '.join(named)}"
    return f"override{'s' if len(named) > 1 else ''} {', '.join(named)}"


def _is_terms(loss: Any) -> bool:
    # a Keras-serialised loss ({class_name: ..., config: ...}) is passed to compile as it is
    return isinstance(loss, Mapping) and "class_name" not in loss


def loss_terms(loss: Any, where: str | Mapping[str, Any] = "config") -> tuple[Any, float | None]:
    """What ``model.compile`` gets for a config's ``loss``, and the bone-length weight it sets.

    Args:
        loss: the config's ``loss`` value: a Keras loss (name or serialised), or the mapping
            ``{mse: 1.0, bone_length: w}``.
        where: where the config came from (put at the start of a message), or the overrides
            just applied.

    Returns:
        ``(compiled, weight)``: ``loss`` itself and None for a Keras loss; ``"mse"`` and the
        mapping's ``bone_length`` for the mapping form (None when it leaves ``bone_length``
        out: ``training.bone_loss`` alone decides then).

    Raises:
        ConfigError: an unknown term (naming it and the known ones), no ``mse`` or one of
            weight other than 1.0, or a ``bone_length`` that is not a finite number >= 0.

    Example:
        >>> loss_terms({"mse": 1, "bone_length": 2}, "my.yaml")
        ('mse', 2.0)
    """
    if not _is_terms(loss):
        return loss, None
    at = _prefix(where)
    unknown = [k for k in loss if k not in LOSS_TERMS]
    if unknown:
        raise ConfigError(f"{at}: loss: unknown term {', '.join(repr(k) for k in unknown)}; the terms "
                          f"are {list(LOSS_TERMS)} (e.g. {_EXAMPLE}; a plain Keras loss is "
                          f"written loss: NAME)")
    if "mse" not in loss:
        raise ConfigError(f"{at}: loss: the mapping needs the compiled term mse: 1.0, found the "
                          f"terms {list(loss)} (e.g. {_EXAMPLE})")
    mse = loss["mse"]
    if isinstance(mse, bool) or not isinstance(mse, (int, float)) or float(mse) != 1.0:
        raise ConfigError(f"{at}: loss.mse: expected 1.0 (the compiled MSE keeps weight 1, so "
                          f"val_loss stays the plain MSE; weigh the other terms instead), found "
                          f"{mse!r}")
    if "bone_length" not in loss:
        return "mse", None
    weight = loss["bone_length"]
    if isinstance(weight, bool) or not isinstance(weight, (int, float)) \
            or not (math.isfinite(weight) and weight >= 0):
        raise ConfigError(f"{at}: loss.bone_length: expected a finite number >= 0 (the weight "
                          f"of motionzoo.bones.BoneLengthLoss), found {weight!r}")
    return "mse", float(weight)


def check_loss(config: Mapping, where: str | Mapping[str, Any] = "config") -> tuple[Any, float | None]:
    """Check a config's ``loss`` and that it agrees with ``training.bone_loss``.

    Args:
        config: a model config (``loss`` and ``training`` may be absent).
        where: where it came from, or the overrides just applied (the message names the one
            at fault).

    Returns:
        ``(compiled, weight)`` as :func:`loss_terms`: the loss ``model.compile`` gets and the
        bone-length weight the loss sets (None: the loss does not set one, and
        ``training.bone_loss`` alone decides).

    Raises:
        ConfigError: as :func:`loss_terms`, or ``loss.bone_length`` and ``training.bone_loss``
            are both set and differ (one weight, two places).

    Example:
        >>> check_loss({"loss": {"mse": 1.0, "bone_length": 1.0}, "training": {"bone_loss": 1.0}})
        ('mse', 1.0)
    """
    compiled, weight = loss_terms(config.get("loss"), where)
    training = config.get("training")
    other = training.get("bone_loss") if isinstance(training, Mapping) else None
    # a malformed training.bone_loss gets TrainingScheme's own message
    if weight is not None and isinstance(other, (int, float)) and not isinstance(other, bool) \
            and float(other) != weight:
        raise ConfigError(f"{_prefix(where, ('loss', 'bone_loss'))}: loss.bone_length ({weight:g}) "
                          f"and training.bone_loss ({float(other):g}) are the same weight and "
                          f"differ; set it in one place (loss: {{mse: 1.0, bone_length: w}}, or "
                          f"loss: mse with training.bone_loss: w)")
    return compiled, weight
