"""Continue a BVH clip with a pretrained preset or a trained run; write a GIF (seed blue, generated green).

    python examples/generate_gif.py lstm3_long_small --seed walk.bvh --frames 1000 --out walk.gif
    motionzoo train lstm3_small --synthetic --out runs/lstm3_small --epochs 5
    python examples/generate_gif.py runs/lstm3_small --seed clip.bvh --frames 400 --out clip.gif

The model carries its normaliser, skeleton, frame rate and representation, so the seed clip is
resampled and its joints matched by name. Add --bvh out.bvh to also write the motion as a BVH
file that Blender opens.
"""
from __future__ import annotations

import argparse

import numpy as np

import motionzoo


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("model", help="a preset name (motionzoo presets), a run directory or a .keras file")
    parser.add_argument("--seed", required=True, help="BVH file with the model's joints")
    parser.add_argument("--start", type=int, default=0, help="first frame of the seed window")
    parser.add_argument("--frames", type=int, default=400, help="frames to generate")
    parser.add_argument("--out", default="generated.gif", help=".gif, or .mp4 with motionzoo[video]")
    parser.add_argument("--bvh", default=None, help="also write a BVH file here")
    args = parser.parse_args(argv)

    from motionzoo.plots import animate_skeleton
    from motionzoo.synthesis import seed_window

    model = motionzoo.load(args.model)
    seed, skeleton, fps = seed_window(model, args.seed, start=args.start)
    generated = motionzoo.generate(model, seed, args.frames)      # arrays in, arrays out
    sequence = np.concatenate([seed, generated])
    # the skeleton (rest offsets) chooses the links drawn; real time up to 30 fps; .mp4 works too
    animate_skeleton(sequence, skeleton, args.out, seed_frames=len(seed), fps=fps)
    print(f"wrote {args.out}")
    if args.bvh:
        # the same as motionzoo.write_bvh(path, motionzoo.generate(model, args.seed, n,
        # include_seed=True)): a BVH seed gives a Motion on the model's skeleton
        motionzoo.positions_to_bvh(sequence, skeleton, args.bvh, frame_time=1.0 / fps)
        print(f"wrote {args.bvh}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
