"""What the sequence kernel's latest overhead cuts do, each against the former code in one process.

Two changes, each timed by switching it off and on between interleaved rounds:

- **operands**: oneDNN's inner product wants row-major inputs; the kernels give it transposed
  views (the recurrent weight once per sequence, ``X^T`` / ``H^T`` in every weight gradient).
  ``_gemm.contiguous`` copies them with the fused extension's blocked transpose, and
  ``_gemm.weight_gradient`` writes a row of ones below ``X^T`` so that the product also gives
  the bias gradient. Former: torch's ``t().contiguous()`` and ``dZ.sum(0)``.
- **loops**: the sequence kernel's per-step loops (forward and backward) run in C++
  (``sequence_forward`` / ``sequence_backward`` of the fused extension, on ``StepGemm``'s path
  through ``StepGemm.native``). Former: the same ops called step by step from Python.
- **frames**: the feedback unroll (auto-conditioning, scheduled sampling) runs its frame loop
  (each frame's input, every layer, the head) in the fused extension (``_feedback._NativeFrames``:
  forward and backward). Former: the frames and the layers' steps from Python.
- **stepper**: ``FrameStepper`` runs a generated frame's LSTM layers in one call of the fused
  extension (``stepper_frame``). Former: the layers stepped from Python. Workloads ``gen_small``
  and ``gen_paper``: 50 frames of 32 sequences at ``lstm3_long_small``'s size and the paper's.

Printed: the copies alone at the kernels' shapes (the fused transpose against torch's, best of 5
warm timings, with a plain ``clone`` for the memory-speed floor); then training steps of
``lstm3_long_small`` teacher-forced and auto-conditioned 5/10 (64 x 60 frames, 3 x 256; the
auto-conditioned step runs the feedback unroll, not the sequence loops, and the teacher-forced
one the sequence kernel, not the unroll: each a control for the other's change) and of the zoo
sequence kernel's 2 x 512 stack (T = 200, B = 32, sigmoid gates); the ratio
former / new is the median of the rounds'.

Run:
    python benchmarks/kernel_overheads.py [--rounds 21] [--workloads tf ac stack gen_small gen_paper]
        [--changes operands loops frames stepper]
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import motionzoo  # noqa: F401  (torch backend, CPU memory settings)

# isort: split
import torch

from motionzoo.models.layers import _feedback, _fused, _gemm
from motionzoo.models.layers import _rnn_kernels as K
from motionzoo.models.stepper import FrameStepper

#: (rows, cols) of a source whose transpose the kernels copy: weights (U, 4U) of 256, 512 and
#: 1000 units, X / H of lstm3_long_small's 60 x 64 rows, the 2 x 512 stack's 200 x 32
SHAPES = [(256, 1024), (512, 2048), (1000, 4000), (3840, 66), (3840, 256), (6400, 512)]
def _former_weight_gradient(x, dz, bias=False):
    return _gemm.matmul(x.t(), dz), (dz.sum(0) if bias else None)


def _set_operands(new: bool, _kept=(_gemm.contiguous, _gemm.weight_gradient)) -> None:
    _gemm.contiguous, _gemm.weight_gradient = (
        _kept if new else (lambda t: t.contiguous(), _former_weight_gradient))


def _set_loops(new: bool, _kept=_gemm.StepGemm.native) -> None:
    _gemm.StepGemm.native = _kept if new else (lambda self: None)


def _set_frames(new: bool, _kept=_feedback._NativeFrames.__dict__["of"]) -> None:
    _feedback._NativeFrames.of = _kept if new else classmethod(lambda cls, layers: None)


def _set_stepper(new: bool, _kept=FrameStepper._native_frame) -> None:
    FrameStepper._native_frame = _kept if new else (lambda self: None)


CHANGES = {"operands": ("transposed operands", _set_operands), "loops": ("step loops in C++", _set_loops),
           "frames": ("feedback frames in C++", _set_frames),
           "stepper": ("stepper frame in C++", _set_stepper)}


def _best(fn, reps: int = 20) -> float:
    fn()
    best = float("inf")
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(reps):
            fn()
        best = min(best, (time.perf_counter() - t) / reps)
    return best


def copies(ops) -> None:
    print("| source (rows x cols) | torch t().contiguous() | fused transpose | x torch | clone |")
    print("|---|---:|---:|---:|---:|")
    for rows, cols in SHAPES:
        a = torch.randn(rows, cols)
        assert torch.equal(ops.transpose(a), a.t().contiguous())
        old, new, clone = (_best(lambda: a.t().contiguous()), _best(lambda: ops.transpose(a)),
                           _best(lambda: a.clone()))
        print(f"| {rows} x {cols} | {old * 1e3:.3f} ms | {new * 1e3:.3f} ms | {old / new:.1f} | "
              f"{clone * 1e3:.3f} ms |")


def _recipe_step(scheme: str):
    import keras

    rng = np.random.default_rng(0)
    x = rng.normal(size=(64, 60, 66)).astype("float32")
    y = rng.normal(size=x.shape).astype("float32")
    keras.utils.set_random_seed(0)
    over = ({"scheme": "teacher_forcing"} if scheme == "tf" else
            {"scheme": "auto_conditioning", "ground_truth_frames": 5, "condition_frames": 10})
    model = motionzoo.build("lstm3_long_small", input_dim=66, units=256, window=60, bone_loss=0.0, **over)
    return lambda: model.train_on_batch(x, y)


def _stack_step():
    T, B, U = 200, 32, 512
    g = torch.Generator().manual_seed(0)
    x = torch.randn(T, B, U, generator=g)
    params = [[torch.randn(U, 4 * U, generator=g).mul_(0.05).requires_grad_(),
               torch.randn(U, 4 * U, generator=g).mul_(0.05).requires_grad_(),
               torch.zeros(4 * U, requires_grad=True)] for _ in range(2)]
    h0 = torch.zeros(B, U)

    def step():
        h = x
        for p in params:
            h, _, _ = K.lstm_sequence(h, h0, h0, *p, gate="sigmoid")
        h.square().mean().backward()
    return step


def _generation(units: int, features: int, frames: int = 50):
    """``frames`` frames of 32 sequences through a FrameStepper (an LSTM3 of ``units``)."""
    from motionzoo.models.stepper import FrameStepper

    model = motionzoo.build("lstm3_long_small", input_dim=features, units=units, window=60, bone_loss=0.0)
    model(np.zeros((1, 60, features), "float32"))
    stepper = FrameStepper.from_model(model, 32)
    start = torch.zeros(32, features)

    def run():
        stepper._native = False   # made again at the first frame, under the change's setting
        x = start
        for _ in range(frames):
            x = stepper(x)
    return run


WORKLOADS = {"tf": ("lstm3_long_small, teacher forcing", lambda: _recipe_step("tf")),
             "ac": ("lstm3_long_small, auto-conditioning 5/10", lambda: _recipe_step("ac")),
             "stack": ("zoo sequence kernel, 2 x 512, T 200, B 32", _stack_step),
             "gen_small": ("FrameStepper, 50 frames x 32, lstm3_long_small's size",
                           lambda: _generation(256, 66)),
             "gen_paper": ("FrameStepper, 50 frames x 32, the paper's 3 x 1000",
                           lambda: _generation(1000, 192))}


def steps(names: list[str], changes: list[str], rounds: int) -> None:
    print("\n| workload | change | former | new | former / new (median of rounds, IQR) |")
    print("|---|---|---:|---:|---:|")
    for name in names:
        label, make = WORKLOADS[name]
        step = make()
        for change in changes:
            what, use = CHANGES[change]
            for new in (True, False, True):   # warm-up, GEMM choices timed
                use(new)
                step()
            times = {True: [], False: []}
            for r in range(rounds):
                for new in ((True, False) if r % 2 else (False, True)):
                    use(new)
                    t = time.perf_counter()
                    step()
                    times[new].append(time.perf_counter() - t)
            use(True)
            ratios = [f / n for f, n in zip(times[False], times[True])]
            q1, q3 = np.percentile(ratios, [25, 75])
            print(f"| {label} | {what} | {statistics.median(times[False]) * 1e3:.1f} ms | "
                  f"{statistics.median(times[True]) * 1e3:.1f} ms | **{statistics.median(ratios):.3f}x** "
                  f"({q1:.3f}-{q3:.3f}) |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=21)
    ap.add_argument("--workloads", nargs="+", choices=list(WORKLOADS), default=["tf", "ac", "stack"])
    ap.add_argument("--changes", nargs="+", choices=list(CHANGES), default=list(CHANGES))
    args = ap.parse_args()
    ops = _fused.lstm_pointwise()
    if ops is None:
        raise SystemExit("the fused extension cannot be built here: nothing to compare")
    print(f"ISA {torch.backends.cpu.get_cpu_capability()}, {torch.get_num_threads()} threads, torch "
          f"{torch.__version__}; matmul peak (2048^3, best path, same run) "
          f"{max(_gemm.matmul_rates(2048, 2048, 2048, reps=3).values()):.0f} GFLOP/s\n")
    copies(ops)
    steps(args.workloads, args.changes, args.rounds)


if __name__ == "__main__":
    main()
