"""Turn a trained run directory into a preset shipped inside the package.

Writes motionzoo/presets/NAME/ (float16 weights.npz, card.json, PRESET.md): the card holds the
run's config and conventions, the weights' sha256, how the run was trained, the licence, a
quality table measured here on the held-out test takes (file_split of benchmarks/quality.py:
seed 0, test share 0.15), and the regression figures tests/test_presets.py checks.

Example (about a minute on 2 CPU cores):
    python tools/make_preset.py /tmp/qC/lstm3_long_small lstm3_long_small \
        --data ../shared/data/bvh/bandai_namco_dataset1 \
        --regression dataset-1_walk_feminine_001.bvh dataset-1_run_proud_001.bvh

A motion classifier (a classifier_gru ``.keras`` file, e.g. benchmarks/classifier.py's, or run
directory) makes a classifier preset instead (make_classifier_preset: the card holds the
held-out accuracy per label field and each held-out take's predictions):
    python tools/make_preset.py runs/classifier/classifier_gru.keras classifier_gru \
        --regression dataset-1_walk_feminine_001.bvh dataset-1_run_proud_001.bvh \
        --command "python benchmarks/classifier.py --minutes 5 --out runs/classifier"
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import motionzoo  # noqa: F401  (torch backend)
from motionzoo.models.classifier import MotionClassifier
from motionzoo.presets._make import file_split, make_classifier_preset, make_preset
from motionzoo.runs import load_run

REPO = Path(__file__).resolve().parents[1]
DEFAULT_BVH = Path(os.environ.get("MOTIONZOO_BVH_DIR", REPO.parent / "shared" / "data" / "bvh"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run", type=Path, help="completed run directory (or a classifier's .keras file)")
    ap.add_argument("name", help="preset name")
    ap.add_argument("--data", type=Path, default=DEFAULT_BVH / "bandai_namco_dataset1",
                    help="the BVH directory the run's takes come from")
    ap.add_argument("--test-share", type=float, default=0.15)
    ap.add_argument("--split-seed", type=int, default=0)
    ap.add_argument("--regression", nargs="+", required=True, metavar="FILE.bvh",
                    help="test takes (file names) the CI check regenerates from")
    ap.add_argument("--command", default=None, help="the training command, for the card")
    ap.add_argument("--minutes", type=float, default=14, help="training time, for the card")
    ap.add_argument("--description", default=None,
                    help="the card's one line (default: the zoo entry's), e.g. for a run with overrides")
    ap.add_argument("--n-seeds", type=int, default=128)
    ap.add_argument("--frames", type=int, default=400)
    ap.add_argument("--out-root", type=Path, default=REPO / "motionzoo" / "presets")
    ap.add_argument("--dtype", default="auto", choices=("auto", "float16", "float32"),
                    help="stored weights: auto keeps float32 when float16 moves a card figure by "
                         ">= 2%%; float16 halves the package size either way (the card then records "
                         "the float16 weights' own figures)")
    args = ap.parse_args()

    train, test = file_split(args.data, args.test_share, args.split_seed)
    model = motionzoo.load(args.run)
    if isinstance(model, MotionClassifier):
        classifier_preset(args, model, train, test)
        return
    run = load_run(args.run)
    trained_on = set(run.training.get("source") or [])
    if trained_on and trained_on & set(test):
        raise SystemExit(f"{args.run} was trained on {len(trained_on & set(test))} of the test takes")
    missing = [f for f in args.regression if str(args.data / f) not in test]
    if missing:
        raise SystemExit(f"regression takes {missing} are not test takes of the split")
    entry = run.config["name"]
    command = args.command or (
        f"motionzoo.train_run({entry!r}, out, data=<the {len(train)} training takes>, val=0.1, "
        f"test=0, by='file', seed=0, epochs=10000, patience=10000, time_budget={args.minutes * 60:g}, "
        f"cm_per_unit=1.0) "
        f"as benchmarks/quality.py does; on the command line: motionzoo train {entry} --data "
        f"<the training takes> --split-by file --val 0.1 --test 0 --cm-per-unit 1 --time-budget "
        f"{args.minutes * 60:g} --epochs 10000 --patience 10000 --out runs/{args.name}")
    directory = make_preset(
        args.run, args.name, out_root=args.out_root, test_files=test,
        regression_files=args.regression, bvh_root=args.data.parent,
        regression_data=args.data.name, command=command,
        data=(f"Bandai-Namco-Research-Motiondataset dataset 1 ({len(train) + len(test)} takes, 30 fps, "
              f"22 joints, cm); {len(train)} takes for training (10 % of them, by take, for "
              f"validation), {len(test)} held out"),
        split=(f"by take: file_split(seed={args.split_seed}, test_share={args.test_share}) of "
               f"benchmarks/quality.py over the sorted file names"),
        n_seeds=args.n_seeds, n_frames=args.frames, dtype=args.dtype, description=args.description)
    print((directory / "PRESET.md").read_text())
    for f in sorted(directory.iterdir()):
        print(f"{f.name}: {f.stat().st_size:,} bytes")


def classifier_preset(args: argparse.Namespace, model: MotionClassifier, train: list, test: list) -> None:
    """The classifier branch: its training record is benchmarks/classifier.py's classifier.json."""
    if args.command is None:
        raise SystemExit("a classifier preset needs --command (how the classifier was trained)")
    record_path = args.run.parent / "classifier.json" if args.run.is_file() else args.run / "classifier.json"
    record = json.loads(record_path.read_text()) if record_path.is_file() else {}
    training = {k: record[k] for k in ("train_takes", "val_takes", "epochs", "kept_epoch", "minutes",
                                       "monitor") if k in record}
    val = (f"{record['val_takes']} of them, by take, validate: the epoch kept"
           if record.get("val_takes") else "all of them trained on, no validation: a fixed number "
           "of epochs, the last kept")
    directory = make_classifier_preset(
        model, args.name, out_root=args.out_root, test_files=test, train_files=train,
        regression_files=args.regression, command=args.command, training=training,
        data=(f"Bandai-Namco-Research-Motiondataset dataset 1 ({len(train) + len(test)} takes, 30 fps, "
              f"22 joints, cm), labels preset 'bandai' (content, style from the file names); "
              f"{len(train)} takes for training ({val}), {len(test)} held out"),
        split=(f"by take: file_split(seed={args.split_seed}, test_share={args.test_share}) of "
               f"benchmarks/quality.py over the sorted file names"))
    print((directory / "PRESET.md").read_text())
    for f in sorted(directory.iterdir()):
        print(f"{f.name}: {f.stat().st_size:,} bytes")


if __name__ == "__main__":
    main()
