"""Path following and foot skate: how the follower's settings trade path error against skate.

The path part of ``benchmarks/control.py`` (issue 19 section 4: mean root distance from a 10 m
commanded path <= 50 cm over 600 frames, foot skate no worse than unconstrained generation) on
the ``lstm3_long_small_cond`` preset, for several settings of ``PathFollower``: the pursuit
lookahead, the turn about the pelvis instead of the planted foot, and the largest turning rate.
The same 32 held-out walk seeds (file split seed 0) every time, asked to walk in their own
style; the unsteered row is the same generation without the path.

Run (about a minute alone on 2 cores):
    python benchmarks/path_following.py --lookaheads 20 40 60 80 150 --max-turns 1.5 3
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import motionzoo  # noqa: F401  (torch backend)
from motionzoo import synthesis
from motionzoo.control import path_error, seed_start
from motionzoo.data import MotionSequence
from motionzoo.data.splits import file_split
from motionzoo.feet import foot_scores

sys.path.insert(0, str(Path(__file__).resolve().parent))
from control import EVAL_WINDOW, TRUTH_FRAMES, loop_path  # noqa: E402

DEFAULT_DATA = Path(os.environ.get("MOTIONZOO_BVH_DIR",
                                   Path(__file__).resolve().parents[2] / "shared" / "data" / "bvh"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA / "bandai_namco_dataset1")
    ap.add_argument("--model", default="lstm3_long_small_cond", help="preset or run directory")
    ap.add_argument("--lookaheads", type=float, nargs="+", default=[60.0], help="cm")
    ap.add_argument("--max-turns", type=float, nargs="+", default=[3.0], help="rad/s")
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--walks", type=int, default=32)
    ap.add_argument("--temperature", type=float, default=None,
                    help="generate by drawing at this temperature (the recipe's stochastic mode)")
    ap.add_argument("--random-state", type=int, default=0, help="of the draws")
    args = ap.parse_args()

    _, test_files = file_split(args.data, 0.15, 0)
    test = MotionSequence(test_files, window=EVAL_WINDOW, step=10, normalize=False, shuffle=False,
                          cm_per_unit=1.0, fps=30, labels="bandai", verbose=False)
    model = motionzoo.load(args.model)
    seed, _ = test.seeds(128, TRUTH_FRAMES)
    n = min(args.walks, len(seed))
    seed = seed[:n]
    style = list(test.labels.decode("style", test.seed_labels(128, TRUTH_FRAMES)["style"]))[:n]
    labels = {"content": ["walk"] * n, "style": style}
    rep = model.conventions.representation
    path = loop_path()
    origin, _ = seed_start(rep, seed)

    def skate(frames) -> float:
        s = foot_scores(frames, seed, test.parents, test.joint_names, fps=test.fps)
        return float(s["skate_travel"].sum() / max(s["skate_steps"].sum(), 1))

    draw = {} if args.temperature is None else {"sample": True, "temperature": args.temperature,
                                                 "random_state": args.random_state}
    free = synthesis.generate(model, seed, args.frames, labels=labels, verbose=0, **draw)
    how = "the mean frame" if args.temperature is None else f"drawn at temperature {args.temperature:g}"
    print(f"a {path.length_cm / 100:.0f} m loop, {args.frames} frames, {n} walks, {how}; unsteered: "
          f"mean root distance {path_error(free, path, rep, 1.0, origin):.1f} cm, foot skate "
          f"{skate(free):.3f} cm per contact step")
    print("| pivot | lookahead (cm) | max turn (rad/s) | mean root distance (cm) | foot skate "
          "| x unsteered |")
    print("|---|---:|---:|---:|---:|---:|")
    make = synthesis._path_follower
    settings = [(True, look, turn) for turn in args.max_turns for look in args.lookaheads]
    settings.append((False, 60.0, 3.0))   # the follower's defaults, turned about the pelvis
    base = skate(free)
    try:
        for pivot, look, turn in settings:
            def follower(*a, _p=pivot, _l=look, _t=turn, **k):
                f = make(*a, **k)
                f.lookahead_cm, f.max_turn = _l, _t / (f.fps or 30.0)
                if not _p:
                    f._feet = None   # the turn about the pelvis
                return f

            synthesis._path_follower = follower
            steered = synthesis.generate(model, seed, args.frames, labels=labels, path=path, verbose=0,
                                         **draw)
            s = skate(steered)
            print(f"| {'planted foot' if pivot else 'pelvis'} | {look:g} | {turn:g} | "
                  f"{path_error(steered, path, rep, 1.0, origin):.1f} | {s:.3f} | {s / base:.3f} |",
                  flush=True)
    finally:
        synthesis._path_follower = make


if __name__ == "__main__":
    main()
