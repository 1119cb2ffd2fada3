"""Generation speed: stateful (one recurrent step per frame) vs the paper's window scheme.

LSTM3 at paper size (3 x 1000 units, 192 features = 64 joints), 32 sequences, a 200-frame
seed. Window mode re-runs the 200-frame window for every new frame, so it generates only a
few frames per round; stateful mode runs the seed once and then one step per frame.
Rounds are interleaved and medians reported. Target: stateful >= 50x window (frames/s).

Figures printed:
- window frames/s   = 32 * n / t(window, n frames)
- stateful frames/s = 32 * 400 / t(stateful, 400 frames): a whole Table-1 run, seed pass included
- the ratio (median of the per-round ratios), and the per-frame ratio once the seed has run.

Run:
    python benchmarks/generation.py [--rounds 3] [--window-frames 2] [--stateful-frames 400]
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import motionzoo  # noqa: F401  (torch backend, flush denormals)
import keras

from motionzoo.synthesis import generate


def _build(input_dim: int, units: int):
    try:
        model = motionzoo.build("lstm3", input_dim=input_dim, **({} if units == 1000 else {"units": units}))
        return model, "zoo model motionzoo.build('lstm3')"
    except Exception as exc:  # zoo not available yet: same architecture from the layers
        from motionzoo.models.layers import MotionLSTM

        class _LSTM3(keras.Model):
            def __init__(self):
                super().__init__()
                self.output_mode = "last"
                self.rnns = [MotionLSTM(units, return_sequences=i < 2) for i in range(3)]
                self.head = keras.layers.Dense(input_dim)

            def call(self, x):
                for r in self.rnns:
                    x = r(x)
                return self.head(x)

            def get_initial_state(self, b):
                return [s for r in self.rnns for s in r.get_initial_state(b)]

            def step(self, frame, states):
                h, new = frame, []
                for i, r in enumerate(self.rnns):
                    h, st = r.step(h, states[2 * i:2 * i + 2])
                    new += st
                return self.head(h), new

        model = _LSTM3()
        model(np.zeros((1, 2, input_dim), "float32"))
        return model, f"MotionLSTM x3 + Dense stand-in (zoo build failed: {exc!r:.80})"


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
    args = ap.parse_args()

    keras.utils.set_random_seed(0)
    model, what = _build(args.features, args.units)
    print(f"model: {what}; {args.batch} sequences, seed {args.window} frames, "
          f"{args.features} features, {args.units} units")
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

if __name__ == "__main__":
    main()
