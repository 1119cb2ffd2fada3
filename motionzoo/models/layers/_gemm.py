"""Per-machine choice of the recurrent kernels' per-step GEMM, timed once and cached on disk.

Every time step of an LSTM / GRU multiplies a small (B, K) state by the same (K, N) weights.
Which CPU routine does that fastest depends on the machine (AVX2 or AVX-512, cache sizes, MKL
and oneDNN versions), so at first use, per process and per shape class, the candidate paths
are timed on a few steps of random data and the fastest is kept (a shape class is the
operation, dtype, B x K x N and the thread count):

- ``"packed"``: MKL's packed GEMM, weights packed once for batch B (float32 CPU builds with MKL);
- ``"mm"``: ``torch.mm`` / ``addmm_`` on the (K, N) weights;
- ``"linear"``: ``torch.nn.functional.linear`` on weights transposed once to (N, K);
- ``"onednn"``: oneDNN's inner product on weights reordered once for batch B
  (``torch.ops.mkldnn._linear_pointwise``, the op ``torch.compile`` emits on CPU);
- ``"bf16"``: a bfloat16 GEMM, offered only for bfloat16 tensors (a ``mixed_bfloat16`` policy)
  on CPUs with ``avx512_bf16`` or ``amx_bf16``. Elsewhere bfloat16 tensors run the float32
  paths on float32 copies (the product is rounded to bfloat16 once, as a bfloat16 GEMM with
  float32 accumulation does); float32 tensors never go through bfloat16.

All float32 paths compute the same sum in another order: they differ by float32 rounding only.
:func:`matmul` makes the same choice (``mm`` or oneDNN) for the products over all steps at
once (input projections, weight and input gradients), per shape and operand layout.
:func:`choose_sequence` makes the same kind of choice between the zoo's LSTM kernel and
torch's fused one (``torch._VF.lstm``, oneDNN on CPU) for sigmoid-gated layers. Timings jitter
on a busy machine, so another path must beat the default (``"mm"``, ``"kernel"``) by 3 %
(:data:`MARGIN`) to be chosen.

The choices are cached in ``$MOTIONZOO_CACHE_DIR`` (default ``~/.cache/motionzoo``, the
position cache's directory) in ``gemm-<digest>.json``, keyed by the CPU model, its ISA flags
and the torch version (:func:`machine_key`), with the candidates it was timed among: a file
of another version or other candidates is timed again and rewritten (a path added later is
then timed too); a corrupt file is ignored with a warning and rewritten; delete it to time
again. ``MOTIONZOO_GEMM=packed|mm|linear|onednn|bf16`` forces a GEMM path and
``MOTIONZOO_LSTM=kernel|torch`` the sequence implementation, for every shape, without timing.

Example:
    >>> import torch
    >>> w = torch.randn(8, 32)
    >>> gemm = StepGemm(w, batch=4, op="add")
    >>> out = torch.zeros(4, 32)
    >>> _ = gemm.add_to(out, torch.ones(4, 8))
    >>> bool(torch.allclose(out, torch.ones(4, 8) @ w, atol=1e-5))
    True
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import platform
import time
import warnings
from pathlib import Path
from typing import Callable

import torch

GEMM_PATHS = ("packed", "mm", "linear", "onednn", "bf16")
SEQUENCE_IMPLS = ("kernel", "torch")
GEMM_ENV, SEQUENCE_ENV = "MOTIONZOO_GEMM", "MOTIONZOO_LSTM"
#: 2: the file records the candidates it was timed among (a cache timed before a path existed
#: kept choosing without it: oneDNN, 1.3x mm at generation's 32 x 2000 x 4000, was never timed)
#: 3: the kernels' sequence-level products got their own choice (:func:`matmul`), so the
#: kernel-or-torch choices timed against the old kernel are timed again
#: 4: oneDNN's products take transposed operands through the fused transpose (a faster copy),
#: so the choices timed with torch's copy are timed again
CACHE_VERSION = 4
#: the ISA flags of /proc/cpuinfo that decide which GEMM is fastest (part of the cache key)
ISA_FLAGS = ("avx", "avx2", "fma", "avx512f", "avx512bw", "avx512vl", "avx512_vnni",
             "avx512_bf16", "avx512_fp16", "amx_tile", "amx_bf16", "amx_int8", "asimd", "sve")
_BF16_ISA = ("avx512_bf16", "amx_bf16")

_CHOICES: dict[str, str] = {}   # this process's choices, by shape class
_SOURCES: dict[str, str] = {}   # ... and whether each was "timed" or read from the "cache"
_DISK: dict[str, str] | None = None   # the disk cache, read once per process
_WARNED: set[str] = set()


# ------------------------------------------------------------------------ the machine
def cpu_info(path: str | os.PathLike = "/proc/cpuinfo") -> dict:
    """The CPU's model name and which of :data:`ISA_FLAGS` it has.

    Args:
        path: the cpuinfo file (Linux); elsewhere the model is ``platform.processor()``.

    Returns:
        ``{"model": str, "isa": sorted list of flags}``.

    Example:
        >>> sorted(cpu_info())
        ['isa', 'model']
    """
    model, flags = "", set()
    try:
        text = Path(path).read_text(encoding="utf-8", errors="replace")
    except OSError:
        text = ""
    for line in text.splitlines():
        name, _, value = line.partition(":")
        name = name.strip().lower()
        if name in ("model name", "cpu model") and not model:
            model = value.strip()
        elif name in ("flags", "features") and not flags:
            flags = set(value.split())
    return {"model": model or platform.processor() or platform.machine(),
            "isa": sorted(flags & set(ISA_FLAGS))}


@functools.lru_cache(maxsize=None)
def machine_key() -> dict:
    """What the cached choices depend on: ``{"cpu", "isa", "torch"}`` (CPU model, ISA flags,
    torch version)."""
    info = cpu_info()
    return {"cpu": info["model"], "isa": info["isa"], "torch": torch.__version__}


def has_bf16_isa() -> bool:
    """Whether the CPU has bfloat16 GEMM instructions (``avx512_bf16`` or ``amx_bf16``)."""
    return any(flag in machine_key()["isa"] for flag in _BF16_ISA)


# ------------------------------------------------------------------------ the paths
def contiguous(t: torch.Tensor) -> torch.Tensor:
    """``t`` in row-major order: itself when it is; a transposed view of a float32 CPU matrix
    through the fused op's blocked transpose (2-4x torch's copy of a transposed view at the
    kernels' shapes), anything else (a tensor autograd records, too) through ``t.contiguous()``.

    Example:
        >>> a = torch.arange(6.0).view(2, 3)
        >>> torch.equal(contiguous(a.t()), a.t().contiguous())
        True
    """
    if t.is_contiguous():
        return t
    if (t.dim() == 2 and t.stride(0) == 1 and t.dtype == torch.float32 and t.device.type == "cpu"
            and not (t.requires_grad and torch.is_grad_enabled())):   # the op has no backward
        from motionzoo.models.layers import _fused

        ops = _fused.lstm_pointwise()
        if ops is not None:
            return ops.transpose(t.t())
    return t.contiguous()


def _probe(fn) -> bool:
    try:
        return bool(fn())
    except (AttributeError, RuntimeError, NotImplementedError):
        return False


def _mkl_ok() -> bool:
    w = torch.ones(3, 2)
    packed = torch.ops.mkl._mkl_reorder_linear_weight(w, 1)
    return torch.allclose(torch.ops.mkl._mkl_linear(torch.ones(1, 2), packed, w, None, 1),
                          torch.full((1, 3), 2.0))


def _onednn_ok() -> bool:
    if not torch.backends.mkldnn.is_available():
        return False
    w = torch.ones(3, 2)
    packed = torch.ops.mkldnn._reorder_linear_weight(w, 1)
    y = torch.ops.mkldnn._linear_pointwise(torch.ones(1, 2), packed, None, "none", [], "")
    return y.layout == torch.strided and torch.allclose(y, torch.full((1, 3), 2.0))


@functools.lru_cache(maxsize=None)
def available() -> dict[str, bool]:
    """Which of the float32 CPU paths this torch build has (probed once)."""
    return {"packed": _probe(_mkl_ok), "mm": True, "linear": True, "onednn": _probe(_onednn_ok)}


def candidates(dtype: torch.dtype, device: torch.device | str = "cpu") -> tuple[str, ...]:
    """The GEMM paths worth timing for tensors of ``dtype`` on ``device``."""
    if torch.device(device).type != "cpu" or dtype not in (torch.float32, torch.bfloat16):
        return ("mm",)
    paths = tuple(p for p in GEMM_PATHS[:4] if available()[p])
    return paths + ("bf16",) if dtype == torch.bfloat16 and has_bf16_isa() else paths


class StepGemm:
    """``x @ w`` (or ``out += x @ w``) for many (batch, K) ``x`` against one fixed ``w`` (K, N).

    The path is the machine's choice for this shape (:func:`choose`) unless given; weights are
    prepared for it once (packed, reordered, transposed or cast), so build one per sequence.

    Args:
        w: (K, N) weights.
        batch: the rows of every ``x`` (another row count falls back to ``torch.mm``).
        op: ``"mm"`` (the product is used on its own) or ``"add"`` (accumulated into a buffer
            with :meth:`add_to`); each is timed as used.
        path: one of :data:`GEMM_PATHS` to skip the choice.

    Example:
        >>> gemm = StepGemm(torch.eye(3), batch=2, path="mm")
        >>> gemm(torch.ones(2, 3)).tolist()
        [[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]]
    """

    def __init__(self, w: torch.Tensor, batch: int, op: str = "mm", path: str | None = None):
        self.batch, self.dtype = int(batch), w.dtype
        K, N = w.shape
        self.path = path or choose(self.batch, K, N, w.dtype, w.device, op)
        # bfloat16 on CPU without the "bf16" path: float32 compute on float32 copies
        self.cast = w.device.type == "cpu" and w.dtype == torch.bfloat16 and self.path != "bf16"
        w = w.float() if self.cast else w
        self.w = self.wt = self.packed = None
        if self.path in ("mm", "bf16"):
            self.w = contiguous(w)  # strided views are ~1.5x slower
        else:
            self.wt = contiguous(w.t())  # (N, K): a linear layer's weight
        if self.path == "packed" and self.batch > 0:
            self.packed = torch.ops.mkl._mkl_reorder_linear_weight(self.wt, self.batch)
        elif self.path == "onednn" and self.batch > 0:
            self.packed = torch.ops.mkldnn._reorder_linear_weight(self.wt, self.batch)

    def _product(self, x: torch.Tensor, bias: torch.Tensor | None = None) -> torch.Tensor:
        if self.cast:
            x = x.float()
            bias = None if bias is None else bias.float()
        if self.w is not None:
            return torch.mm(x, self.w) if bias is None else torch.addmm(bias, x, self.w)
        if self.packed is None or x.shape[0] != self.batch:
            return torch.nn.functional.linear(x, self.wt, bias)
        x = x if x.is_contiguous() else x.contiguous()
        if self.path == "packed":
            return torch.ops.mkl._mkl_linear(x, self.packed, self.wt, bias, self.batch)
        return torch.ops.mkldnn._linear_pointwise(x, self.packed, bias, "none", [], "")

    def __call__(self, x: torch.Tensor, bias: torch.Tensor | None = None) -> torch.Tensor:
        """``x @ w`` (``+ bias``, added inside the product where the path can)."""
        y = self._product(x, bias)
        return y.to(self.dtype) if self.cast else y

    #: the fused extension's codes of the paths (``_fused_lstm.cpp``'s ``GemmKind``)
    NATIVE_KINDS = {"mm": 0, "linear": 1, "onednn": 2, "packed": 3}

    def native(self) -> tuple | None:
        """``(kind, w, wt, batch)`` for the fused extension's sequence loops, which run this
        path's ops from C++ (the same ops, so the same results); None where they cannot (a cast,
        bfloat16, or no prepared weight)."""
        if self.cast or self.dtype != torch.float32 or self.path not in self.NATIVE_KINDS:
            return None
        if self.path == "mm":
            return 0, self.w, None, self.batch
        if self.path == "linear":
            return 1, self.wt, self.wt, self.batch
        if self.packed is None:
            return None
        return self.NATIVE_KINDS[self.path], self.packed, self.wt, self.batch

    @property
    def adds_in_place(self) -> bool:
        """Whether :meth:`add_to` accumulates inside the product (``addmm_``); the other paths
        form the product and add it in a second pass, which a caller can fuse into its own."""
        return not self.cast and (self.w is not None or self.path == "linear")

    def add_to(self, out: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        """``out += x @ w`` in place (one fused ``addmm_`` for the mm and linear paths)."""
        if not self.cast and self.w is not None:
            return out.addmm_(x, self.w)
        if not self.cast and self.path == "linear":
            return out.addmm_(x, self.wt.t())
        return out.add_(self._product(x))


# ------------------------------------------------------------------------ the cache
def cache_path() -> Path:
    """This machine's choice file: ``$MOTIONZOO_CACHE_DIR/gemm-<digest of machine_key()>.json``."""
    env = os.environ.get("MOTIONZOO_CACHE_DIR")   # the same convention as the position cache
    root = Path(env).expanduser() if env else Path.home() / ".cache" / "motionzoo"
    digest = hashlib.blake2b(json.dumps(machine_key(), sort_keys=True).encode(), digest_size=8)
    return root / f"gemm-{digest.hexdigest()}.json"


