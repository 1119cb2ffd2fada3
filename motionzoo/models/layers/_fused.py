"""The LSTM cell's pointwise work per frame as one compiled op, built for this machine at first use.

A frame of an LSTM layer is one GEMM and then pointwise work: the gate activations, the cell
update and ``h = o tanh(c)`` (seven torch ops), and in a feedback unroll's backward about ten
more. At ``lstm3_long_small``'s size (batch 64, 256 units) each op costs 10-35 us, mostly
dispatch and passes over memory, so the pointwise work was a quarter of an auto-conditioned
training step. ``_fused_lstm.cpp`` does each in one pass over the batch rows with ATen's
vectorised float math (the Sleef ``exp`` of torch's own CPU kernels, and a tanh to 1.5 ulp that
is three times faster than Sleef's: the forward's two tanh a unit were most of its pointwise
time). The formulas are the unfused path's; results agree to float32 rounding
(tests/test_fused_lstm.py). The ops:

- ``cell_forward``: the forward of a frame for both gate layouts (the sequence kernel's Keras
  order i, f, c, o and the feedback unroll's i, f, o, c), adding a bias or the step's product
  on the way;
- ``tanh``: its tanh, for tests;
- ``feedback_backward``: the feedback step's backward (dz and the previous cell's gradient);
- ``sequence_backward_cell``: one step of the sequence kernel's backward from its saved gates
  (the factors and the step's gradients in one pass, while the step's gates are in cache);
- ``sequence_forward`` / ``sequence_backward``: the sequence kernel's loops over all steps, each
  step's GEMM on :class:`._gemm.StepGemm`'s path (:meth:`._gemm.StepGemm.native`) and the cell
  ops above, from C++ (the Python loops cost about 12 us a step; the results are theirs, bit for
  bit);
- ``feedback_sequence_forward`` / ``feedback_sequence_backward``: a feedback unroll's frame
  loop (:class:`._feedback._NativeFrames`; per frame ``feedback_frame_forward`` /
  ``feedback_frame_backward`` through every layer), ``stepper_frame``: a generated frame's
  LSTM layers (:class:`motionzoo.models.stepper.FrameStepper`), each from C++ on the layers'
  GEMM paths;
- ``transpose``: a row-major copy of a matrix's transpose, optionally with rows of ones below
  (:func:`._gemm.contiguous`, :func:`._gemm.weight_gradient`): 2-4x torch's copy of a transposed
  view, which the oneDNN products needed for every weight gradient and recurrent weight.

The op is compiled with ``torch.utils.cpp_extension`` (a C++ compiler and ninja are needed) for
the ISA torch runs here (``torch.backends.cpu.get_cpu_capability()``: AVX2 or AVX-512; on other
CPUs the unfused ops are used), once per machine, into
``$MOTIONZOO_CACHE_DIR/extensions`` (default ``~/.cache/motionzoo``), keyed by the ISA, the torch
version and the source (about 30-40 s the first time, then an import of about 50 ms). The build
is code, so it is created owner-only and imported only while it and its directory are owned by
this user and writable by no one else. Where it cannot be built or imported the layers keep
their unfused ops, with one warning. ``MOTIONZOO_FUSED=0`` turns it off, ``1``
makes a failed build an error. Only float32 CPU tensors take it; float64, bfloat16 and CUDA
tensors run the unfused ops.

Example:
    >>> import torch
    >>> ops = lstm_pointwise()          # None where it cannot be built  # doctest: +SKIP
"""
from __future__ import annotations

import functools
import hashlib
import os
import shutil
import sys
import warnings
from pathlib import Path
from types import ModuleType

import torch

ENV = "MOTIONZOO_FUSED"
SOURCE = Path(__file__).with_name("_fused_lstm.cpp")
#: the compiler flags per torch CPU capability (ATen's vector types select their ISA by macro)
ISA_FLAGS = {
    "AVX2": ["-mavx2", "-mfma", "-DCPU_CAPABILITY_AVX2", "-DCPU_CAPABILITY=AVX2"],
    "AVX512": ["-mavx512f", "-mavx512bw", "-mavx512vl", "-mavx512dq", "-mfma",
               "-DCPU_CAPABILITY_AVX512", "-DCPU_CAPABILITY=AVX512"],
}
#: written beside a build once it has loaded (a build in progress has none)
READY = "READY"
#: gate codes of the C++ side
GATE_CODES = {"sigmoid": 0, "hard_sigmoid_keras2": 1, "clamp": 2}


