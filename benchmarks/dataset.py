"""MotionSequence at the paper's scale: memory against the float32 positions, batch assembly time.

The paper's data: about 5 hours at 120 fps, 64 joints (192 values per frame),
about 2.2 million frames, cut into 200-frame windows every 100 frames. We make
that many frames synthetically as position arrays (no BVH needed), split into
takes of 20,000 frames, and measure

- the dataset's memory: the float32 positions it holds (shared, not copied)
  plus everything it allocates (window index, order, normaliser), over the
  float32 positions themselves (target <= 1.25); and the transient peak while
  building it (normaliser fit included);
- the time to assemble one batch of 32 x 200 x 192 (shuffled windows, normalised,
  target frames included), median over many batches (target < 5 ms), against a
  baseline in the same run, interleaved: ``np.stack`` of the window slices
  followed by scikit-learn's ``StandardScaler.transform``.

Run:  python benchmarks/dataset.py [--frames 2200000]
"""
from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np

import motionzoo  # noqa: F401  (torch backend before keras)
from motionzoo.data import MotionSequence


def make_positions(n_frames: int, n_joints: int = 64, take: int = 20000, seed: int = 0) -> list[np.ndarray]:
    """Smooth random-walk float32 takes (F, 3J) totalling n_frames frames."""
    rng = np.random.default_rng(seed)
    arrays = []
    left = n_frames
    while left > 0:
        F = min(take, left)
        a = np.cumsum(rng.standard_normal((F, 3 * n_joints), dtype=np.float32), axis=0)
        arrays.append(a)
        left -= F
    return arrays


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=2_200_000)
    ap.add_argument("--batches", type=int, default=200)
    args = ap.parse_args()

    arrays = make_positions(args.frames)
    pos_bytes = sum(a.nbytes for a in arrays)
    print(f"positions: {args.frames:,} frames x 192 float32 = {pos_bytes / 2**20:,.0f} MiB "
          f"in {len(arrays)} takes")

    tracemalloc.start()
    t0 = time.perf_counter()
    ds = MotionSequence(arrays, window=200, step=100, batch_size=32, seed=0)
    build_s = time.perf_counter() - t0
    current, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    held = pos_bytes + current  # the positions it references + what it allocated and kept
    print(f"dataset: {ds.n_windows:,} windows, {len(ds):,} batches; built (normaliser fit included) "
          f"in {build_s:.2f} s")
    print(f"dataset memory / float32 positions = {held / pos_bytes:.4f}  (target <= 1.25; "
          f"kept {current / 2**20:.2f} MiB beyond the positions, transient peak "
          f"{(pos_bytes + peak) / pos_bytes:.3f}x)")
    print(f"  for comparison, materialised windows would be {ds.n_windows * 200 * 192 * 4 / pos_bytes:.2f}x")

    from sklearn.preprocessing import StandardScaler

    scaler = StandardScaler()
    scaler.mean_ = ds.normalizer.mean_.copy()
    scaler.scale_ = ds.normalizer.scale_.copy()
    scaler.var_ = ds.normalizer.var_.copy()
    scaler.n_features_in_ = 192
    scaler.n_samples_seen_ = 1
    fi, st = ds.index

    def ours(i: int) -> None:
        ds[i % len(ds)]

    def baseline(i: int) -> None:
        sel = ds._order[(i % len(ds)) * 32:(i % len(ds) + 1) * 32]
        X = np.stack([ds._store.arrays[fi[k]][st[k]:st[k] + 200] for k in sel])
        y = np.stack([ds._store.arrays[fi[k]][st[k] + 200] for k in sel])
        X = scaler.transform(X.reshape(-1, 192)).reshape(X.shape).astype(np.float32)
        y = scaler.transform(y).astype(np.float32)

    X, y = ds[0]
    assert X.shape == (32, 200, 192) and y.shape == (32, 192) and X.dtype == np.float32
    times = {"motionzoo": [], "baseline": []}
    for i in range(args.batches):  # interleaved
        for name, fn in (("motionzoo", ours), ("baseline", baseline)):
            t = time.perf_counter()
            fn(i)
            times[name].append(time.perf_counter() - t)
    m, b = np.median(times["motionzoo"]) * 1e3, np.median(times["baseline"]) * 1e3
    print(f"batch 32x200x192 (+ targets, normalised): motionzoo {m:.2f} ms median (target < 5 ms), "
          f"baseline np.stack + StandardScaler {b:.2f} ms; speed-up {b / m:.2f}x")


if __name__ == "__main__":
    main()
