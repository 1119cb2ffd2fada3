"""motionzoo: recurrent models of motion capture data, after Khan et al. (2017).

BVH files become joint positions, 200-frame windows train stacked LSTMs to
predict the next frame, generation feeds each prediction back, and IJV / MID /
energy measure how real the result is.

Importing motionzoo selects Keras' torch backend when ``KERAS_BACKEND`` is unset,
calls ``torch.set_flush_denormal(True)`` (denormals slow the paper's LSTMs
12-16x on CPU) and, on Linux with glibc, keeps up to 1 GiB of freed memory for reuse
(training steps stop page-faulting their buffers in again:
``motionzoo._backend.tune_cpu_memory``; ``MOTIONZOO_CPU_MEMORY=0`` turns it off).
The other public names are loaded on first use.

Example:
    >>> import motionzoo
    >>> motion = motionzoo.read_bvh("01_01.bvh")            # doctest: +SKIP
    >>> motion.positions().shape                            # doctest: +SKIP
    (2752, 31, 3)
"""
from __future__ import annotations

import importlib
from typing import Any

from motionzoo._backend import BackendError, ensure_torch_backend, tune_cpu_memory

tune_cpu_memory()
ensure_torch_backend()

# Registers every serialisable layer, activation and model, so that keras.saving.load_model
# needs no custom_objects once motionzoo is imported.
import motionzoo.models  # noqa: E402,F401

__version__ = "0.2.0"

# public name -> module that defines it
_EXPORTS = {
    "BVHError": "motionzoo.bvh",
    "Motion": "motionzoo.bvh",
    "Skeleton": "motionzoo.bvh",
    "read_bvh": "motionzoo.bvh",
    "write_bvh": "motionzoo.bvh",
    "positions_to_bvh": "motionzoo.bvh",
    "MotionSequence": "motionzoo.data",
    "Normalizer": "motionzoo.data",
    "split": "motionzoo.data",
    "retarget": "motionzoo.data.retarget",
    "build": "motionzoo.models",
    "list_models": "motionzoo.models",
    "model_config": "motionzoo.models",
    "get_config": "motionzoo.models",   # deprecated alias of model_config
    "register_model": "motionzoo.models",
    "generate": "motionzoo.synthesis",
    "classify": "motionzoo.presets",   # models.classifier.classify, also given a preset's name
    "load": "motionzoo.presets",
    "list_presets": "motionzoo.presets",
    "Conventions": "motionzoo.conventions",
    "evaluate_models": "motionzoo.evaluation",
    "MotionQuality": "motionzoo.callbacks",
    "TrainingSchedule": "motionzoo.callbacks",
}
_SUBMODULES = ("bvh", "data", "datasets", "models", "metrics", "callbacks", "synthesis",
               "evaluation", "plots", "cli", "presets", "conventions", "runs", "training", "export")

__all__ = sorted(_EXPORTS) + list(_SUBMODULES) + ["BackendError", "__version__"]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        module = importlib.import_module(f"motionzoo.{name}")
        globals()[name] = module
        return module
    raise AttributeError(f"module 'motionzoo' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