def _warn_once(tag: str, message: str) -> None:
    if tag not in _WARNED:
        _WARNED.add(tag)
        warnings.warn(message, RuntimeWarning, stacklevel=3)


def _read_cache(path: Path) -> dict[str, str]:
    """The cached choices, ``{}`` when absent; a file that is not ours warns and is ignored."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return {}
    except OSError as error:
        _warn_once(f"read {path}", f"motionzoo: cannot read the GEMM choice cache {path} ({error}); "
                                   f"timing the GEMM paths again")
        return {}
    try:
        data = json.loads(text)
        if isinstance(data, dict) and (data.get("version") != CACHE_VERSION
                                       or data.get("candidates") != list(GEMM_PATHS + SEQUENCE_IMPLS)):
            return {}   # timed by another version or among other candidates: timed again, rewritten
        if data["version"] != CACHE_VERSION or data["key"] != machine_key():
            raise ValueError(f"version/key {data['version']!r}/{data['key']!r}, "
                             f"expected {CACHE_VERSION}/{machine_key()}")
        choices = data["choices"]
        if not isinstance(choices, dict) or not all(
                isinstance(k, str) and v in GEMM_PATHS + SEQUENCE_IMPLS for k, v in choices.items()):
            raise ValueError("choices must map shape classes to known paths")
        return dict(choices)
    except (ValueError, KeyError, TypeError, AttributeError) as error:
        _warn_once(f"corrupt {path}", f"motionzoo: ignoring the corrupt GEMM choice cache {path} "
                                      f"({type(error).__name__}: {error}); it will be rewritten")
        return {}


def _write_cache(choices: dict[str, str]) -> None:
    from motionzoo._io import atomic_open

    path = cache_path()
    merged = {**_read_cache(path), **choices}   # keep what other processes found meanwhile
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_open(path, "w", encoding="utf-8") as handle:
            json.dump({"version": CACHE_VERSION, "key": machine_key(),
                       "candidates": list(GEMM_PATHS + SEQUENCE_IMPLS), "choices": merged},
                      handle, indent=1, sort_keys=True)
    except OSError as error:
        _warn_once(f"write {path}", f"motionzoo: cannot write the GEMM choice cache {path} "
                                    f"({error}); the choices are kept for this process only")


def _cached(shape_class: str, allowed: tuple[str, ...]) -> str | None:
    """This process's choice for the shape class, else the disk cache's (read once)."""
    global _DISK
    if shape_class not in _CHOICES:
        if _DISK is None:
            _DISK = _read_cache(cache_path())
        if _DISK.get(shape_class) in allowed:
            _CHOICES[shape_class], _SOURCES[shape_class] = _DISK[shape_class], "cache"
    choice = _CHOICES.get(shape_class)
    return choice if choice in allowed else None


def choices(sources: bool = False) -> dict[str, str]:
    """The choices this process made or read from the disk cache, by shape class (for reports).

    Args:
        sources: map each shape class to ``(path, "timed" or "cache")`` instead.
    """
    return {k: (v, _SOURCES[k]) if sources else v for k, v in _CHOICES.items()}


def clear() -> None:
    """Forget this process's choices (the disk cache is read again at the next choice)."""
    global _DISK
    _CHOICES.clear()
    _SOURCES.clear()
    _WARNED.clear()
    _DISK = None


