"""Process setup done once at import, before anything imports Keras: the backend and memory.

motionzoo's fast recurrent layers are written against torch, so the package
selects the torch backend when ``KERAS_BACKEND`` is unset. If Keras was already
imported with another backend we cannot switch it, so we say so clearly.

On Linux with glibc it also keeps freed training buffers for reuse (:func:`tune_cpu_memory`).
"""
from __future__ import annotations

import ctypes
import os
import platform
import sys

MEMORY_ENV = "MOTIONZOO_CPU_MEMORY"
#: glibc's mallopt parameters, and the values set: buffers up to 32 MiB (glibc's largest mmap
#: threshold) come from the heap, and up to 1 GiB of freed heap is kept rather than returned
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
MMAP_THRESHOLD, TRIM_THRESHOLD = 32 << 20, 1 << 30
#: whether :func:`tune_cpu_memory` set the thresholds in this process
CPU_MEMORY = {"mallopt": False}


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


def tune_cpu_memory() -> bool:
    """Keep a training step's freed buffers for the next step instead of returning them to the OS.

    A training step allocates and frees the same buffers of several MiB every step (gates,
    products, gradients). glibc hands large freed blocks back to the OS, so every step
    page-faults them in again: about 25,000 faults a step for the zoo's 2 x 512 stack at the
    bar's size (137,000 for ``torch.nn.LSTM``). Kept, that step is 1.10x faster (1.08x for
    ``torch.nn.LSTM``) and the ``lstm3_long_small`` recipe's 0-6%
    (``python benchmarks/memory_reuse.py``). This sets glibc's ``M_MMAP_THRESHOLD`` to 32 MiB
    (its largest) and ``M_TRIM_THRESHOLD`` to 1 GiB with ``mallopt``: the process keeps up to
    1 GiB of freed memory for reuse. Set ``MOTIONZOO_CPU_MEMORY=0`` before importing motionzoo
    to keep the C library's defaults. Elsewhere than Linux with glibc nothing changes.

    Returns:
        Whether the thresholds were set (also in :data:`CPU_MEMORY`).

    Example:
        >>> isinstance(tune_cpu_memory(), bool)
        True
    """
    setting = os.environ.get(MEMORY_ENV, "1").strip()
    if setting not in ("0", "1"):
        raise ValueError(f"{MEMORY_ENV} must be 0 (the C library's defaults) or 1; found {setting!r}")
    if setting == "0" or not sys.platform.startswith("linux") or platform.libc_ver()[0] != "glibc":
        return CPU_MEMORY["mallopt"]
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    CPU_MEMORY["mallopt"] = bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(
        mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD))
    return CPU_MEMORY["mallopt"]
