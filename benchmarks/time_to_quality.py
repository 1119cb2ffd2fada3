"""Quality per CPU-minute: how long the headline recipe needs to reach the preset card's figures.

Trains ``lstm3_long_small`` on Bandai-Namco dataset 1 (the file split of benchmarks/quality.py,
seed 0: 148 training takes, 26 held out) for ``--minutes`` of wall time, as its preset was
trained, keeping every epoch's weights and the wall time at its end. Then every epoch is scored
as the card scores the preset (128 test seeds x 400 generated frames, stateful, against the next
60 real frames) and the first epoch that reaches each target is printed:

- the figures issue 20 names (the card of the time): IJV_bones <= 0.84 cm, retention_worst >= 0.83,
  err_400ms <= 14.6 cm;
- the shipped card's own figures (``motionzoo/presets/lstm3_long_small/card.json``);

with retention_worst also at most 1.25 (the headline's range: more is jitter, not motion). How
noisy that is shows in the epochs that meet each target, and in the epoch the run itself keeps
by its validation monitor, both printed.

Writes ``time_to_quality.json`` and ``time_to_quality.png`` (test figures and the validation
figures of the training history against wall time) in ``--out``. The machine's ISA is printed.

Run (the training needs the cores alone):
    python benchmarks/time_to_quality.py --minutes 15 --out runs/time_to_quality
    python benchmarks/time_to_quality.py --minutes 7.5 --quality-frames 400 --quality-seeds 64 \
        --out runs/time_to_quality_half     # half the time, a monitor with the card's 400 frames
    python benchmarks/time_to_quality.py --reuse --average 4 --out runs/time_to_quality_half
    python benchmarks/time_to_quality.py --minutes 15 --units 384 --out runs/time_to_quality_384
    python benchmarks/time_to_quality.py --minutes 7.5 --entry lstm3_long_small_gauss --temperature 0.5 \
        --out runs/time_to_quality_gauss      # the Gaussian head, scored by its draws
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import motionzoo  # noqa: F401  (torch backend, flush denormals)

# isort: split
import keras
import torch

from motionzoo.data import MotionSequence
from motionzoo.data.splits import file_split
from motionzoo.evaluation import evaluate_models
from motionzoo.runs import load_run, train_run

DEFAULT_DATA = Path(os.environ.get("MOTIONZOO_BVH_DIR",
                                   Path(__file__).resolve().parents[2] / "shared" / "data" / "bvh"))
ENTRY = "lstm3_long_small"
EVAL_WINDOW, TRUTH_FRAMES = 60, 60
ISSUE_TARGETS = {"IJV_bones": ("<=", 0.84), "retention_worst": (">=", 0.83), "err_400ms": ("<=", 14.6)}
COLUMNS = ("IJV_bones", "retention_worst", "err_400ms")
RETENTION_MAX = 1.25


class EpochWeights(keras.callbacks.Callback):
    """Saves the weights after every epoch with the wall time since training began."""

    def __init__(self, folder: Path) -> None:
        super().__init__()
        self.folder = folder
        self.start = time.perf_counter()
        self.times: dict[int, float] = {}

    def on_epoch_end(self, epoch: int, logs=None) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        self.model.save_weights(self.folder / f"epoch_{epoch + 1:03d}.weights.h5")
        self.times[epoch + 1] = time.perf_counter() - self.start
        (self.folder / "times.json").write_text(json.dumps(self.times))


def _meets(row: dict, targets: dict) -> bool:
    return row["retention_worst"] <= RETENTION_MAX and all(
        row[c] <= v if op == "<=" else row[c] >= v for c, (op, v) in targets.items())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA / "bandai_namco_dataset1")
    ap.add_argument("--out", type=Path, default=Path("runs/time_to_quality"))
    ap.add_argument("--minutes", type=float, default=15.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-seeds", type=int, default=128)
    ap.add_argument("--frames", type=int, default=400)
    ap.add_argument("--reuse", action="store_true", help="score the epochs of a finished run")
    ap.add_argument("--entry", default=ENTRY,
                    help="zoo entry to train (lstm3_long_small_gauss: the recipe with a Gaussian head)")
    ap.add_argument("--temperature", type=float, default=None,
                    help="score sampled generation at this temperature (a stochastic head's draws)")
    ap.add_argument("--long", type=int, default=0,
                    help="also generate this many frames from 8 test seeds with the kept epoch "
                         "(finite? retention per 1000 frames)")
    ap.add_argument("--units", type=int, default=None,
                    help="the recipe at this width instead of its 256 (a larger model in the same time)")
    ap.add_argument("--average", type=int, default=0,
                    help="also score the mean weights of this many consecutive epochs (ending at "
                         "every second epoch from twice this many)")
    ap.add_argument("--quality-frames", type=int, default=200,
                    help="frames the run's validation monitor generates per seed (the preset's: 200)")
    ap.add_argument("--quality-seeds", type=int, default=32,
                    help="validation seeds of the run's monitor (the preset's: 32)")
    args = ap.parse_args()
    print(f"[time_to_quality] ISA {torch.backends.cpu.get_cpu_capability()}, "
          f"{torch.get_num_threads()} threads", flush=True)
    train_files, test_files = file_split(args.data, 0.15, args.seed)
    directory, folder = args.out / args.entry, args.out / "epochs"
    if not (args.reuse and (folder / "times.json").is_file()):
        saver = EpochWeights(folder)
        train_run(args.entry, directory, data=train_files, epochs=10_000, patience=10_000, seed=args.seed,
                  time_budget=args.minutes * 60, val=0.1, test=0, by="file",
                  quality_frames=args.quality_frames, quality_seeds=args.quality_seeds, verbose=2,
                  cm_per_unit=1.0, callbacks=[saver], overwrite=True,
                  overrides=None if args.units is None else {"units": args.units})
    times = {int(k): v for k, v in json.loads((folder / "times.json").read_text()).items()}
    run = load_run(directory)
    model = run.model
    card = json.loads((Path(motionzoo.__file__).parent / "presets" / ENTRY / "card.json").read_text())
    shipped = card["quality"]["table"][ENTRY]
    card_targets = {"IJV_bones": ("<=", shipped["IJV_bones"]),
                    "retention_worst": (">=", shipped["retention_worst"]),
                    "err_400ms": ("<=", shipped["err_400ms"])}
    test = MotionSequence(test_files, window=EVAL_WINDOW, step=10, normalize=False, shuffle=False,
                          cm_per_unit=1.0, fps=30, verbose=False)
    rows = []
    for epoch in sorted(times):
        model.load_weights(folder / f"epoch_{epoch:03d}.weights.h5")
        report = evaluate_models({ENTRY: model}, test, n_frames=args.frames, truth_frames=TRUTH_FRAMES,
                                 n_seeds=args.n_seeds, mode="stateful", verbose=0,
                                 sample=args.temperature is not None, temperature=args.temperature)
        row = {"epoch": epoch, "minutes": times[epoch] / 60,
               **{c: float(report.table[ENTRY][c]) for c in COLUMNS}}
        rows.append(row)
        print(f"[time_to_quality] epoch {epoch:3d} at {row['minutes']:5.1f} min: "
              + ", ".join(f"{c} {row[c]:.3f}" for c in COLUMNS), flush=True)
    first, meeting = {}, {}
    for name, targets in (("issue 20's figures", ISSUE_TARGETS), ("the shipped card's", card_targets)):
        hits = [r for r in rows if _meets(r, targets)]
        first[name] = None if not hits else {"epoch": hits[0]["epoch"], "minutes": hits[0]["minutes"]}
        meeting[name] = [r["epoch"] for r in hits]
        said = "never" if not hits else f"first epoch {hits[0]['epoch']} at {hits[0]['minutes']:.1f} min"
        print(f"[time_to_quality] {name} ("
              + ", ".join(f"{c} {op} {v:.3g}" for c, (op, v) in targets.items())
              + f", retention_worst <= {RETENTION_MAX}): {said}; met by {len(hits)} of {len(rows)} "
              f"epochs: {[r['epoch'] for r in hits]}")
    state = json.loads((directory / "state.json").read_text())
    kept = next((r for r in rows if r["epoch"] == state.get("kept_epoch")), None)
    if kept is not None:
        print(f"[time_to_quality] the run keeps epoch {kept['epoch']} (its validation monitor, "
              f"{args.quality_seeds} seeds x {args.quality_frames} frames) at {kept['minutes']:.1f} min: "
              + ", ".join(f"{c} {kept[c]:.3f}" for c in COLUMNS) + "; meets issue 20's figures: "
              f"{_meets(kept, ISSUE_TARGETS)}, the card's: {_meets(kept, card_targets)}")
    long = _long_run(model, folder, kept["epoch"], test, args) if args.long and kept is not None else None
    averaged = _averages(model, folder, sorted(times), args.average, test, args) if args.average else []
    result = {"entry": args.entry, "temperature": args.temperature, "minutes": args.minutes,
              "isa": torch.backends.cpu.get_cpu_capability(),
              "rows": rows, "first": first, "meeting": meeting, "kept": kept, "long": long,
              "averaged": averaged,
              "targets": {"issue": ISSUE_TARGETS, "card": card_targets, "retention_max": RETENTION_MAX}}
    stem = "time_to_quality" + ("" if args.temperature is None else f"_T{args.temperature:g}")
    (args.out / f"{stem}.json").write_text(json.dumps(result, indent=1))
    _plot(rows, directory / "history.csv", times, args.out / f"{stem}.png", card_targets, args.entry)
    print(f"[time_to_quality] written {args.out / stem}.json and .png")


def _long_run(model, folder: Path, epoch: int, test, args) -> dict:
    """``--long`` frames from 8 test seeds with ``epoch``'s weights, sampled as the scoring."""
    import numpy as np

    from motionzoo import metrics
    from motionzoo.synthesis import generate

    model.load_weights(folder / f"epoch_{epoch:03d}.weights.h5")
    seed, truth = test.seeds(8, TRUTH_FRAMES)
    frames = generate(model, seed, args.long, verbose=0, sample=args.temperature is not None,
                      temperature=args.temperature, random_state=0)
    ref = metrics.mean_step(truth)
    blocks = [round(float(metrics.mean_step(frames[:, max(0, i - 1):i + 1000]) / ref), 3)
              for i in range(0, args.long, 1000)]
    out = {"epoch": epoch, "frames": args.long, "finite": bool(np.isfinite(frames).all()),
           "retention_per_1000": blocks}
    print(f"[time_to_quality] {args.long} frames x 8 seeds from epoch {epoch}: finite {out['finite']}, "
          f"retention per 1000 frames {blocks}", flush=True)
    return out


