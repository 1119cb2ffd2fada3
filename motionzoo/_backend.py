"""Keras backend selection, done once before anything imports Keras.

motionzoo's fast recurrent layers are written against torch, so the package
selects the torch backend when ``KERAS_BACKEND`` is unset. If Keras was already
imported with another backend we cannot switch it, so we say so clearly.
"""
from __future__ import annotations

import os
import sys


class BackendError(RuntimeError):
    """Keras is running on a backend other than torch."""


def ensure_torch_backend() -> None:
    """Select the torch backend for Keras and enable flush-to-zero for denormals.

    Denormal floats make the first training steps of the paper's LSTMs 12-16x
    slower on CPU at the paper's initialisation; flushing them costs nothing.
    """
    os.environ.setdefault("KERAS_BACKEND", "torch")
    if "keras" in sys.modules:
        import keras

        backend = keras.backend.backend()
        if backend != "torch":
            raise BackendError(
                f"motionzoo needs Keras' torch backend, but Keras was already imported "
                f"with the {backend!r} backend. Import motionzoo before keras, or set "
                f"KERAS_BACKEND=torch before starting Python."
            )
    elif os.environ["KERAS_BACKEND"] != "torch":
        raise BackendError(
            f"motionzoo needs Keras' torch backend, but KERAS_BACKEND="
            f"{os.environ['KERAS_BACKEND']!r}. Unset it or set KERAS_BACKEND=torch."
        )
    import torch

    torch.set_flush_denormal(True)
