"""Generation speed: stateful (one recurrent step per frame) vs the paper's window scheme.

LSTM3 at paper size (3 x 1000 units, 192 features = 64 joints), 32 sequences, a 200-frame
seed. Window mode re-runs the 200-frame window for every new frame, so it generates only a
few frames per round; stateful mode runs the seed once and then one step per frame.
Rounds are interleaved and medians reported. Target: stateful >= 50x window (frames/s).

Figures printed:
- window frames/s   = 32 * n / t(window, n frames)
- stateful frames/s = 32 * 400 / t(stateful, 400 frames): a whole Table-1 run, seed pass included
- the ratio (median of the per-round ratios), and the per-frame ratio once the seed has run.

- the bound: one frame of B sequences costs ``step_flops`` of matmuls; at the float32 matmul
  peak measured in the same run (in every round, beside the round's timings: the machine's
  speed drifts; each round's share is its own, medians quoted) that is ``B * peak / flops``
  frames/s. The raw-weights
  ``FrameStepper`` (what ``generate`` uses) and ``MotionModel.step`` are timed per frame after
  the seed and the stepper's one-off set-up (printed on its own), as a percentage of that bound
  (target >= 75%); the GEMM path each layer's step
  took (this machine's choice, ``motionzoo.models.layers._gemm``) and the ISA are printed.
- the same-shape GEMM bound: the stepper's own per-layer products (B x (F + U) x 4U on the
  chosen paths, every layer's weights in turn, as a frame streams them) timed alone; at 32
  sequences these products run far below the 2048^3 peak (the weights, 4 bytes x (F + U) x 4U
  per layer, are read once per frame for 32 rows), so this is what a step can approach.

Run:
    python benchmarks/generation.py [--rounds 3] [--window-frames 2] [--stateful-frames 400] [--long 10000]
    # lstm3_long_small's size (3 x 256, 66 features, a 60-frame seed): 10,000 frames x 32 < 1 min
    python benchmarks/generation.py --units 256 --features 66 --window 60 --long 10000
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import motionzoo  # noqa: F401  (torch backend, flush denormals)

# isort: split
import keras
import torch

from motionzoo import synthesis
from motionzoo.synthesis import generate


def _build(input_dim: int, units: int):
    overrides = {} if units == 1000 else {"units": units}
    return motionzoo.build("lstm3", input_dim=input_dim, **overrides), "zoo model motionzoo.build('lstm3')"


def step_flops(model, batch: int) -> float:
    """Matmul FLOPs of one generated frame: every layer's [x, h] @ [W; U] and the head."""
    flops, width = 0.0, int(model.input_dim)
    for layer in model.recurrent_layers:
        units = layer.cell.units
        gates = 4 if isinstance(layer, keras.layers.LSTM) else 3
        flops += 2 * batch * (width + units) * gates * units
        width = units
    for dense in model.head_layers:
        flops += 2 * batch * width * dense.units
        width = dense.units
    return flops


