"""The motion classifier on real data (issue 19 section 3): classifier_gru on Bandai-Namco dataset 1.

Trains the zoo's ``classifier_gru`` with the ``bandai`` labels (content, style) on the file split
of ``benchmarks/quality.py`` (seed 0, 15 % of the takes held out, never seen in training; 10 % of
the training takes validate, by file, to keep the epoch of the best mean validation accuracy
over the label fields, or with ``--monitor loss`` of the lowest val_loss) for a bounded
time, then prints, per label field, on the held-out test takes:

- accuracy per test take (the probabilities averaged over its windows, as ``motionzoo.classify``
  does) and per window, against two chance levels: uniform over the field's vocabulary, and
  always answering the label most frequent among the training takes;
- the recognition figures of the real test takes, the ground-truth row of the Action2Motion /
  ACTOR protocol, in the classifier's penultimate features: diversity (random pairs of takes,
  ``S_d``) and multimodality (random pairs within a label, ``S_l``, over the labels with at
  least 2 test takes), with the sample counts; and the FID between training and test windows
  (real against real: the floor a generator is compared with).

Timings are not measured here. The classifier is saved as OUT/classifier_gru.keras and the
figures as OUT/classifier.json.

Run (the default 5 minutes of training on 2 CPU cores, plus about a minute to read the data):
    python benchmarks/classifier.py --minutes 5 --out runs/classifier
The shipped preset classifier_gru (docs/results.md): all training takes, 30 epochs, about 3 minutes:
    python benchmarks/classifier.py --val-share 0 --epochs 30 --minutes 10 --out runs/classifier
"""
from __future__ import annotations

import argparse
import json
import platform
from collections import Counter
from pathlib import Path

import keras
import numpy as np
from quality import DEFAULT_DATA

import motionzoo  # noqa: F401  (torch backend, flush denormals)
from motionzoo.data import MotionSequence
from motionzoo.data.splits import file_split
from motionzoo.models import model_config
from motionzoo.models.classifier import MeanValAccuracy, fit_classifier
from motionzoo.recognition import diversity, frechet_distance, multimodality, recognition_accuracy

ENTRY = "classifier_gru"
S_D, S_L = 200, 20      # Action2Motion's pair counts for diversity and multimodality


def _windows(ds: MotionSequence) -> np.ndarray:
    return np.concatenate([ds[i][0] for i in range(len(ds))])


