"""A preset continuing takes of other rigs, retargeted (motionzoo.data.retarget), against its own.

For every seed (CMU's two namings, the LAFAN1-layout rig, mocapbank's rig without toes;
Bandai-Namco takes of the preset's own rig as the baseline, run in the same process), the seed
is carried over to the preset's skeleton twice, with the pelvis and shoulder shape of the
preset's clip (as ``--retarget`` does) and by bone directions alone, and the preset generates
``--frames`` frames from it. Printed per seed: the hips' height over the generated frames
(median, lowest; the preset's own takes walk at 88-93 cm), the root's speed, and whether every
frame is finite.

Run:
    python benchmarks/retarget_seeds.py [--preset lstm3_long_small] [--frames 1000]
"""
from __future__ import annotations

import argparse
import os
import warnings
from pathlib import Path

import numpy as np

import motionzoo
from motionzoo.bvh import read_bvh
from motionzoo.data.retarget import retarget

DATA = Path(os.environ.get("MOTIONZOO_BVH_DIR", "../shared/data/bvh"))
SEEDS = [("cmu_fairmotion/01_01.bvh", 0), ("cmu_fairmotion/01_01.bvh", 300), ("cmu_bvh11/131_01.bvh", 0),
         ("cmu_bvh11/131_02.bvh", 100), ("cmu_bvh11/131_03.bvh", 0), ("pypi_bvhtools/test2.bvh", 0),
         ("pypi_bvhtools/test2.bvh", 600), ("pypi_bvhtools/test2.bvh", 2000),
         ("pypi_bvhtoolbox/test_mocapbank.bvh", 0)]   # no toes: placed as the preset's clip holds them
OWN = [("bandai_namco_dataset1/dataset-1_walk_normal_001.bvh", 0),
       ("bandai_namco_dataset1/dataset-1_run_proud_001.bvh", 0)]


def _figures(model, seed, frames: int, start: int) -> str:
    out = motionzoo.generate(model, seed, frames, start=start).positions()
    hips = out[:, list(model.conventions.skeleton.names).index("Hips")]
    speed = np.linalg.norm(np.diff(hips[:, [0, 2]], axis=0), axis=1).mean() * model.conventions.fps
    return (f"{np.median(hips[:, 1]):5.1f} | {hips[:, 1].min():5.1f} | {speed:5.1f} | "
            f"{'yes' if np.isfinite(out).all() else 'no'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="lstm3_long_small")
    ap.add_argument("--frames", type=int, default=1000)
    args = ap.parse_args()
    model = motionzoo.load(args.preset)
    print(f"{args.preset}, {args.frames} generated frames per seed; hips height (cm) median | lowest, "
          f"root speed (cm/s), finite")
    print("| seed | start | how | hips median | hips lowest | speed | finite |")
    print("|---|---:|---|---:|---:|---:|---:|")
    for name, start in OWN:
        print(f"| {name} | {start} | its own rig | {_figures(model, str(DATA / name), args.frames, start)} |")
    warnings.filterwarnings("ignore", message="retarget: .* has no counterpart")
    for name, start in SEEDS:
        take = read_bvh(DATA / name)
        shaped = retarget(take, model, where=name)
        plain = retarget(take, model, reference=False, where=name)
        print(f"| {name} | {start} | retargeted | {_figures(model, shaped, args.frames, start)} |")
        print(f"| {name} | {start} | directions only | {_figures(model, plain, args.frames, start)} |")


if __name__ == "__main__":
    main()
