"""The zoo's builders: the paper's LSTM1/2/3 and the variants around them.

Each entry is a ``motionzoo/zoo_configs/<name>.yaml`` that names its builder (``stacked_rnn``,
``lstm3_fk`` or ``zero_velocity``) and usually inherits from another entry (``base: lstm3``);
the builders below read every value from that config (no defaults here), so the YAML files are
the single source of truth. ``motionzoo.build(name)`` is the way to use them.
"""
from __future__ import annotations

from typing import Any, Mapping

import keras
import numpy as np

from motionzoo.data.labels import LabelError
from motionzoo.models.base import MotionModel
from motionzoo.models.conditioning import LabelConditioning
from motionzoo.models.heads import GaussianHead, MixtureDensityHead
from motionzoo.models.layers.kinematics import ForwardKinematics
from motionzoo.models.layers.recurrent import MotionGRU, MotionLSTM
from motionzoo.models.registry import ConfigError, register_builder, register_zoo_entries

_CELLS = {"lstm": MotionLSTM, "gru": MotionGRU}
# Fields only one kind of cell takes.
_CELL_ONLY = {"lstm": ("unit_forget_bias",), "gru": ("reset_after",)}


def _field(cfg: Mapping, key: str) -> Any:
    arch = cfg["architecture"]
    if key not in arch:
        raise ConfigError(f"config {cfg['name']!r}: architecture is missing field {key!r} "
                          f"(builder {cfg['builder']!r} needs it)")
    return arch[key]


def _units(cfg: Mapping) -> list[int]:
    n_layers, units = int(_field(cfg, "layers")), _field(cfg, "units")
    units = [int(units)] * n_layers if np.ndim(units) == 0 else [int(u) for u in units]
    if len(units) != n_layers or n_layers < 1:
        raise ConfigError(f"config {cfg['name']!r}: `units` must be one int or one per layer "
                          f"({n_layers} layers), got {_field(cfg, 'units')!r}")
    return units


def _recurrent_stack(cfg: Mapping) -> list[keras.layers.Layer]:
    """The stacked recurrent layers: all but the last return sequences (unless sequence mode)."""
    cell = _field(cfg, "cell")
    if cell not in _CELLS:
        raise ConfigError(f"config {cfg['name']!r}: architecture.cell must be one of "
                          f"{sorted(_CELLS)}, got {cell!r}")
    sequence = _field(cfg, "output_mode") == "sequence"
    units = _units(cfg)
    common = {key: _field(cfg, key) for key in (
        "activation", "recurrent_activation", "kernel_initializer", "recurrent_initializer",
        "bias_initializer") + _CELL_ONLY[cell]}
    return [
        _CELLS[cell](u, return_sequences=sequence or i < len(units) - 1, name=f"{cell}_{i + 1}",
                     **common)
        for i, u in enumerate(units)
    ]


def _dense(cfg: Mapping, units: int, name: str) -> keras.layers.Dense:
    return keras.layers.Dense(units, activation=_field(cfg, "output_activation"),
                              kernel_initializer=_field(cfg, "output_kernel_initializer"),
                              bias_initializer=_field(cfg, "output_bias_initializer"), name=name)


def _output_head(cfg: Mapping, units: int, name: str) -> keras.layers.Layer:
    """The head the entry's ``architecture.output_head`` names: ``deterministic`` (also when
    the field is left out, as every entry before stochastic heads) is ``Dense(units)``;
    ``gaussian`` a :class:`GaussianHead`; ``mdn`` a :class:`MixtureDensityHead` of
    ``architecture.mixtures`` components."""
    kind = cfg["architecture"].get("output_head", "deterministic")
    if kind == "deterministic":
        return _dense(cfg, units, name)
    if _field(cfg, "output_activation") not in (None, "linear"):
        raise ConfigError(f"config {cfg['name']!r}: output_head {kind!r} predicts the parameters of "
                          f"a distribution and needs output_activation: linear, found "
                          f"{_field(cfg, 'output_activation')!r}")
    init = dict(kernel_initializer=_field(cfg, "output_kernel_initializer"),
                bias_initializer=_field(cfg, "output_bias_initializer"), name=name)
    if kind == "gaussian":
        return GaussianHead(units, **init)
    if kind == "mdn":
        return MixtureDensityHead(units, mixtures=_field(cfg, "mixtures"), **init)
    raise ConfigError(f"config {cfg['name']!r}: architecture.output_head must be one of "
                      f"deterministic, gaussian, mdn; found {kind!r}")


def _conditioning(cfg: Mapping) -> LabelConditioning | None:
    """The entry's label conditioning: ``architecture.label_embedding`` values per field of its
    ``data.labels`` (fitted: a preset with fixed vocabularies, or the training data's, which
    ``build(..., dataset=train)`` passes). None without ``label_embedding``: labels alone are
    only recorded by a run (for evaluation), the model does not take them."""
    if "label_embedding" not in cfg["architecture"]:
        return None
    labels = (cfg.get("data") or {}).get("labels")
    if labels is None:
        raise ConfigError(f"config {cfg['name']!r}: architecture.label_embedding conditions the "
                          f"model on labels, and data.labels is missing (e.g. labels: bandai)")
    try:
        return LabelConditioning(labels, embedding_dim=_field(cfg, "label_embedding"))
    except LabelError as err:
        raise ConfigError(f"config {cfg['name']!r}: data.labels: {err}") from None


