"""Long-horizon generation quality on real motion capture (issue #10's figures).

Trains the zoo's long-horizon recipe, the paper's recipe at CPU size, CPU-sized acLSTM and the
zero-velocity baseline on Bandai-Namco dataset 1 (174 real takes, 30 fps) with a file-level
split (test takes are never seen in training), a bounded time per model, then generates 400
frames from every test seed and prints one table next to the ground truth:

- IJV_bones (cm): bone-length error over the rigid bones (the static root -> Hips link, which
  carries the world translation, is left out), mean per bone; IJV_avg is the paper's 1/K form;
- MID, energy (cm, cm^2): the paper's figures; energy_ratio = energy / ground truth's;
- err_XXXms (cm): mean joint position error against the real continuation (Martinez et al.);
- retention per 100-frame block: the block's mean per-frame displacement / the real data's
  (1 moves like the data, 0 freezes); the table shows the worst block, the text every block;

and then a long run of the headline recipe: 10,000 frames from 8 test seeds (finite, root height
inside the data's range, retention of the last 1000 frames). The targets of issue #10 are
checked and printed PASS / FAIL. Timings are not measured here (benchmarks/training_schemes.py).

Run (about 10 minutes per trained model on 2 CPU cores; --reuse keeps finished runs):
    python benchmarks/quality.py --minutes 10 --out runs/quality
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

import motionzoo  # noqa: F401  (torch backend, flush denormals)
from motionzoo import metrics
from motionzoo.data import MotionSequence
from motionzoo.data.representation import make_representation
from motionzoo.data.splits import file_split
from motionzoo.evaluation import GROUND_TRUTH, evaluate_models
from motionzoo.runs import load_run, train_run
from motionzoo.synthesis import generate

DEFAULT_DATA = Path(os.environ.get("MOTIONZOO_BVH_DIR",
                                   Path(__file__).resolve().parents[2] / "shared" / "data" / "bvh"))
HEADLINE = "lstm3_long_small"
# (row name, zoo entry, overrides): the paper's recipe needs a window the short takes hold
MODELS = (
    (HEADLINE, HEADLINE, {}),
    ("lstm3_small (paper recipe)", "lstm3_small", {"window": 60, "step": 5}),
    ("aclstm_small", "aclstm_small", {}),
    ("zero_velocity", "zero_velocity", {"window": 60, "step": 5}),
)
EVAL_WINDOW = 60        # seed frames (2 s at 30 fps)
TRUTH_FRAMES = 60       # real continuation scored (err up to 1000 ms, the reference speed)


def train_all(models, train_files, out: Path, minutes: float, reuse: bool, seed: int):
    runs = {}
    for row, entry, overrides in models:
        directory = out / row.split(" ")[0]
        state = directory / "state.json"
        if reuse and state.is_file() and json.loads(state.read_text()).get("completed"):
            print(f"[quality] reusing {directory}", flush=True)
            runs[row] = load_run(directory)
            continue
        print(f"[quality] training {row} ({entry} {overrides or ''}) for up to {minutes:g} min", flush=True)
        t = time.perf_counter()
        runs[row] = train_run(entry, directory, data=train_files, epochs=10_000, patience=10_000,
                              overrides=overrides, seed=seed, time_budget=minutes * 60, val=0.1,
                              test=0, by="file", quality_frames=200, quality_seeds=32, verbose=2,
                              cm_per_unit=1.0)   # Bandai-Namco is in cm
        print(f"[quality] {row}: {time.perf_counter() - t:.0f} s", flush=True)
    return runs


def long_run(run, test: MotionSequence, n_frames: int, n_seeds: int, reference_step: float,
             height_range: tuple[float, float]) -> dict:
    model, rep = run.model, run.representation   # the model carries normaliser and representation
    seed, _ = test.seeds(n_seeds, TRUTH_FRAMES)
    t = time.perf_counter()
    frames = generate(model, seed, n_frames, parents=test.parents, verbose=0)
    seconds = time.perf_counter() - t
    pelvis = 3 * (rep.pelvis if rep is not None else 1) + 1
    heights = frames[..., pelvis]
    last = frames[:, -1001:]
    return {
        "frames": n_frames, "seeds": int(seed.shape[0]), "seconds": seconds,
        "finite": bool(np.isfinite(frames).all()),
        "root_height": [float(heights.min()), float(heights.max())],
        "data_root_height": list(height_range),
        "retention_last_1000": float(metrics.mean_step(last) / reference_step),
        "retention_per_1000": [float(metrics.mean_step(frames[:, max(0, i - 1):i + 1000]) / reference_step)
                               for i in range(0, n_frames, 1000)],
        "positions": frames,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA / "bandai_namco_dataset1")
    ap.add_argument("--out", type=Path, default=Path("runs/quality"))
    ap.add_argument("--minutes", type=float, default=10.0, help="training time per model (issue: <= 15)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--test-share", type=float, default=0.15, help="share of takes held out for test")
    ap.add_argument("--n-seeds", type=int, default=128)
    ap.add_argument("--frames", type=int, default=400)
    ap.add_argument("--long-frames", type=int, default=10_000)
    ap.add_argument("--long-seeds", type=int, default=8)
    ap.add_argument("--models", default=None, help="comma-separated row names (default: all)")
    ap.add_argument("--reuse", action="store_true", help="reuse completed runs in --out")
    ap.add_argument("overrides", nargs="*", metavar="KEY=VALUE",
                    help=f"overrides for {HEADLINE} (e.g. condition_frames=10), as the CLI takes them")
    args = ap.parse_args()
    import yaml

    head_over = {k: yaml.safe_load(v) for k, v in (o.split("=", 1) for o in args.overrides)}

    train_files, test_files = file_split(args.data, args.test_share, args.seed)
    print(f"[quality] {len(train_files)} training takes, {len(test_files)} test takes "
          f"(file-level split, seed {args.seed})", flush=True)
    models = [(row, entry, {**over, **head_over} if row == HEADLINE else over) for row, entry, over in MODELS
              if args.models is None or row.split(" ")[0] in args.models.split(",")]
    runs = train_all(models, train_files, args.out, args.minutes, args.reuse, args.seed)

    test = MotionSequence(test_files, window=EVAL_WINDOW, step=10, normalize=False, shuffle=False,
                          cm_per_unit=1.0, fps=30, verbose=False)   # Bandai-Namco is in cm
    report = evaluate_models({row: run.model for row, run in runs.items()}, test,
                             n_frames=args.frames, truth_frames=TRUTH_FRAMES, n_seeds=args.n_seeds,
                             mode="stateful", verbose=0)
    report.save(args.out / "evaluation")
    motionzoo.plots.save_figures(report, args.out / "evaluation")
    gt = report.table[GROUND_TRUTH]
    cols = ["IJV_bones", "IJV_avg", "MID_avg", "Energy_avg", "err_80ms", "err_400ms", "err_1000ms",
            "retention_worst"]
    print(f"\n{report.settings['n_seeds']} test seeds x {args.frames} generated frames, "
          f"{TRUTH_FRAMES} real frames after each seed; non-rigid links left out: "
          f"{report.settings.get('non_rigid_links')}\n")
    print("| model | " + " | ".join(cols) + " | energy / GT | retention per 100-frame block |")
    print("|---" * (len(cols) + 3) + "|")
    for name in report.names:
        row = report.table[name]
        blocks = report.retention_per_block.get(name, np.array([]))
        ratio = row["Energy_avg"] / gt["Energy_avg"]
        print(f"| {name} | " + " | ".join(f"{row[c]:.3f}" for c in cols)
              + f" | {ratio:.3f} | {' '.join(f'{b:.2f}' for b in np.atleast_1d(blocks))} |")

    checks = []
    if HEADLINE in runs:
        h = report.table[HEADLINE]
        blocks = np.atleast_1d(report.retention_per_block[HEADLINE])
        zv = report.table.get("zero_velocity")
        checks += [
            ("IJV_bones <= 1.0 cm", h["IJV_bones"] <= 1.0, f"{h['IJV_bones']:.3f} cm"),
            ("retention in [0.75, 1.25] in every 100-frame block",
             bool(np.all((blocks >= 0.75) & (blocks <= 1.25))), " ".join(f"{b:.2f}" for b in blocks)),
            ("energy within +-25% of ground truth", abs(h["Energy_avg"] / gt["Energy_avg"] - 1) <= 0.25,
             f"{h['Energy_avg'] / gt['Energy_avg']:.3f}x"),
        ]
        if zv is not None:
            checks.append(("err_400ms below zero_velocity's", h["err_400ms"] < zv["err_400ms"],
                           f"{h['err_400ms']:.2f} vs {zv['err_400ms']:.2f} cm"))
        data_range = _root_height_range(train_files)
        lr = long_run(runs[HEADLINE], test, args.long_frames, args.long_seeds,
                      report.settings["reference_step"], data_range)
        np.save(args.out / "evaluation" / "long_run.npy", lr.pop("positions")[:1])
        lo, hi = lr["root_height"]
        checks += [
            (f"{args.long_frames} frames all finite", lr["finite"],
             f"{lr['seeds']} seeds, {lr['seconds']:.0f} s"),
            ("root height inside the data's range", data_range[0] <= lo and hi <= data_range[1],
             f"[{lo:.1f}, {hi:.1f}] in [{data_range[0]:.1f}, {data_range[1]:.1f}] cm"),
            ("retention of the last 1000 frames >= 0.5", lr["retention_last_1000"] >= 0.5,
             f"{lr['retention_last_1000']:.2f} (per 1000: "
             + " ".join(f"{r:.2f}" for r in lr["retention_per_1000"]) + ")"),
        ]
        (args.out / "evaluation" / "long_run.json").write_text(json.dumps(lr, indent=2))
    if checks:
        print(f"\nTargets for {HEADLINE}:")
        for what, ok, figure in checks:
            print(f"  {'PASS' if ok else 'FAIL'}  {what}: {figure}")


def _root_height_range(files: list[str]) -> tuple[float, float]:
    """Lowest and highest pelvis height in the training takes."""
    ds = MotionSequence(files, window=1, step=1000, normalize=False, shuffle=False, verbose=False)
    rep = make_representation("local", ds.joint_names, ds.parents)
    h = np.concatenate([a[:, 3 * rep.pelvis + 1] for a in ds._store.arrays])
    return float(h.min()), float(h.max())


if __name__ == "__main__":
    main()
