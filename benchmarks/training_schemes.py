"""What each training scheme costs per training step, against plain teacher forcing.

One ``train_on_batch`` of a sequence-target LSTM3 (``lstm3_long_small``'s size by default:
3 x 256 units, 60-frame windows, batch 32, 66 features = Bandai-Namco's 22 joints in the local
representation) under each scheme of :mod:`motionzoo.models.schemes`. Rounds are interleaved
and medians reported, with the ratio to teacher forcing measured in the same run.

Teacher forcing and input noise run whole windows through the fast recurrent kernel; the
feedback schemes (auto-conditioning, scheduled sampling below ratio 1) step the layers one
frame at a time, because each input depends on the previous output.

Run:
    python benchmarks/training_schemes.py [--units 256] [--window 60] [--batch 32] [--rounds 5]
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import motionzoo  # noqa: F401  (torch backend, flush denormals)

# isort: split
import keras

SCHEMES = {
    "teacher forcing": {},
    "input noise 0.1": {"input_noise": 0.1},
    "scheduled sampling (ratio 0.5)": {"scheme": "scheduled_sampling", "teacher_forcing_start": 0.5,
                                       "teacher_forcing_end": 0.5},
    "auto-conditioning 5/5": {"scheme": "auto_conditioning", "ground_truth_frames": 5,
                              "condition_frames": 5},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--units", type=int, default=256)
    ap.add_argument("--window", type=int, default=60)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--features", type=int, default=66)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=3, help="training steps timed per round")
    args = ap.parse_args()

    rng = np.random.default_rng(0)
    x = rng.normal(size=(args.batch, args.window, args.features)).astype("float32")
    y = rng.normal(size=x.shape).astype("float32")
    models = {}
    for name, over in SCHEMES.items():
        keras.utils.set_random_seed(0)
        # bone_loss=0: the bone term needs a skeleton (random data have none) and costs the
        # same under every scheme; what differs is how the layers are stepped
        models[name] = motionzoo.build("lstm3_long_small", input_dim=args.features, units=args.units,
                                       window=args.window, bone_loss=0.0,
                                       **{"scheme": "teacher_forcing", **over})
        models[name].train_on_batch(x, y)       # warm-up
    times: dict[str, list[float]] = {n: [] for n in SCHEMES}
    for _ in range(args.rounds):
        for name, model in models.items():
            t = time.perf_counter()
            for _ in range(args.steps):
                model.train_on_batch(x, y)
            times[name].append((time.perf_counter() - t) / args.steps)
    base = statistics.median(times["teacher forcing"])
    print(f"LSTM3 {args.units} units, window {args.window}, batch {args.batch}, {args.features} "
          f"features; median of {args.rounds} rounds x {args.steps} steps")
    print("| scheme | s / step | x teacher forcing |")
    print("|---|---:|---:|")
    for name in SCHEMES:
        med = statistics.median(times[name])
        print(f"| {name} | {med:.3f} | {med / base:.2f} |")


if __name__ == "__main__":
    main()