def _model(cfg: Mapping, recurrent, head, *, input_dim: int, window, residual=None) -> MotionModel:
    return MotionModel(recurrent, head, output_mode=_field(cfg, "output_mode"),
                       residual=_field(cfg, "residual") if residual is None else residual,
                       input_dim=input_dim, window=window, zoo_config=dict(cfg),
                       training_scheme=cfg.get("training"), conditioning=_conditioning(cfg),
                       name=cfg["name"])


@register_builder("stacked_rnn")
def stacked_rnn(cfg: Mapping, *, input_dim: int, window=None, **_) -> MotionModel:
    """Stacked LSTM/GRU layers and a Dense(3J) head, as the config describes: the paper's
    LSTM1/2/3 and every zoo entry built like them (their YAMLs say ``builder: stacked_rnn``).

    Args:
        cfg: resolved config (``architecture``: cell, layers, units, activation,
            recurrent_activation, kernel/recurrent/bias initialisers, unit_forget_bias (LSTM) or
            reset_after (GRU), output_activation, output_kernel/bias_initializer, output_mode,
            residual).
        input_dim: features per frame; the head predicts the same number.
        window: window length recorded on the model.
    """
    return _model(cfg, _recurrent_stack(cfg), [_output_head(cfg, input_dim, "output")],
                  input_dim=input_dim, window=window)


def _normalizer_affine(normalizer, n_features: int) -> tuple[list[float], list[float]] | None:
    """Per-feature ``(scale, shift)`` with ``normalizer.transform(x) == x * scale + shift``."""
    if normalizer is None:
        return None
    zeros, ones = np.zeros((1, n_features)), np.ones((1, n_features))
    shift = np.asarray(normalizer.transform(zeros), dtype="float64").reshape(-1)
    scale = np.asarray(normalizer.transform(ones), dtype="float64").reshape(-1) - shift
    twos = np.asarray(normalizer.transform(2 * ones), dtype="float64").reshape(-1)
    if shift.shape != (n_features,) or not np.allclose(twos, shift + 2 * scale, atol=1e-5):
        raise ConfigError("lstm3_fk needs a per-feature affine normaliser (x * scale + shift); "
                          f"{type(normalizer).__name__}.transform is not one")
    return scale.tolist(), shift.tolist()


@register_builder("lstm3_fk")
def lstm3_fk(cfg, *, input_dim: int, window=None, skeleton=None, normalizer=None,
             **_) -> MotionModel:
    """LSTM3 predicting joint rotations and root position, turned into positions by FK.

    The head predicts a continuous 6D rotation per joint (Zhou et al. 2019, "On the Continuity
    of Rotation Representations in Neural Networks") and the root position; a differentiable
    forward-kinematics layer with the skeleton's bone offsets gives the joint positions, so bone
    lengths (hence IJV) are exact by construction. The loss stays on positions. The skeleton
    (names, parents, offsets) and the normaliser's affine map are in the layer's config and
    survive saving.

    Needs ``skeleton=`` (or a ``dataset=`` with one); when the data are normalised pass the
    ``normalizer`` (or the dataset) so positions come out in the data's units.
    """
    if skeleton is None:
        raise ConfigError("lstm3_fk needs the skeleton: build('lstm3_fk', skeleton=...) or "
                          "build('lstm3_fk', dataset=...) with a dataset that has .skeleton")
    names, parents = list(skeleton.names), np.asarray(skeleton.parents).tolist()
    offsets = np.asarray(skeleton.offsets, dtype="float64")
    if input_dim != 3 * len(names):
        raise ConfigError(f"lstm3_fk: input_dim {input_dim} does not match the skeleton's "
                          f"{len(names)} joints (3 * J = {3 * len(names)})")
    if cfg["architecture"].get("output_head", "deterministic") != "deterministic":
        raise ConfigError(f"config {cfg['name']!r}: lstm3_fk's head is forward kinematics; "
                          f"output_head {cfg['architecture']['output_head']!r} is for builder "
                          f"stacked_rnn")
    affine = _normalizer_affine(normalizer, input_dim)
    fk = ForwardKinematics(names, parents, offsets, output_scale=affine and affine[0],
                           output_shift=affine and affine[1], name="forward_kinematics")
    head = [_dense(cfg, 6 * len(names) + 3, "rotations"), fk]
    return _model(cfg, _recurrent_stack(cfg), head, input_dim=input_dim, window=window)


@register_builder("zero_velocity")
def zero_velocity(cfg, *, input_dim: int, window=None, **_) -> MotionModel:
    """The zero-velocity baseline: predicts that the next frame equals the last one.

    Martinez, Black and Romero (2017) showed it is hard to beat on short-term prediction.
    No trainable weights; it compiles, and ``fit`` leaves it unchanged.
    """
    return _model(cfg, [], [], input_dim=input_dim, window=window)


# every zoo_configs/<name>.yaml is an entry; its `builder:` names one of the builders above
register_zoo_entries()