# ------------------------------------------------------------------------ timing
def _time_gemm(paths: tuple[str, ...], batch: int, K: int, N: int, dtype: torch.dtype,
               op: str, rounds: int = 5) -> dict[str, float]:
    """Seconds per step of each path on random data of the shape (best of ``rounds``)."""
    with torch.no_grad():
        return _time_gemm_calls(paths, batch, K, N, dtype, op, rounds)


def _time_gemm_calls(paths, batch, K, N, dtype, op, rounds):
    g = torch.Generator().manual_seed(0)
    w = torch.randn(K, N, generator=g).to(dtype)
    x = torch.randn(batch, K, generator=g).to(dtype)
    out = torch.zeros(batch, N, dtype=dtype)
    steps = int(min(50, max(3, 2e7 // max(1, 2 * batch * K * N))))
    gemms = {p: StepGemm(w, batch, op, path=p) for p in paths}
    calls = {p: (functools.partial(gemm.add_to, out) if op == "add" else gemm)
             for p, gemm in gemms.items()}
    for call in calls.values():
        call(x)   # warm-up: first-call allocations and kernel dispatch
    best = dict.fromkeys(paths, float("inf"))
    for _ in range(rounds):   # interleaved, so a neighbour's load hits every path alike
        for p, call in calls.items():
            t0 = time.perf_counter()
            for _ in range(steps):
                call(x)
            best[p] = min(best[p], (time.perf_counter() - t0) / steps)
    return best


def _threads() -> str:
    """The shape class's thread count: small-row GEMMs rank differently on 1 and on N threads."""
    return f"{torch.get_num_threads()}t"


def _forced(env: str, allowed_all: tuple[str, ...]) -> str | None:
    value = os.environ.get(env, "").strip().lower()
    if not value:
        return None
    if value not in allowed_all:
        raise ValueError(f"${env} must be one of {allowed_all}, got {value!r}")
    return value


#: another path must beat the default (``"mm"``, ``"kernel"``) by this factor to be chosen:
#: timings on a busy machine jitter by a few percent, and a choice is cached for good
MARGIN = 0.97


def _decide(shape_class: str, allowed: tuple[str, ...], timer: Callable[[], dict[str, float]],
            default: str) -> str:
    if len(allowed) == 1:
        return allowed[0]
    choice = _cached(shape_class, allowed)
    if choice is None:
        timings = timer()
        choice = min(allowed, key=lambda p: timings.get(p, float("inf")))
        if default in timings and timings[choice] > MARGIN * timings[default]:
            choice = default
        _CHOICES[shape_class], _SOURCES[shape_class] = choice, "timed"
        _write_cache({shape_class: choice})
    return choice


def choose(batch: int, K: int, N: int, dtype: torch.dtype = torch.float32,
           device: torch.device | str = "cpu", op: str = "mm") -> str:
    """The GEMM path for ``(batch, K) @ (K, N)`` products on this machine.

    ``$MOTIONZOO_GEMM`` wins when set (a path this build or tensor lacks falls back to
    ``"mm"`` with a warning); then this process's choice, then the disk cache; otherwise the
    candidates are timed once and the fastest is cached.

    Example:
        >>> choose(4, 8, 32) in GEMM_PATHS
        True
    """
    allowed = candidates(dtype, device)
    forced = _forced(GEMM_ENV, GEMM_PATHS)
    if forced is not None:
        if forced in allowed or len(allowed) == 1:   # float64, CUDA, meta: nothing to force
            return forced if forced in allowed else allowed[0]
        _warn_once(f"forced {forced} {dtype}", f"motionzoo: ${GEMM_ENV}={forced} is not available "
                                                f"for {dtype} on {device} here (candidates {allowed}); "
                                                f"using 'mm'")
        return "mm"
    shape_class = f"gemm:{op}:{str(dtype).replace('torch.', '')}:{batch}x{K}x{N}:{_threads()}"
    return _decide(shape_class, allowed,
                   lambda: _time_gemm(allowed, batch, K, N, dtype, op), default="mm")


# ------------------------------------------------------------------------ sequence-level products
#: the paths of :func:`matmul`, the products over all of a sequence's steps at once
MATMUL_PATHS = ("mm", "onednn")


def _layout(t: torch.Tensor) -> str:
    """``"N"`` for a row-major matrix, ``"T"`` for a transposed view of one, ``"S"`` otherwise."""
    if t.is_contiguous():
        return "N"
    return "T" if t.t().is_contiguous() else "S"


def _matmul_on(path: str, a: torch.Tensor, b: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
    if path == "onednn":   # a @ b as an inner product on b.t(), a (N, K) weight view: no copy
        # the op copies a strided input row-major; a transposed one (X^T, H^T) is copied faster here
        return torch.ops.mkldnn._linear_pointwise(contiguous(a), b.t(), bias, "none", [], "")
    return torch.mm(a, b) if bias is None else torch.addmm(bias, a, b)


def _time_matmul(paths: tuple[str, ...], M: int, K: int, N: int, layout: str,
                 rounds: int = 3) -> dict[str, float]:
    """Seconds per ``(M, K) @ (K, N)`` product of each path, operands laid out as ``layout``."""
    g = torch.Generator().manual_seed(0)
    a = torch.randn(M, K, generator=g) if layout[0] != "T" else torch.randn(K, M, generator=g).t()
    b = torch.randn(K, N, generator=g) if layout[1] != "T" else torch.randn(N, K, generator=g).t()
    steps = int(min(20, max(1, 5e8 // max(1, 2 * M * K * N))))
    best = dict.fromkeys(paths, float("inf"))
    with torch.no_grad():
        for path in paths:
            _matmul_on(path, a, b, None)   # warm-up: first-call allocations, oneDNN's primitive
        for _ in range(rounds):   # interleaved, so a neighbour's load hits every path alike
            for path in paths:
                t0 = time.perf_counter()
                for _ in range(steps):
                    _matmul_on(path, a, b, None)
                best[path] = min(best[path], (time.perf_counter() - t0) / steps)
    return best


def choose_matmul(M: int, K: int, N: int, layout: str = "NN", dtype: torch.dtype = torch.float32,
                  device: torch.device | str = "cpu") -> str:
    """The path (:data:`MATMUL_PATHS`) for a sequence-level ``(M, K) @ (K, N)`` product here.

    These are the products over all steps at once (input projections, weight and input
    gradients). On some CPUs oneDNN's inner product runs them at twice MKL's ``mm`` (MKL keeps
    to its AVX2 code on AMD's AVX-512 parts), on others not; so each shape class is timed once
    and cached like :func:`choose`. ``$MOTIONZOO_GEMM=onednn`` forces oneDNN, any other value
    ``mm``.

    Args:
        M, K, N: the product's dimensions.
        layout: two letters, ``"N"`` (row-major) or ``"T"`` (a transposed view) per operand.
        dtype, device: of the operands; only float32 CPU products have a choice.

    Example:
        >>> choose_matmul(64, 8, 32) in MATMUL_PATHS
        True
    """
    allowed = (MATMUL_PATHS if torch.device(device).type == "cpu" and dtype == torch.float32
               and available()["onednn"] else ("mm",))
    forced = _forced(GEMM_ENV, GEMM_PATHS)
    if forced is not None:
        return forced if forced in allowed else "mm"
    shape_class = f"matmul:{layout}:float32:{M}x{K}x{N}:{_threads()}"
    return _decide(shape_class, allowed, lambda: _time_matmul(allowed, M, K, N, layout), default="mm")


def matmul(a: torch.Tensor, b: torch.Tensor, bias: torch.Tensor | None = None) -> torch.Tensor:
    """``a @ b`` (``+ bias``) for 2-D ``a``, ``b`` on this machine's faster path for the shape.

    The paths differ by float32 rounding only (the same sum in another order).

    Example:
        >>> a, b = torch.ones(4, 3), torch.ones(3, 2)
        >>> matmul(a, b, bias=torch.ones(2)).tolist()
        [[4.0, 4.0], [4.0, 4.0], [4.0, 4.0], [4.0, 4.0]]
    """
    return _matmul_on(_matmul_path(a, b), a, b, bias)


def _matmul_path(a: torch.Tensor, b: torch.Tensor) -> str:
    """:func:`choose_matmul`'s path for these operands (``mm`` for strided or empty ones)."""
    (M, K), N = a.shape, b.shape[1]
    layout = _layout(a) + _layout(b)
    if "S" in layout or 0 in (M, K, N):
        return "mm"
    return choose_matmul(M, K, N, layout, a.dtype, a.device)


def matmul_rates(M: int = 2048, K: int = 2048, N: int = 2048, reps: int = 7) -> dict[str, float]:
    """GFLOP/s of each float32 :func:`matmul` path here at ``(M, K) @ (K, N)``: the best of
    ``reps`` timings after half a second of warm-up (a cold median reads a peak low). For the
    benchmarks' peaks: the machine's peak is the best path's.

    Example:
        >>> set(matmul_rates(64, 64, 64, reps=1)) <= set(MATMUL_PATHS)
        True
    """
    paths = MATMUL_PATHS if available()["onednn"] else ("mm",)
    g = torch.Generator().manual_seed(0)
    a, b = torch.randn(M, K, generator=g), torch.randn(K, N, generator=g)
    inner = max(1, int(2e8 // (2 * M * K * N)))   # small shapes: many products per timing
    best = dict.fromkeys(paths, float("inf"))
    with torch.no_grad():
        for path in paths:
            t_end = time.perf_counter() + 0.25
            while time.perf_counter() < t_end:   # clocks and thread pools up to speed
                _matmul_on(path, a, b, None)
        for _ in range(reps):
            for path in paths:
                t0 = time.perf_counter()
                for _ in range(inner):
                    _matmul_on(path, a, b, None)
                best[path] = min(best[path], (time.perf_counter() - t0) / inner)
    return {path: 2 * M * K * N / t / 1e9 for path, t in best.items()}


def weight_gradient(x: torch.Tensor, dz: torch.Tensor, bias: bool = False
                    ) -> tuple[torch.Tensor, torch.Tensor | None]:
    """``x^T dz`` and, when ``bias``, the column sums of ``dz``: a layer's weight and bias gradient.

    Where the fused transpose is there (float32 CPU), ``x^T`` is formed with a row of ones below
    it, so that one product gives both: the bias's sums cost a row of the product instead of a
    pass over ``dz`` (the same sums in another order: float32 rounding apart).

    Args:
        x: (M, F) inputs of the layer, row-major.
        dz: (M, N) gradients of its outputs.
        bias: also return the (N,) bias gradient (else None).

    Example:
        >>> x, dz = torch.ones(5, 2), torch.ones(5, 3)
        >>> dw, db = weight_gradient(x, dz, bias=True)
        >>> dw.tolist(), db.tolist()
        ([[5.0, 5.0, 5.0], [5.0, 5.0, 5.0]], [5.0, 5.0, 5.0])
    """
    F = x.shape[1]
    if bias and x.is_contiguous() and x.dtype == torch.float32 and x.device.type == "cpu":
        from motionzoo.models.layers import _fused

        ops = _fused.lstm_pointwise()
        if ops is not None:
            both = matmul(ops.transpose(x, 1), dz)   # (F + 1, N): [x^T dz; 1^T dz]
            return both[:F], both[F]
    return matmul(x.t(), dz), (dz.sum(0) if bias else None)


def addmm_(out: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``out += a @ b`` in place, the product on :func:`matmul`'s path (``addmm_`` for ``mm``)."""
    if _matmul_path(a, b) == "mm":
        return out.addmm_(a, b)
    return out.add_(_matmul_on("onednn", a, b, None))


# ------------------------------------------------------------------------ whole sequences
def _time_sequence(impls: dict[str, Callable[..., object]], batch: int, features: int, units: int,
                   train: bool = True, steps: int = 16, rounds: int = 2) -> dict[str, float]:
    """Seconds per forward (+ backward when ``train``) of each implementation on ``steps``
    random frames (best of ``rounds``, interleaved)."""
    g = torch.Generator().manual_seed(0)
    x = torch.randn(steps, batch, features, generator=g).requires_grad_(train)
    params = [torch.randn(*s, generator=g).mul_(0.1).requires_grad_(train)
              for s in ((features, 4 * units), (units, 4 * units), (4 * units,))]
    h0 = torch.zeros(batch, units)

    def run(fn):
        with torch.set_grad_enabled(train):   # a layer may be called under no_grad (predict)
            H, h, c = fn(x, h0, h0, *params)
            if train:
                H.sum().backward()

    for fn in impls.values():
        run(fn)
    best = dict.fromkeys(impls, float("inf"))
    for _ in range(rounds):
        for name, fn in impls.items():
            t0 = time.perf_counter()
            run(fn)
            best[name] = min(best[name], time.perf_counter() - t0)
    return best


def sequence_steps(length: int) -> int:
    """The frames a sequence choice is timed on for a sequence of ``length``: 16, 32 or 64.

    The two implementations' fixed costs differ, so which is faster depends on the length
    (oneDNN's fused LSTM won at 16 frames of 64 x 256 and lost by 15 % at 60 on an AVX-512
    machine); beyond 64 frames the per-frame costs decide alone.
    """
    return 16 if length <= 16 else 32 if length <= 32 else 64


def choose_sequence(batch: int, features: int, units: int, dtype: torch.dtype,
                    device: torch.device | str, impls: dict[str, Callable[..., object]],
                    length: int = 16) -> str:
    """``"kernel"`` or ``"torch"`` for a sigmoid-gated LSTM sequence of this shape on this machine.

    Args:
        batch, features, units: B, F and U of the layer.
        length: the sequence's frames (timed on :func:`sequence_steps` of them, its own class).
        dtype, device: of its tensors; only float32 CPU tensors are timed (else ``"kernel"``).
        impls: ``{"kernel": fn, "torch": fn}``, each ``fn(x, h0, c0, W, U, b) -> (H, h, c)``,
            timed on a few frames of random data.

    ``$MOTIONZOO_LSTM`` wins when set (for float32 CPU tensors, the only ones with a choice).
    """
    forced = _forced(SEQUENCE_ENV, SEQUENCE_IMPLS)   # validated everywhere, applied where timed
    if torch.device(device).type != "cpu" or dtype != torch.float32:
        return "kernel"
    if forced is not None:
        return forced
    train = torch.is_grad_enabled()   # training steps time forward + backward, inference forward
    from motionzoo.models.layers import _fused

    # the kernel with its fused pointwise op is another contender than without: its own class
    fused = ":fused" if _fused.lstm_pointwise() is not None else ""
    steps = sequence_steps(length)
    shape_class = (f"lstm:{'train' if train else 'infer'}:float32:{batch}x{features}x{units}"
                   f":T{steps}:{_threads()}{fused}")
    return _decide(shape_class, SEQUENCE_IMPLS,
                   lambda: _time_sequence(impls, batch, features, units, train, steps=steps),
                   default="kernel")