def _time(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--window", type=int, default=200)
    ap.add_argument("--features", type=int, default=192)
    ap.add_argument("--units", type=int, default=1000)
    ap.add_argument("--window-frames", type=int, default=2)
    ap.add_argument("--stateful-frames", type=int, default=400)
    ap.add_argument("--long", type=int, default=0, metavar="N",
                    help="also time one N-frame generation (e.g. 10000)")
    args = ap.parse_args()

    keras.utils.set_random_seed(0)
    model, what = _build(args.features, args.units)
    print(f"model: {what}; {args.batch} sequences, seed {args.window} frames, "
          f"{args.features} features, {args.units} units")
    print_machine(model, args.batch)
    rng = np.random.default_rng(0)
    seed = np.cumsum(rng.normal(0, 0.05, (args.batch, args.window, args.features)), 1).astype("float32")

    # warm-up (first calls build kernels / caches) and a correctness check on the first frame
    w1 = generate(model, seed, args.window_frames, mode="window", verbose=0)
    s1 = generate(model, seed, args.window_frames, mode="stateful", verbose=0)
    diffs = ", ".join(f"frame {i + 1}: {d:.2e}" for i, d in enumerate(np.abs(s1 - w1).max(axis=(0, 2))))
    print(f"|stateful - window| max per generated frame: {diffs} "
          f"(frame values ~{np.abs(w1).mean():.2e})")

    nw, ns, b = args.window_frames, args.stateful_frames, args.batch
    tw, ts1, tsn = [], [], []
    for r in range(args.rounds):
        tw.append(_time(lambda: generate(model, seed, nw, mode="window", verbose=0)))
        ts1.append(_time(lambda: generate(model, seed, 1, mode="stateful", verbose=0)))
        tsn.append(_time(lambda: generate(model, seed, ns, mode="stateful", verbose=0)))
        print(f"round {r + 1}: window {nw} frames {tw[-1]:.2f} s | stateful 1 frame {ts1[-1]:.2f} s, "
              f"{ns} frames {tsn[-1]:.2f} s | ratio {(ns / tsn[-1]) / (nw / tw[-1]):.1f}x")
    med = statistics.median
    fps_w = b * nw / med(tw)
    fps_s = b * ns / med(tsn)
    per_step = max(med(tsn) - med(ts1), 1e-9) / max(ns - 1, 1)
    ratios = [(ns / s_) / (nw / w_) for w_, s_ in zip(tw, tsn)]
    print(f"window   : {fps_w:10.1f} frames/s ({med(tw) / nw * 1e3:.0f} ms per frame for {b} sequences)")
    print(f"stateful : {fps_s:10.1f} frames/s for {ns} frames including the {args.window}-frame seed "
          f"pass ({med(ts1):.2f} s); {per_step * 1e3:.1f} ms per step after it")
    print(f"ratio stateful/window: {med(ratios):.1f}x (median of per-round ratios; "
          f"{b / per_step / fps_w:.0f}x per frame after the seed; target >= 50x)")

    # the stepper (raw-weights path) against MotionModel.step, per frame after the seed; the
    # peak and the stepper's own products are timed in every round beside it (the machine's GEMM
    # speed drifts from minute to minute), each round's shares are its own, medians quoted
    flops = step_flops(model, b)
    slow_from_model = synthesis.FrameStepper.from_model
    t_fast, t_keras, peaks, gemms = [], [], [], []
    for _ in range(args.rounds):
        peaks.append(measure_matmul_peak(quiet=True))
        gemms.append(gemm_seconds_per_frame(model, b))
        t_fast.append(_per_frame(model, seed, ns))
        synthesis.FrameStepper.from_model = classmethod(lambda cls, *a, **k: None)
        try:
            t_keras.append(_per_frame(model, seed, ns))
        finally:
            synthesis.FrameStepper.from_model = slow_from_model
    peak = med(peaks)
    bound = b * peak * 1e9 / flops
    bounds = [b * p_ * 1e9 / flops for p_ in peaks]
    fast, slow = b / med(t_fast), b / med(t_keras)
    share = med((b / t) / bd for t, bd in zip(t_fast, bounds))
    share_slow = med((b / t) / bd for t, bd in zip(t_keras, bounds))
    print(f"matmul peak (2048^3 float32, the best path after warm-up, timed in every round): {peak:.0f} "
          f"GFLOP/s (median; {min(peaks):.0f}-{max(peaks):.0f}); one frame of {b} sequences = "
          f"{flops / 1e9:.2f} GFLOP -> bound {bound:.0f} frames/s")
    print(f"per frame after the seed: FrameStepper {fast:.0f} frames/s ({100 * share:.0f}% of the "
          f"bound; target >= 75%), MotionModel.step {slow:.0f} frames/s ({100 * share_slow:.0f}%); "
          f"stepper / step {med(k / f for f, k in zip(t_fast, t_keras)):.2f}x (medians of the rounds')")
    setup = min(_time(lambda: synthesis.FrameStepper.from_model(model, b)) for _ in range(3))
    print(f"FrameStepper set-up (its weights packed once per generate call): {setup * 1e3:.0f} ms")
    if gemms[0] is not None:
        gemm_s = med(gemms)
        same = b / gemm_s
        print(f"same-shape GEMM bound (the stepper's own products alone, {gemm_s * 1e3:.2f} ms a frame): "
              f"{same:.0f} frames/s = {100 * med((b / g) / bd for g, bd in zip(gemms, bounds)):.0f}% of the "
              f"peak bound; FrameStepper {100 * med(g / t for g, t in zip(gemms, t_fast)):.0f}% of it")
    if args.long:
        t = _time(lambda: generate(model, seed, args.long, mode="stateful", verbose=0))
        out = generate(model, seed[:2], 8, mode="stateful", verbose=0)
        print(f"long generation: {args.long} frames x {b} sequences in {t:.1f} s = {b * args.long / t:.0f} "
              f"frames/s, seed pass included ({100 * b * args.long / t / bound:.0f}% of the bound); "
              f"finite: {bool(np.isfinite(out).all())}")


def gemm_seconds_per_frame(model, batch: int, frames: int = 20, reps: int = 5) -> float | None:
    """Seconds of one frame's recurrent products alone, on the stepper's chosen paths: the
    best of ``reps`` runs of ``frames`` frames, each frame every layer in turn. None without a
    stepper."""
    stepper = synthesis.FrameStepper.from_model(model, batch)
    if stepper is None:
        return None
    layers = [layer for layer in stepper.layers if hasattr(layer, "linear")]

    def run():
        for _ in range(frames):
            for layer in layers:
                layer.linear(layer.xh, layer.z)

    run()
    return min(_time(run) for _ in range(reps)) / frames


def _per_frame(model, seed, n: int) -> float:
    """Seconds per generated frame once the seed has run and the stepper is made (difference of
    two lengths: the first frame comes from the seed pass, the stepper is made for the second,
    so both lengths include its one-off set-up)."""
    t2 = _time(lambda: generate(model, seed, 2, mode="stateful", verbose=0))
    tn = _time(lambda: generate(model, seed, n, mode="stateful", verbose=0))
    return max(tn - t2, 1e-9) / (n - 2)


def measure_matmul_peak(n: int = 2048, reps: int = 7, quiet: bool = False) -> float:
    """GFLOP/s of a large float32 matmul on the best path here (``mm`` or oneDNN; MKL's ``mm``
    runs its AVX2 code on AMD's AVX-512 parts): the best of ``reps`` after a warm-up (as
    benchmarks/recurrent.py; a cold median reads the peak low)."""
    from motionzoo.models.layers import _gemm

    rates = _gemm.matmul_rates(n, n, n, reps=reps)
    if not quiet:
        print("matmul rates at 2048^3 (GFLOP/s): " + ", ".join(f"{p} {r:.0f}" for p, r in rates.items()))
    return max(rates.values())


def print_machine(model, batch: int) -> None:
    """The ISA the GEMM choice is keyed by, and the path the stepper takes per layer."""
    from motionzoo.models.layers import _gemm

    key = _gemm.machine_key()
    print(f"CPU: {key['cpu']}; ISA: {' '.join(key['isa']) or '?'}; torch {key['torch']}; "
          f"{torch.get_num_threads()} threads")
    stepper = synthesis.FrameStepper.from_model(model, batch)
    if stepper is not None:
        print("FrameStepper GEMM per layer (this machine's choice, cached in "
              f"{_gemm.cache_path()}): " + ", ".join(layer.linear.mode for layer in stepper.layers))

if __name__ == "__main__":
    main()