def _averages(model, folder: Path, epochs: list[int], k: int, test, args) -> list[dict]:
    """Scores of the mean weights of ``k`` consecutive epochs (weight averaging, as an EMA of
    the weights would give), ending at every second epoch from ``2k``."""
    import numpy as np

    def weights(epoch):
        model.load_weights(folder / f"epoch_{epoch:03d}.weights.h5")
        return [v.numpy().copy() for v in model.weights]

    out = []
    for end in range(2 * k, epochs[-1] + 1, 2):
        span = [weights(e) for e in range(end - k + 1, end + 1)]
        for i, v in enumerate(model.weights):
            v.assign(np.mean([w[i] for w in span], axis=0))
        report = evaluate_models({ENTRY: model}, test, n_frames=args.frames, truth_frames=TRUTH_FRAMES,
                                 n_seeds=args.n_seeds, mode="stateful", verbose=0)
        row = {"epochs": [end - k + 1, end], **{c: float(report.table[ENTRY][c]) for c in COLUMNS}}
        out.append(row)
        print(f"[time_to_quality] mean weights of epochs {end - k + 1}-{end}: "
              + ", ".join(f"{c} {row[c]:.3f}" for c in COLUMNS), flush=True)
    return out


def _plot(rows, history_csv: Path, times: dict, path: Path, card_targets: dict, entry: str) -> None:
    import csv

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    minutes = [r["minutes"] for r in rows]
    val = list(csv.DictReader(history_csv.open())) if history_csv.is_file() else []
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for ax, c in zip(axes, COLUMNS):
        ax.plot(minutes, [r[c] for r in rows], "o-", label="test (128 seeds x 400 frames)")
        key = "val_" + c.lower()
        if val and key in val[0]:
            vm = [times.get(int(v["epoch"]) + 1) for v in val]
            pts = [(m / 60, float(v[key])) for m, v in zip(vm, val) if m is not None]
            ax.plot(*zip(*pts), ".--", alpha=0.7, label="validation (history)")
        ax.axhline(ISSUE_TARGETS[c][1], color="tab:red", lw=0.8, label="issue 20's figure")
        ax.axhline(card_targets[c][1], color="tab:green", lw=0.8, label="shipped card")
        ax.set_xlabel("training wall time (min)")
        ax.set_title(c)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{entry} on Bandai-Namco dataset 1: quality against training time (2 cores)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
