"""The bone-aware loss against the paper's recipe (issue 19 section 6), at the same training time.

Trains ``lstm3_small`` and ``lstm3_small_bones`` (the same entry with ``loss: {mse: 1.0,
bone_length: 1.0}``: the MSE plus the bone-length term of ``motionzoo.bones.BoneLengthLoss``) on
Bandai-Namco dataset 1 with ``benchmarks/quality.py``'s file-level split (seed 0, 15% of the takes
held out) and its training settings (60-frame windows, step 5, the same time budget for each
model), then generates ``--frames`` frames from ``--n-seeds`` held-out seeds with each and prints:

- IJV_bones (cm): bone-length error over the rigid bones, mean per bone (the static root -> Hips
  link, which carries the world translation, is left out);
- MID (cm) and energy (cm^2), the paper's figures, with the ground truth's;
- the ratio lstm3_small_bones / lstm3_small of each, and the epochs each model reached in the
  time (the term costs a little per step, so the same time may give it fewer epochs).

Both models are trained in this process one after the other; the ISA and thread count are
printed with the figures. Results go to ``OUT/bones_loss.json`` and ``OUT/evaluation``.

Run (2 x --minutes of training, then about a minute of generation per model on 2 CPU cores):
    python benchmarks/bones_loss.py --minutes 5 --out runs/bones_loss
Smoke run (a handful of takes, one short epoch each; the figures mean nothing):
    python benchmarks/bones_loss.py --minutes 0.1 --n-seeds 4 --frames 60 --max-takes 6 --out /tmp/bones_smoke
"""
from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import numpy as np
import torch
from quality import DEFAULT_DATA, EVAL_WINDOW, MODELS, TRUTH_FRAMES, train_all

import motionzoo  # noqa: F401  (torch backend, flush denormals)
from motionzoo.data import MotionSequence
from motionzoo.data.splits import file_split
from motionzoo.evaluation import GROUND_TRUTH, evaluate_models

# quality.py's row for the paper's recipe, and the same row with the bone term
PLAIN_ROW, PLAIN_ENTRY, OVERRIDES = next(m for m in MODELS if m[1] == "lstm3_small")
BONES_ROW, BONES_ENTRY = "lstm3_small_bones", "lstm3_small_bones"
FIGURES = (("IJV_bones", "IJV_bones (cm)"), ("MID_avg", "MID (cm)"), ("Energy_avg", "energy"))


def _epochs(run) -> int:
    """Epochs the run trained (a reused run: its history's rows)."""
    if run.trained_epochs is not None:
        return int(run.trained_epochs)
    with open(Path(run.directory) / "history.csv") as handle:
        return sum(1 for _ in csv.DictReader(handle))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA / "bandai_namco_dataset1")
    ap.add_argument("--out", type=Path, default=Path("runs/bones_loss"))
    ap.add_argument("--minutes", type=float, default=5.0, help="training time per model (default 5)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--test-share", type=float, default=0.15, help="share of takes held out for test")
    ap.add_argument("--n-seeds", type=int, default=128)
    ap.add_argument("--frames", type=int, default=400)
    ap.add_argument("--max-takes", type=int, default=None,
                    help="smoke runs only: keep the first N training and N test takes of the split")
    ap.add_argument("--reuse", action="store_true", help="reuse completed runs in --out")
    args = ap.parse_args()

    train_files, test_files = file_split(args.data, args.test_share, args.seed)
    if args.max_takes is not None:
        train_files, test_files = train_files[:args.max_takes], test_files[:args.max_takes]
    isa = torch.backends.cpu.get_cpu_capability()
    print(f"[bones_loss] {len(train_files)} training takes, {len(test_files)} test takes (file-level "
          f"split, seed {args.seed}); {args.minutes:g} min per model; ISA {isa}, "
          f"{torch.get_num_threads()} thread(s)", flush=True)

    runs, seconds = {}, {}
    for row, entry in ((PLAIN_ROW, PLAIN_ENTRY), (BONES_ROW, BONES_ENTRY)):
        t = time.perf_counter()
        runs.update(train_all([(row, entry, dict(OVERRIDES))], train_files, args.out, args.minutes,
                              args.reuse, args.seed))
        seconds[row] = time.perf_counter() - t

    test = MotionSequence(test_files, window=EVAL_WINDOW, step=10, normalize=False, shuffle=False,
                          cm_per_unit=1.0, fps=30, verbose=False)   # as quality.py: Bandai-Namco is in cm
    report = evaluate_models({row: run.model for row, run in runs.items()}, test,
                             n_frames=args.frames, truth_frames=TRUTH_FRAMES, n_seeds=args.n_seeds,
                             mode="stateful", verbose=0)
    report.save(args.out / "evaluation")
    gt = report.table[GROUND_TRUTH]

    print(f"\n{report.settings['n_seeds']} test seeds x {args.frames} generated frames; ISA {isa}, "
          f"{torch.get_num_threads()} thread(s); non-rigid links left out: "
          f"{report.settings.get('non_rigid_links')}\n")
    print("| model | epochs | train s | " + " | ".join(label for _, label in FIGURES)
          + " | energy / GT | retention per 100-frame block |")
    print("|---" * (len(FIGURES) + 5) + "|")
    for name in (PLAIN_ROW, BONES_ROW):
        row = report.table[name]
        blocks = np.atleast_1d(report.retention_per_block.get(name, np.array([])))
        print(f"| {name} | {_epochs(runs[name])} | {seconds[name]:.0f} | "
              + " | ".join(f"{row[key]:.3f}" for key, _ in FIGURES)
              + f" | {row['Energy_avg'] / gt['Energy_avg']:.3f} | {' '.join(f'{b:.2f}' for b in blocks)} |")
    print(f"| {GROUND_TRUTH} | | | " + " | ".join(f"{gt[key]:.3f}" for key, _ in FIGURES) + " | 1.000 | |")

    ratios = {key: report.table[BONES_ROW][key] / report.table[PLAIN_ROW][key] for key, _ in FIGURES}
    print(f"\nratio {BONES_ROW} / {PLAIN_ENTRY}: "
          + ", ".join(f"{label.split(' ')[0]} {ratios[key]:.3f}x" for key, label in FIGURES))
    result = {
        "split": {"seed": args.seed, "test_share": args.test_share, "train_takes": len(train_files),
                  "test_takes": len(test_files), "max_takes": args.max_takes},
        "minutes": args.minutes, "isa": isa, "threads": torch.get_num_threads(),
        "n_seeds": report.settings["n_seeds"], "frames": args.frames,
        "models": {name: {"entry": entry, "epochs": _epochs(runs[name]), "train_seconds": seconds[name],
                          **{key: float(report.table[name][key]) for key, _ in FIGURES}}
                   for name, entry in ((PLAIN_ROW, PLAIN_ENTRY), (BONES_ROW, BONES_ENTRY))},
        "ground_truth": {key: float(gt[key]) for key, _ in FIGURES},
        "ratio_bones_to_plain": ratios,
    }
    (args.out / "bones_loss.json").write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