def _per_take(values: np.ndarray, file_idx: np.ndarray, n_files: int) -> np.ndarray:
    """Mean of per-window rows over each take's windows (no loop over windows)."""
    total = np.zeros((n_files, values.shape[1]))
    np.add.at(total, file_idx, values)
    return total / np.bincount(file_idx, minlength=n_files)[:, None]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA / "bandai_namco_dataset1")
    ap.add_argument("--out", type=Path, default=Path("runs/classifier"))
    ap.add_argument("--minutes", type=float, default=5.0, help="training time")
    ap.add_argument("--epochs", type=int, default=100_000,
                    help="the most epochs (with --val-share 0: the epochs trained, the last kept)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--test-share", type=float, default=0.15, help="share of takes held out for test")
    ap.add_argument("--labels", default="bandai")
    ap.add_argument("--val-share", type=float, default=0.1,
                    help="share of the training takes held out to keep the best epoch (0: the last)")
    ap.add_argument("--patience", type=int, default=30, help="epochs without a better monitored figure")
    ap.add_argument("--monitor", choices=("accuracy", "loss"), default="accuracy",
                    help="keep the epoch of the best mean val accuracy over the fields (default) or "
                         "of the lowest val_loss (which rises from the first epoch on these takes)")
    ap.add_argument("overrides", nargs="*", metavar="KEY=VALUE",
                    help=f"overrides for {ENTRY} (e.g. units=64 learning_rate=0.003)")
    args = ap.parse_args()
    import yaml

    over = {k: yaml.safe_load(v) for k, v in (o.split("=", 1) for o in args.overrides)}
    read = ("window", "step", "batch_size", "fps")   # how the data is read; the rest builds the model
    data = {**model_config(ENTRY)["data"], **{k: v for k, v in over.items() if k in read}}
    print(f"[classifier] {platform.machine()} {platform.processor() or ''} python "
          f"{platform.python_version()}; {ENTRY} {over or ''}", flush=True)

    train_files, test_files = file_split(args.data, args.test_share, args.seed)
    val_files: list[str] = []
    if args.val_share > 0:   # validation takes from the training takes, by file too
        order = np.random.default_rng(args.seed + 1).permutation(len(train_files))
        n_val = max(1, int(round(args.val_share * len(train_files))))
        val_files = sorted(train_files[i] for i in order[:n_val])
        train_files = sorted(train_files[i] for i in order[n_val:])
    print(f"[classifier] {len(train_files)} training takes, {len(val_files)} validation takes, "
          f"{len(test_files)} test takes (file-level split, seed {args.seed})", flush=True)
    common = dict(window=data["window"], fps=data["fps"], representation=data["representation"],
                  cm_per_unit=1.0, verbose=0)   # Bandai-Namco is in cm
    train = MotionSequence(train_files, step=data["step"], batch_size=data["batch_size"],
                           labels=args.labels, seed=args.seed, **common)
    test = MotionSequence(test_files, step=data["step"], labels=train.labels,
                          normalizer=train.normalizer, shuffle=False, **common)
    val = MotionSequence(val_files, step=data["step"], labels=train.labels,
                         normalizer=train.normalizer, shuffle=False, **common) if val_files else None
    print(f"[classifier] {train.n_windows} training windows, {val.n_windows if val is not None else 0} "
          f"validation windows, {test.n_windows} test windows from "
          f"{len(test.files)} takes; training for up to {args.minutes:g} min", flush=True)

    monitor, mode = ("val_mean_accuracy", "max") if args.monitor == "accuracy" else ("val_loss", "min")
    keep = [MeanValAccuracy(), keras.callbacks.EarlyStopping(
        monitor, mode=mode, patience=args.patience, restore_best_weights=True)] if val is not None else []
    clf = fit_classifier(train, val, epochs=args.epochs, minutes=args.minutes, seed=args.seed, verbose=2,
                         callbacks=keep, **{k: v for k, v in over.items() if k not in read})
    args.out.mkdir(parents=True, exist_ok=True)
    clf.save(args.out / f"{ENTRY}.keras")
    history = clf.history.history
    epochs = len(history["loss"])
    pick = np.argmax if mode == "max" else np.argmin
    best = int(pick(history[monitor])) if val is not None else epochs - 1

    X = _windows(test)
    probs = clf.probabilities(X)
    feats = clf.features(X)
    file_idx = test.index[0]
    take_ids = train.labels.file_ids(test.files)        # each test take's true ids
    train_ids = train.labels.file_ids(train.files)
    take_feats = _per_take(feats, file_idx, len(test.files))
    train_feats = clf.features(_windows(train.subset(*train.index, shuffle=False)))
    results: dict = {"train_takes": len(train_files), "val_takes": len(val_files),
                     "test_takes": len(test.files), "test_windows": int(test.n_windows),
                     "epochs": epochs, "kept_epoch": best + 1,
                     "monitor": monitor if val is not None else None,
                     "minutes": args.minutes, "seed": args.seed, "fields": {}}

    kept = (f" (the {'best' if mode == 'max' else 'lowest'} {monitor})") if val is not None else ""
    print(f"\n{epochs} epochs, epoch {best + 1} kept{kept}; held-out test takes: {len(test.files)} "
          f"({test.n_windows} windows of {data['window']} frames at {data['fps']} fps)\n")
    print("| field | take accuracy | window accuracy | chance (uniform) | chance (majority) | "
          "train accuracy (kept epoch) | val accuracy (kept epoch) |")
    print("|---|---|---|---|---|---|---|")
    for field, vocab in clf.vocabularies.items():
        take_probs = _per_take(probs[field], file_idx, len(test.files))
        take_acc = recognition_accuracy(take_probs, take_ids[field])
        window_acc = recognition_accuracy(probs[field], test.window_labels[field])
        majority = Counter(train_ids[field].tolist()).most_common(1)[0][0]
        chance_major = float(np.mean(take_ids[field] == majority))
        row = {"take_accuracy": take_acc, "window_accuracy": window_acc,
               "chance_uniform": 1.0 / len(vocab), "chance_majority": chance_major,
               "majority_label": vocab[majority],
               "train_accuracy": float(history[f"{field}_accuracy"][best]),
               "val_accuracy": (float(history[f"val_{field}_accuracy"][best]) if val is not None
                                else None)}
        results["fields"][field] = row
        print(f"| {field} | {take_acc:.3f} | {window_acc:.3f} | {1 / len(vocab):.3f} "
              f"({len(vocab)} labels) | {chance_major:.3f} ({vocab[majority]}) | "
              f"{row['train_accuracy']:.3f} | "
              + ("-" if val is None else f"{row['val_accuracy']:.3f}") + " |")

    rs = np.random.RandomState(args.seed)
    div_take = diversity(take_feats, S_D, rs)
    div_window = diversity(feats, S_D, rs)
    fid = frechet_distance(train_feats, feats)
    results.update(diversity_takes=div_take, diversity_windows=div_window, fid_train_test=fid)
    print(f"\nReal test takes in the classifier's {clf.feature_units} features (Action2Motion's "
          f"S_d = {S_D}, S_l = {S_L} pairs):")
    print(f"  diversity: {div_take:.3f} over {len(test.files)} takes (features averaged over each "
          f"take's windows), {div_window:.3f} over {test.n_windows} windows")
    print(f"  FID(training windows, test windows): {fid:.3f} ({len(train_feats)} vs {len(feats)} windows)")
    for field, vocab in clf.vocabularies.items():
        counts = Counter(take_ids[field].tolist())
        kept = np.isin(take_ids[field], [k for k, n in counts.items() if n >= 2])
        left = sorted(vocab[k] for k, n in counts.items() if n < 2)
        if kept.sum() < 2:
            print(f"  multimodality ({field}): no label has 2 test takes")
            continue
        mm = multimodality(take_feats[kept], take_ids[field][kept], S_L, rs)
        wkeep = kept[file_idx]
        mm_w = multimodality(feats[wkeep], test.window_labels[field][wkeep], S_L, rs)
        n_labels = len(set(take_ids[field][kept].tolist()))
        results["fields"][field].update(multimodality_takes=mm, multimodality_windows=mm_w,
                                        multimodality_labels=n_labels,
                                        multimodality_takes_used=int(kept.sum()),
                                        multimodality_left_out=left)
        print(f"  multimodality ({field}): {mm:.3f} over {int(kept.sum())} takes of {n_labels} "
              f"labels, {mm_w:.3f} over their {int(wkeep.sum())} windows"
              + (f"; labels with one test take left out: {', '.join(left)}" if left else ""))
    (args.out / "classifier.json").write_text(json.dumps(results, indent=2))
    print(f"\n[classifier] wrote {args.out / (ENTRY + '.keras')} and {args.out / 'classifier.json'}")


if __name__ == "__main__":
    main()