def _setting() -> str:
    value = os.environ.get(ENV, "auto").strip().lower()
    if value not in ("0", "1", "auto"):
        raise ValueError(f"{ENV} must be 0 (off), 1 (on; a failed build is an error) or auto; "
                         f"found {os.environ[ENV]!r}")
    return value


def build_directory(isa: str) -> Path:
    """Where this machine's build lives: keyed by the ISA, the torch version and the source."""
    from motionzoo.data.cache import default_cache_dir

    digest = hashlib.sha256(SOURCE.read_bytes() + f"{isa} {torch.__version__}".encode()).hexdigest()[:12]
    return default_cache_dir() / "extensions" / f"lstm_pointwise-{isa.lower()}-{digest}"


@functools.lru_cache(maxsize=None)
def lstm_pointwise() -> ModuleType | None:
    """The compiled op module, or None (turned off, no compiler, an ISA without a build, or a
    failed build: one warning)."""
    setting = _setting()
    if setting == "0":
        return None
    isa = torch.backends.cpu.get_cpu_capability()
    why = None
    if isa not in ISA_FLAGS:
        why = f"no vectorised build for this CPU's ISA ({isa})"
    elif shutil.which(os.environ.get("CXX", "c++")) is None:
        why = "no C++ compiler (c++, or $CXX) on PATH"
    else:
        from torch.utils import cpp_extension

        if not cpp_extension.is_ninja_available():
            why = "ninja is not installed"
    if why is None:
        directory = build_directory(isa)
        name = f"motionzoo_lstm_pointwise_{isa.lower()}"
        try:
            built = _import_built(directory)
            if built is not None:
                return built
            directory.mkdir(mode=0o700, parents=True, exist_ok=True)   # code: private to its owner
            from torch.utils.cpp_extension import load

            print(f"motionzoo: building the fused LSTM step for {isa} once (about 40 s) in "
                  f"{directory}", file=sys.stderr, flush=True)
            module = load(name=name, sources=[str(SOURCE)], build_directory=str(directory), verbose=False,
                          extra_cflags=["-O3", "-ffp-contract=off", "-fopenmp", *ISA_FLAGS[isa]],
                          extra_ldflags=["-fopenmp"])
            # later processes import the library it loaded directly (torch may have versioned its name)
            (directory / READY).write_text(Path(module.__file__).name + "\n")
            return module
        except Exception as error:   # a compiler error, a read-only cache, a foreign build, ...
            why = f"the build or its import failed ({type(error).__name__}: {str(error).strip()[:300]})"
    if setting == "1":
        raise RuntimeError(f"motionzoo: {ENV}=1 but the fused LSTM step cannot be used: {why}")
    if isa in ISA_FLAGS:   # CPUs without a build are not told about it every time
        warnings.warn(f"motionzoo: the LSTM layers run their unfused pointwise ops: {why} "
                      f"(set {ENV}=0 to silence this)", RuntimeWarning, stacklevel=2)
    return None


def _import_built(directory: Path) -> ModuleType | None:
    """The module a finished build left (its READY mark is written after it loaded once), or
    None. Importing the .so takes milliseconds; ``cpp_extension.load`` checks the build with
    ninja first (about 5 s a process)."""
    ready = directory / READY
    if not ready.is_file():
        return None
    library = directory / ready.read_text().strip()
    if library.parent != directory or library.suffix != ".so" or not library.is_file():
        return None
    # whoever can write here decides the code imported: only our own, not writable by others
    for path in (directory, ready, library):
        if not _private(path):
            raise PermissionError(f"{path} is not owned by this user or is writable by others; "
                                  f"the fused LSTM step is not imported from it (remove {directory} "
                                  f"to build it again)")
    import importlib.util

    # the module's name is its file's (PyInit_<name>; torch names a rebuilt one name_v1)
    spec = importlib.util.spec_from_file_location(library.stem, library)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _private(path: Path) -> bool:
    info = path.stat()
    return (not hasattr(os, "getuid") or info.st_uid == os.getuid()) and not info.st_mode & 0o022


def usable(*tensors: torch.Tensor) -> ModuleType | None:
    """The op module where every tensor is float32 on the CPU (and the module exists), else None."""
    if not all(t.dtype == torch.float32 and t.device.type == "cpu" for t in tensors):
        return None
    return lstm_pointwise()
