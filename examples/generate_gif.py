"""Continue a BVH clip with a trained run and write the result as a GIF (seed blue, generated green).

    motionzoo train lstm3_small --synthetic --out runs/lstm3_small --epochs 5
    python examples/generate_gif.py runs/lstm3_small --seed clip.bvh --frames 400 --out clip.gif

Add --bvh out.bvh to also write the motion as a BVH file that Blender opens.
"""
from __future__ import annotations

import argparse

import numpy as np

import motionzoo


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", help="a run directory from `motionzoo train`")
    parser.add_argument("--seed", required=True, help="BVH file with the training skeleton")
    parser.add_argument("--start", type=int, default=0, help="first frame of the seed window")
    parser.add_argument("--frames", type=int, default=400, help="frames to generate")
    parser.add_argument("--out", default="generated.gif")
    parser.add_argument("--bvh", default=None, help="also write a BVH file here")
    args = parser.parse_args(argv)

    from motionzoo.plots import animate_skeleton
    from motionzoo.training import load_run

    run = load_run(args.run)
    window = run.config["data"]["window"]
    motion = motionzoo.read_bvh(args.seed)
    frames = motion.positions().reshape(motion.n_frames, -1).astype(np.float32)
    seed = frames[args.start:args.start + window]
    generated = motionzoo.generate(run.model, seed[None], args.frames, normalizer=run.normalizer)[0]
    sequence = np.concatenate([seed, generated])
    animate_skeleton(sequence, motion.skeleton.parents, args.out, seed_frames=window,
                     fps=min(motion.fps, 30))
    print(f"wrote {args.out}")
    if args.bvh:
        motionzoo.positions_to_bvh(sequence, motion.skeleton, args.bvh, frame_time=motion.frame_time)
        print(f"wrote {args.bvh}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
