"""Models: the zoo registry, ``MotionModel``, and the layers and activations they use.

Example:
    >>> import motionzoo
    >>> model = motionzoo.build("lstm3", input_dim=192)
    >>> model.count_params()
    20972192
"""
from motionzoo.models import activations
from motionzoo.models.base import MotionModel
from motionzoo.models.layers import ForwardKinematics, MotionGRU, MotionLSTM
from motionzoo.models.registry import (
    ZOO_CONFIG_DIR,
    ConfigError,
    build,
    get_config,
    list_models,
    model_config,
    register_builder,
    register_model,
    resolve_config,
    valid_overrides,
)

# isort: split
from motionzoo.models import (  # noqa: F401  (register the builders, last)
    classifier,  # classifier_gru's (motionzoo.models.classifier)
    zoo,  # the zoo's generators
)

__all__ = [
    "ConfigError",
    "ForwardKinematics",
    "MotionGRU",
    "MotionLSTM",
    "MotionModel",
    "ZOO_CONFIG_DIR",
    "activations",
    "build",
    "get_config",
    "list_models",
    "model_config",
    "register_builder",
    "register_model",
    "resolve_config",
    "valid_overrides",
]
