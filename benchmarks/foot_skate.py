"""Foot skate before and after ``fix_feet`` on the preset's held-out takes, with IJV and the real data's.

The ``lstm3_long_small`` preset continues the first window (60 frames at 30 fps) of each of its
held-out test takes (the card's ``quality.test_files``, Bandai-Namco dataset 1) by ``--frames``
frames, once as generated and once with ``generate(..., fix_feet=True)``. Each sample's contact
thresholds and ground come from its own seed window (:func:`motionzoo.feet.foot_scores`).

Figures printed, one row each for the generated frames, the same frames with feet fixed, and
the real continuations of the same seeds (the rest of each take, at most ``--frames`` frames):

- foot skate (cm per contact frame, pooled over every sample and foot joint), the share of
  (frame, foot joint) pairs in contact, ground penetration (cm, mean over frames) and the share
  of frames below the ground;
- IJV_bones (cm, mean per rigid bone, reference each seed's first frame; the rigid links are
  found in the real takes) and, for the fixed frames, the largest change of per-frame IJV
  against the unfixed frames (bones stay rigid: ~1e-5 cm, float32 rounding);
- the time ``fix_feet`` adds (median of ``--rounds`` runs of the fix alone).

Data: $MOTIONZOO_BVH_DIR (default ../shared/data/bvh)/bandai_namco_dataset1.

Run:
    python benchmarks/foot_skate.py [--frames 400] [--takes 0 (all)] [--rounds 3]
"""
from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np

import motionzoo
from motionzoo import metrics
from motionzoo.bvh import read_bvh
from motionzoo.data.framerate import resample
from motionzoo.feet import fix_feet, foot_scores
from motionzoo.presets import preset_card
from motionzoo.synthesis import seed_window

REPO = Path(__file__).resolve().parents[1]
PRESET = "lstm3_long_small"


def data_dir() -> Path:
    return Path(os.environ.get("MOTIONZOO_BVH_DIR", REPO.parent / "shared" / "data" / "bvh")) / \
        "bandai_namco_dataset1"


def real_frames(path: Path, skeleton, fps: float) -> np.ndarray:
    """(F, 3J) the whole take at the model's fps, joints in the model's order."""
    m = read_bvh(path)
    names = list(m.skeleton.names)
    pos = m.positions()[:, [names.index(n) for n in skeleton.names]].reshape(len(m.positions()), -1)
    return resample(pos, m.fps, fps) if abs(m.fps - fps) > 1e-3 * fps else pos


def pooled(scores: dict, rows=slice(None)) -> dict:
    steps = scores["skate_steps"][rows].sum()
    return {"skate": scores["skate_travel"][rows].sum() / steps if steps else float("nan"),
            "contact": float(scores["contact_share"][rows].mean()),
            "penetration": float(scores["penetration"][rows].mean()),
            "below": float(scores["below_ground"][rows].mean())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=400, help="frames generated per seed (default 400)")
    ap.add_argument("--takes", type=int, default=0, help="held-out takes used (default 0: all)")
    ap.add_argument("--rounds", type=int, default=3, help="timing rounds of fix_feet")
    args = ap.parse_args()
    root = data_dir()
    if not root.is_dir():
        raise SystemExit(f"data not found: {root} (set MOTIONZOO_BVH_DIR)")

    model = motionzoo.load(PRESET)
    conv = model.conventions
    sk, fps, cm = conv.skeleton, float(conv.fps), float(conv.cm_per_unit or 1.0)
    takes = [root / f for f in preset_card(PRESET)["quality"]["test_files"]]
    seeds, reals, used = [], [], []
    for path in takes:
        try:
            seed, _, _ = seed_window(model, path)
        except ValueError:                       # shorter than the 60-frame window
            continue
        seeds.append(seed)
        reals.append(real_frames(path, sk, fps)[len(seed):len(seed) + args.frames])
        used.append(path.name)
        if args.takes and len(used) == args.takes:
            break
    seeds = np.stack(seeds).astype(np.float64)
    print(f"[foot_skate] {PRESET}: {len(used)} of {len(takes)} held-out takes, a {seeds.shape[1]}-frame "
          f"seed each, {args.frames} generated frames, {fps:g} fps")

    raw = motionzoo.generate(model, seeds.astype(np.float32), args.frames, verbose=0)
    fixed = motionzoo.generate(model, seeds.astype(np.float32), args.frames, verbose=0, fix_feet=True)
    times = []
    for _ in range(max(1, args.rounds)):         # the fix alone, as generate runs it
        whole = np.concatenate([seeds, raw.astype(np.float64)], axis=1)
        t0 = time.perf_counter()
        fix_feet(whole, sk.parents, sk.names, fps=fps, reference=seeds, keep_frames=seeds.shape[1])
        times.append(time.perf_counter() - t0)

    bones = metrics._rigid_links_of([seeds] + [r[None] for r in reals if len(r)], sk.parents)
    ijv_raw = metrics.ijv(raw, sk.parents, seeds[:, 0], bones=bones, scale=cm)       # (N, F)
    ijv_fix = metrics.ijv(fixed, sk.parents, seeds[:, 0], bones=bones, scale=cm)
    rows = {"generated": (foot_scores(raw, seeds, sk.parents, sk.names, fps=fps, scale=cm), ijv_raw),
            "generated, fix_feet": (foot_scores(fixed, seeds, sk.parents, sk.names, fps=fps, scale=cm),
                                    ijv_fix)}
    parts, ijv_real = [], []
    for seed, real in zip(seeds, reals):          # real continuations have their own lengths
        if len(real) >= 2:
            parts.append(foot_scores(real[None], seed[None], sk.parents, sk.names, fps=fps, scale=cm))
            ijv_real.append(metrics.ijv(real, sk.parents, seed[0], bones=bones, scale=cm))
    real_scores = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    label = f"real continuations ({sum(len(r) for r in reals)} frames)"
    rows[label] = (real_scores, np.concatenate(ijv_real))

    print(f"{'':34s} {'skate cm/frame':>14s} {'contact':>8s} {'penetr. cm':>10s} {'below':>6s} "
          f"{'IJV_bones cm':>12s}")
    for name, (scores, ijv) in rows.items():
        p = pooled(scores)
        print(f"{name:34s} {p['skate']:14.3f} {p['contact']:8.3f} {p['penetration']:10.3f} "
              f"{p['below']:6.3f} {float(np.mean(ijv)):12.4f}")
    before, after = pooled(rows["generated"][0])["skate"], pooled(rows["generated, fix_feet"][0])["skate"]
    print(f"skate after / before fix_feet: {after / before:.3f}")
    print(f"max |IJV(fixed) - IJV(generated)| per frame: {np.abs(ijv_fix - ijv_raw).max():.2e} cm")
    print(f"fix_feet time: {statistics.median(times) * 1e3:.1f} ms for {raw.shape[0]} x "
          f"{seeds.shape[1] + args.frames} frames (median of {len(times)})")


if __name__ == "__main__":
    main()
