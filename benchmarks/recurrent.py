"""Training-step speed and memory of the zoo's recurrent stack against its baselines.

Compares one training step (forward, MSE on the last-step Dense(F) output, backward,
RMSprop update) of

- (z) the zoo-style stack: MotionLSTM layers (hard_sigmoid_keras2) + Dense, keras.Model,
  driven by ``model.train_on_batch``;
- (a) the same model with stock ``keras.layers.LSTM`` and the same activation;
- (b) ``torch.nn.LSTM`` of the same size (oneDNN, sigmoid gates) + ``torch.nn.Linear``,
  a plain torch step with ``torch.optim.RMSprop``;
- (s) the zoo stack with sigmoid gates (``lstm3_long_small``'s), where MotionLSTM picks the
  faster of its kernel and torch's fused LSTM on this machine;
- (zb, with ``--bf16``) the zoo stack under Keras' ``mixed_bfloat16`` policy, whose per-step
  products take the bfloat16 GEMM where the CPU has ``avx512_bf16`` / ``amx_bf16``.

It prints the CPU's ISA flags, the float32 matmul rate at 2048^3 and at the per-step shape
(B x U x 4U) measured in the same run, and the per-machine GEMM / sequence choices the zoo's
kernel made per shape (``motionzoo.models.layers._gemm``; cached on disk after the first run,
``MOTIONZOO_GEMM`` / ``MOTIONZOO_LSTM`` force one).

Timings are interleaved (z, a, b, z, a, b, ...) after a warm-up step each, medians quoted.
Peak memory: each variant runs in its own fresh subprocess that builds the model, runs a
warm-up step, then reads ``ru_maxrss`` before and after ``--mem-steps`` more steps; the
quoted figure is ``maxrss_after - rss_before_first_step``, i.e. the peak resident memory
a training step needs on top of the model, its optimizer state and the batch (torch's CPU
allocator returns large blocks to the OS, so resident set = live tensors + slack; tracemalloc
would not see torch's allocations).
The matmul peak is measured in the same run, in every round beside the round's steps (the best
of large float32 ``mm`` and oneDNN products after a warm-up; the machine's speed drifts, so each
round's shares and ratios are its own and their medians are quoted), and the
step's FLOPs are counted as 3 x forward matmul FLOPs = 3 * 2*T*B*(F_in+U)*4U per layer
(forward: input projection + recurrent product; backward: dX/dH and dW/dU, twice that)
plus the Dense layer.

Usage:
    python benchmarks/recurrent.py                    # CPU size then paper size
    python benchmarks/recurrent.py --sizes cpu --reps 5
    python benchmarks/recurrent.py --sizes custom --layers 1 --units 64 --time 20 --batch 8
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time

SIZES = {
    "cpu": dict(layers=2, units=512, time=200, batch=32, features=192),
    "paper": dict(layers=3, units=1000, time=200, batch=32, features=192),
}


def step_flops(layers, units, time, batch, features):
    total, f_in = 0, features
    for _ in range(layers):
        total += 3 * 2 * time * batch * (f_in + units) * 4 * units
        f_in = units
    return total + 3 * 2 * batch * units * features


def make_variant(kind, layers, units, time, batch, features):
    """Build one variant; returns a zero-argument training-step callable."""
    import numpy as np
    import torch

    rng = np.random.default_rng(0)
    x_np = rng.normal(size=(batch, time, features)).astype("float32")
    y_np = rng.normal(size=(batch, features)).astype("float32")
    if kind == "b":
        lstm = torch.nn.LSTM(features, units, num_layers=layers, batch_first=True)
        head = torch.nn.Linear(units, features)
        params = list(lstm.parameters()) + list(head.parameters())
        opt = torch.optim.RMSprop(params, lr=1e-3)
        x, y = torch.from_numpy(x_np), torch.from_numpy(y_np)

        def step():
            opt.zero_grad(set_to_none=True)
            out, _ = lstm(x)
            loss = torch.nn.functional.mse_loss(head(out[:, -1]), y)
            loss.backward()
            opt.step()
            return loss.item()

        return step

    import keras

    from motionzoo.models.activations import hard_sigmoid_keras2
    from motionzoo.models.layers import MotionLSTM

    inputs = keras.Input((time, features))
    h = inputs
    # (zb): the zoo stack under Keras' mixed_bfloat16 policy (bfloat16 compute, float32 weights)
    policy = {"dtype": "mixed_bfloat16"} if kind == "zb" else {}
    for i in range(layers):
        kw = dict(return_sequences=i < layers - 1, kernel_initializer="orthogonal",
                  recurrent_initializer="glorot_normal", unit_forget_bias=False)
        if kind in ("z", "zb"):
            h = MotionLSTM(units, **kw, **policy)(h)
        elif kind == "s":
            h = MotionLSTM(units, recurrent_activation="sigmoid", **kw)(h)
        else:
            h = keras.layers.LSTM(units, recurrent_activation=hard_sigmoid_keras2, **kw)(h)
    model = keras.Model(inputs, keras.layers.Dense(features, **policy)(h))
    model.compile(optimizer=keras.optimizers.RMSprop(1e-3), loss="mse")

    def step():
        return float(model.train_on_batch(x_np, y_np))

    return step


def measure_matmul_peak(n=2048, reps=7, shape=None):
    """Best float32 matmul rate in GFLOP/s, n^3 or ``shape=(M, K, N)`` (the per-step one), and
    the rate of each path (``mm``, oneDNN): the peak is the best path's, timed after a warm-up
    (a median of a few cold timings read 97 GFLOP/s where the LSTM step itself ran at 133; on
    AMD's AVX-512 parts MKL's ``mm`` runs its AVX2 code at half oneDNN's rate)."""
    from motionzoo.models.layers import _gemm

    M, K, N = shape or (n, n, n)
    rates = _gemm.matmul_rates(M, K, N, reps=reps)
    return max(rates.values()), rates


def _median_rates(rounds):
    return {path: statistics.median(r[path] for r in rounds) for path in rounds[0]}


def _rates(rates):
    return ", ".join(f"{path} {rate:.0f}" for path, rate in rates.items())


def print_machine():
    """The ISA the choices are keyed by (cpuinfo flags) and the torch version."""
    from motionzoo.models.layers import _gemm

    key = _gemm.machine_key()
    print(f"CPU: {key['cpu']}; ISA: {' '.join(key['isa']) or '?'}; torch {key['torch']}")
    forced = [f"${v}={os.environ[v]}" for v in (_gemm.GEMM_ENV, _gemm.SEQUENCE_ENV) if os.environ.get(v)]
    print(f"GEMM choice cache: {_gemm.cache_path()}" + (f" (forced: {', '.join(forced)})" if forced else ""))


def print_choices():
    """The choices this run's zoo steps used, and each GEMM candidate's rate at those shapes."""
    import torch

    from motionzoo.models.layers import _gemm

    print("  per-shape choices of this run (op:dtype:B x K x N:threads, or lstm:...:B x F x U:threads):")
    for shape_class, (path, source) in sorted(_gemm.choices(sources=True).items()):
        rates = ""
        kind, op, dtype, dims = shape_class.split(":")[:4]
        if kind == "gemm" and dtype == "float32":   # re-timed here, so the margins show
            B, K, N = map(int, dims.split("x"))
            timings = _gemm._time_gemm(_gemm.candidates(torch.float32), B, K, N, torch.float32, op)
            rates = "  GFLOP/s " + ", ".join(f"{p} {2 * B * K * N / t / 1e9:.0f}" for p, t in timings.items())
        print(f"    {shape_class:34s} -> {path:7s} ({source}){rates}")


def memory_child(kind, size, mem_steps):
    """Run in a fresh process: peak RSS growth of training steps (bytes)."""
    import motionzoo  # noqa: F401  (torch backend, flush denormals)

    step = make_variant(kind, **size)
    step()  # warm-up: optimizer state and any lazily built pieces exist now
    import gc

    gc.collect()
    rss_before = _current_rss()
    base_peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    for _ in range(mem_steps):
        step()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return dict(step_peak=peak - rss_before, warmup_peak=base_peak, rss_before=rss_before)


def _current_rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize()


def run_memory(kind, size, mem_steps):
    cmd = [sys.executable, __file__, "--_memory-child", kind, "--_size", json.dumps(size),
           "--mem-steps", str(mem_steps)]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def bench(name, size, reps, stock_reps, mem_steps, skip_a, throughput, sigmoid=True, bf16=False):
    import motionzoo  # noqa: F401

    print(f"\n== {name}: {size['layers']} layers x {size['units']} units, T={size['time']}, "
          f"B={size['batch']}, F={size['features']} ==", flush=True)
    step_shape = (size["batch"], size["units"], 4 * size["units"])
    kinds = ["z", "b"] + (["s"] if sigmoid else []) + (["zb"] if bf16 else []) + ([] if skip_a else ["a"])
    steps = {k: make_variant(k, **size) for k in kinds}
    for k in kinds:
        steps[k]()  # warm-up
    # the machine's GEMM speed drifts from minute to minute (here 186-490 GFLOP/s at 2048^3 in
    # one day): both rates are timed in every round, beside the round's steps, and each round's
    # ratios and shares are its own; medians are quoted
    times = {k: [] for k in kinds}
    peaks, step_peaks, peak_rates, step_rates = [], [], [], []
    for r in range(reps):
        p, pr = measure_matmul_peak(reps=3)
        sp, spr = measure_matmul_peak(shape=step_shape, reps=3)
        peaks.append(p), step_peaks.append(sp), peak_rates.append(pr), step_rates.append(spr)
        for k in kinds:
            if k == "a" and r >= stock_reps:
                continue  # the stock layer is ~6x slower: fewer reps keep the run short
            t0 = time.perf_counter()
            steps[k]()
            times[k].append(time.perf_counter() - t0)
    med = {k: statistics.median(v) for k, v in times.items()}
    peak, step_peak = statistics.median(peaks), statistics.median(step_peaks)
    flops = step_flops(**size)
    # the GEMM bound: the two (B, .) products per layer and frame (forward h @ U, backward
    # dz @ U^T) at the per-step shape's rate, every other matmul (over all T*B rows) at 2048^3's
    small = size["layers"] * 2 * 2 * size["time"] * size["batch"] * size["units"] * 4 * size["units"]
    bounds = [small / sp / 1e9 + (flops - small) / p / 1e9 for p, sp in zip(peaks, step_peaks)]
    bound = statistics.median(bounds)
    print(f"matmul peak (2048^3 float32, the best path, timed in every round): {peak:.0f} GFLOP/s "
          f"(median; {min(peaks):.0f}-{max(peaks):.0f} over the rounds; "
          f"{_rates(_median_rates(peak_rates))}); "
          f"at the per-step shape {' x '.join(map(str, step_shape))}: {step_peak:.0f} GFLOP/s "
          f"({_rates(_median_rates(step_rates))})")
    print(f"step FLOPs (matmuls): {flops / 1e9:.0f} GFLOP ({small / 1e9:.0f} of them per-step products); "
          f"GEMM bound of a step at those two rates: {bound:.3f} s (median of the rounds')")
    label = {"z": "zoo MotionLSTM", "a": "stock keras LSTM (hard_sigmoid_keras2)", "b": "torch.nn.LSTM",
             "s": "zoo MotionLSTM, sigmoid gates", "zb": "zoo MotionLSTM, mixed_bfloat16"}

    def per_round(k, of):   # the median over the rounds of each round's own figure
        return statistics.median(of(r, t) for r, t in enumerate(times[k]))

    for k in kinds:
        gf = flops / med[k] / 1e9
        share_peak = per_round(k, lambda r, t: flops / t / 1e9 / peaks[r])
        share_bound = per_round(k, lambda r, t: bounds[r] / t)
        print(f"  ({k}) {label[k]:40s} median {med[k]:7.3f} s/step over {len(times[k])} reps "
              f"({gf:5.0f} GFLOP/s, {100 * share_peak:4.1f}% of peak, "
              f"{100 * share_bound:4.1f}% of the GEMM bound)")
    ratio = {k: per_round(k, lambda r, t: times["b"][r] / t) for k in kinds if k != "a"}
    if "a" in med:
        print(f"  speed-up z vs a: {per_round('a', lambda r, t: t / times['z'][r]):.2f}x   (target >= 5x)")
    print(f"  speed z relative to b: {ratio['z']:.2f}x   (target >= 1.1x, issue 20; median of the "
          f"rounds' own ratios)")
    if "s" in med:
        print(f"  speed s relative to b (same gates): {ratio['s']:.2f}x")
    if "zb" in med:
        from motionzoo.models.layers import _gemm

        isa = "with" if _gemm.has_bf16_isa() else "without (float32 products on float32 copies)"
        zb = per_round('zb', lambda r, t: times['z'][r] / t)
        print(f"  speed zb (mixed_bfloat16) relative to z (float32): {zb:.2f}x, "
              f"on a CPU {isa} bfloat16 instructions")
    print_choices()
    del steps
    mem = {k: run_memory(k, size, mem_steps) for k in ("z", "b")}
    for k in ("z", "b"):
        print(f"  peak memory of a training step ({k}): {mem[k]['step_peak'] / 2**20:7.0f} MiB "
              f"(process peak {mem[k]['warmup_peak'] / 2**20:.0f} MiB)")
    print(f"  memory z / b: {mem['z']['step_peak'] / mem['b']['step_peak']:.2f}   (target <= 1)")
    if throughput:
        print("  training throughput (zoo MotionLSTM stack, samples/s):")
        for n_layers in (1, 2, 3):
            s = dict(size, layers=n_layers)
            st = make_variant("z", **s)
            st()
            ts = []
            for _ in range(max(2, reps // 2)):
                t0 = time.perf_counter()
                st()
                ts.append(time.perf_counter() - t0)
            print(f"    LSTM{n_layers}: {s['batch'] / statistics.median(ts):6.1f} samples/s "
                  f"({statistics.median(ts):.2f} s/step)", flush=True)
            del st


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", nargs="+", default=["cpu", "paper"], choices=["cpu", "paper", "custom"])
    p.add_argument("--layers", type=int, default=1)
    p.add_argument("--units", type=int, default=64)
    p.add_argument("--time", type=int, default=20)
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--features", type=int, default=192)
    p.add_argument("--reps", type=int, default=None, help="timed reps (default 5 CPU size, 3 paper)")
    p.add_argument("--stock-reps", type=int, default=2, help="timed reps of (a), the slow stock layer")
    p.add_argument("--mem-steps", type=int, default=1)
    p.add_argument("--skip-stock", action="store_true", help="skip (a), stock keras.layers.LSTM")
    p.add_argument("--no-throughput", action="store_true")
    p.add_argument("--skip-sigmoid", action="store_true", help="skip (s), MotionLSTM with sigmoid gates")
    p.add_argument("--bf16", action="store_true",
                   help="also time (zb), the zoo stack under the mixed_bfloat16 dtype policy")
    p.add_argument("--_memory-child", dest="memory_child", default=None, help=argparse.SUPPRESS)
    p.add_argument("--_size", dest="size_json", default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.memory_child:
        print(json.dumps(memory_child(args.memory_child, json.loads(args.size_json), args.mem_steps)))
        return
    print_machine()
    for name in args.sizes:
        size = SIZES.get(name) or dict(layers=args.layers, units=args.units, time=args.time,
                                        batch=args.batch, features=args.features)
        reps = args.reps or (3 if name == "paper" else 5)
        bench(name, size, reps, min(reps, args.stock_reps), args.mem_steps, args.skip_stock,
              throughput=not args.no_throughput and name == "paper", sigmoid=not args.skip_sigmoid,
              bf16=args.bf16)


if __name__ == "__main__":
    main()
