"""Reproduce the paper's Table 1 and Figs. 1-3: LSTM1/2/3 trained on a data directory.

    python examples/reproduce_table1.py --data ../shared/data/bvh/cmu_bvh11 --size cpu --out table1/
    python examples/reproduce_table1.py --data mocap/ --size paper --out table1/     # 1000 units: a GPU

--size paper uses the paper's models (1000 units); --size cpu the zoo's 256-unit versions;
--size tiny is for smoke tests.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import motionzoo  # noqa: F401  (selects Keras' torch backend)

SIZES = {"paper": ("lstm1", "lstm2", "lstm3"), "cpu": ("lstm1_small", "lstm2_small", "lstm3_small"),
         "tiny": ("lstm1_small", "lstm2_small", "lstm3_small")}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", nargs="+", help="BVH files or directories (default: synthetic data)")
    parser.add_argument("--size", choices=sorted(SIZES), default="cpu")
    parser.add_argument("--out", default="table1")
    parser.add_argument("--minutes", type=float, default=10.0, help="training time per model")
    parser.add_argument("--n-frames", type=int, default=400, help="frames generated per seed (paper: 400)")
    parser.add_argument("--n-seeds", type=int, default=500, help="test seeds (paper: 500)")
    parser.add_argument("--cm-per-unit", type=float, default=1.0, help="centimetres per BVH unit")
    args = parser.parse_args(argv)

    from motionzoo import plots
    from motionzoo.runs import run_splits, train_run

    out = Path(args.out)
    overrides = {"units": 16, "window": 40, "step": 20} if args.size == "tiny" else {}
    if args.data:
        source = [str(p) for p in args.data] if len(args.data) > 1 else str(args.data[0])
    else:
        source = [str(p) for p in motionzoo.datasets.make_synthetic(out / "data", n_files=6, n_frames=900)]
    runs = {}
    for label, entry in zip(("LSTM1", "LSTM2", "LSTM3"), SIZES[args.size]):
        runs[label] = train_run(entry, out / "runs" / label, data=source, overrides=overrides,
                                overwrite=True, time_budget=args.minutes * 60, cm_per_unit=args.cm_per_unit,
                                epochs=1000, verbose=2)
    first = runs["LSTM1"]
    _, _, test = run_splits(first)
    report = motionzoo.evaluate_models({k: (r.model, r.normalizer) for k, r in runs.items()}, test,
                                       n_frames=args.n_frames, n_seeds=args.n_seeds)
    report.save(out)
    plots.save_figures(report, out)
    print(report.to_markdown())
    print(f"\nTable 1, figures and per-frame arrays in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
