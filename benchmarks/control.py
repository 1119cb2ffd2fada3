"""Motion on request: the figures of issue 19 section 4 (label control, schedules, paths).

Trains ``lstm3_long_small_cond`` (content + style, Gaussian head) on Bandai-Namco dataset 1 with
the file split of the rest of the project (seed 0: 148 training takes, 26 test takes), then
measures, with the ``classifier_gru`` preset (trained on real data only) as the judge:

- recognition accuracy per label field of generated takes for their requested label, against
  the real test takes' own accuracy (targets: content >= 0.8x, style >= 0.6x the real ratio);
- FID in the classifier's features against the real test takes, for the conditioned model, a
  label-shuffled control (the same model asked for random labels) and the unconditioned
  ``lstm3_long_small`` preset (target: the conditioned model below both);
- diversity (within 20% of the real data's) and multimodality (> 0, sampled takes);
- bones and motion: IJV_bones <= 1 cm, retention 0.75-1.25 in every 100-frame block of 400;
- a 3-label schedule over 900 frames: per-segment content accuracy >= 0.7 after 30 frames;
- path following: mean root distance from a 10 m commanded path <= 50 cm over 600 frames,
  foot skate no worse than unconstrained generation.

Run (training about 15 minutes alone on 2 cores; --reuse keeps a finished run):
    python benchmarks/control.py --out runs/control --epochs 30
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

import motionzoo  # noqa: F401  (torch backend)
from motionzoo import metrics, recognition
from motionzoo.data import MotionSequence
from motionzoo.data.splits import file_split
from motionzoo.evaluation import evaluate_models
from motionzoo.evaluation.recognition import RecognitionScorer, _take_features, segment_accuracy
from motionzoo.runs import load_run, train_run
from motionzoo.synthesis import generate, neutral_seed

DEFAULT_DATA = Path(os.environ.get("MOTIONZOO_BVH_DIR",
                                   Path(__file__).resolve().parents[2] / "shared" / "data" / "bvh"))
ENTRY = "lstm3_long_small_cond"
UNCONDITIONED = "lstm3_long_small"
#: the ten contents with 15 takes each (the other six have one take)
CONTENTS = ("walk", "walk-back", "walk-left", "walk-right", "run", "dash", "bow", "bye", "byebye",
            "guide")
EVAL_WINDOW, TRUTH_FRAMES = 60, 60      # seed frames (2 s at 30 fps), real frames scored
TRANSITION = 30                          # frames left out after a label switch
SCHEDULES = (("walk", "run", "bow"), ("run", "walk-back", "walk"), ("bow", "walk", "dash"),
             ("walk-left", "guide", "walk-right"), ("dash", "bye", "walk"), ("guide", "run", "byebye"))


def train(train_files, out: Path, epochs: int, minutes: float, reuse: bool, seed: int):
    directory = out / ENTRY
    state = directory / "state.json"
    if reuse and state.is_file() and json.loads(state.read_text()).get("completed"):
        print(f"[control] reusing {directory}", flush=True)
        return load_run(directory)
    print(f"[control] training {ENTRY} for {epochs} epochs (at most {minutes:g} min)", flush=True)
    t = time.perf_counter()
    run = train_run(ENTRY, directory, data=train_files, epochs=epochs, patience=10_000, seed=seed,
                    time_budget=minutes * 60, val=0.1, test=0, by="file", quality_frames=200,
                    quality_seeds=32, verbose=2, cm_per_unit=1.0)   # Bandai-Namco is in cm
    print(f"[control] {ENTRY}: {time.perf_counter() - t:.0f} s, {run.trained_epochs} epochs", flush=True)
    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA / "bandai_namco_dataset1")
    ap.add_argument("--out", type=Path, default=Path("runs/control"))
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--minutes", type=float, default=30.0, help="training time at most (issue: <= 30)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--test-share", type=float, default=0.15)
    ap.add_argument("--reuse", action="store_true")
    ap.add_argument("--train-only", action="store_true")
    ap.add_argument("--classifier", default="classifier_gru", help="the judge: a preset or run")
    ap.add_argument("--n-seeds", type=int, default=128)
    ap.add_argument("--frames", type=int, default=400)
    ap.add_argument("--long-frames", type=int, default=10_000)
    ap.add_argument("--temperatures", type=float, nargs="+", default=[1.0, 0.5, 0.4, 0.25])
    ap.add_argument("--strips", type=Path, default=None, help="write pose strips per label here")
    args = ap.parse_args()
    train_files, test_files = file_split(args.data, args.test_share, args.seed)
    print(f"[control] {len(train_files)} training takes, {len(test_files)} test takes "
          f"(file-level split, seed {args.seed})", flush=True)
    run = train(train_files, args.out, args.epochs, args.minutes, args.reuse, args.seed)
    if args.train_only:
        return
    results = evaluate(run, test_files, args)
    (args.out / "control.json").write_text(json.dumps(results, indent=1, default=float))
    (args.out / "control.md").write_text(markdown(results))
    print(f"[control] written {args.out / 'control.json'} and control.md")
    print(markdown(results))


def markdown(r: dict) -> str:
    """The tables of docs/results.md from the results."""
    f = lambda v: "n/a" if v is None else (f"{v:.3g}" if isinstance(v, float) else str(v))  # noqa: E731
    rows = ["| row | IJV_bones (cm) | retention worst | acc content | acc style | FID | diversity | "
            "multimodality content | foot skate |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name, v in r["own_labels"].items():
        rows.append(f"| {name} | {f(v['IJV_bones'])} | {f(v['retention_worst'])} | "
                    f"{f(v['acc_content'])} | {f(v['acc_style'])} | {f(v['fid'])} | {f(v['diversity'])} | "
                    f"{f(v['multimodality_content'])} | {f(v['foot_skate'])} |")
    o, n, sc, p = r["other_labels"], r["no_seed"], r["schedule"], r["path"]
    rows += ["", "| asked for | content acc | style acc | FID | retention per block |",
             "|---|---:|---:|---:|---|",
             f"| real test takes, whole ({r['real_takes']['takes']}) | "
             f"{f(r['real_takes']['acc']['content'])} | "
             f"{f(r['real_takes']['acc']['style'])} | | |",
             f"| another content, random style (after 30 frames) | {f(o['acc']['content'])} | "
             f"{f(o['acc']['style'])} | {f(o['fid'])} | {o['retention_blocks']} |",
             f"| no seed, 10 contents x 15 styles | {f(n['acc']['content'])} | {f(n['acc']['style'])} | | "
             f"{n['retention_blocks']} |",
             f"| schedule of 3 contents, per segment after 30 frames | "
             f"{' / '.join(f(a) for a in sc['per_segment_content_accuracy'])} | | | "
             f"{sc['retention_blocks']} |",
             "", "| sample=True, temperature | multimodality (same seed and labels) | retention per block |",
             "|---:|---:|---|"]
    for t, v in r["sampling"]["temperatures"].items():
        rows.append(f"| {t} | {f(v['multimodality_same_seed'])} | {v['retention_blocks']} |")
    long = r["sampling"]["long"]
    rows += ["", f"10,000 sampled frames x 8 at temperature {long['temperature']}: finite "
             f"{long['finite']}, retention per 1000 {long['retention_per_1000']}",
             "", f"Path: a {p['path_cm'] / 100:.0f} m loop over {p['frames']} frames, {p['takes']} walks: "
             f"mean root distance {f(p['mean_distance_cm'])} cm (unsteered "
             f"{f(p['free_mean_distance_cm'])} cm); foot skate "
             f"{f(p['skate_cm_per_contact_step'])} cm per contact step (unsteered "
             f"{f(p['free_skate_cm_per_contact_step'])}); with `fix_feet=True` "
             f"{f(p['fix_feet_skate_cm_per_contact_step'])} (unsteered "
             f"{f(p['fix_feet_free_skate_cm_per_contact_step'])})"]
    return "\n".join(rows) + "\n"


def _ids(clf, field: str, labels) -> np.ndarray:
    return np.asarray(clf.labels.encode(field, list(labels)), dtype=np.int64)


def _accuracy(clf, takes: np.ndarray, requested: dict) -> dict:
    """Per-field accuracy of takes (N, F, 3J) for requested {field: [label]}, and their features."""
    _, feats, probs = _take_features(clf, takes)
    return {f: recognition.recognition_accuracy(probs[f], _ids(clf, f, requested[f]))
            for f in clf.fields}, feats


def _blocks(frames: np.ndarray, ref: float) -> list[float]:
    return [round(float(r), 3) for r in metrics.retention(frames, ref, block=100)]


def evaluate(run, test_files, args) -> dict:
    clf = motionzoo.load(args.classifier)
    cond, uncond = run.model, motionzoo.load(UNCONDITIONED)
    test = MotionSequence(test_files, window=EVAL_WINDOW, step=10, normalize=False, shuffle=False,
                          cm_per_unit=1.0, fps=30, labels="bandai", verbose=False)
    rng = np.random.default_rng(args.seed)
    out: dict = {"classifier": args.classifier, "epochs": run.trained_epochs}
    t0 = time.perf_counter()

    # 1. every test seed continued as its own labels (the distribution of the real test takes)
    report = evaluate_models({ENTRY: cond, UNCONDITIONED: uncond}, test, n_frames=args.frames,
                             truth_frames=TRUTH_FRAMES, n_seeds=args.n_seeds, mode="stateful",
                             classifier=clf, verbose=0)
    report.save(args.out / "evaluation")
    cols = ["IJV_bones", "retention_worst", "acc_content", "acc_style", "fid", "diversity",
            "multimodality_content", "multimodality_style", "foot_skate"]
    table = {row: {c: report.table[row].get(c) for c in cols} for row in report.table}
    out["own_labels"] = table
    out["retention_blocks"] = {n: [round(float(r), 3) for r in v]
                               for n, v in report.retention_per_block.items()}
    ref = float(report.settings["reference_step"])
    print(f"\n1. own labels: {len(test.seeds(args.n_seeds, TRUTH_FRAMES)[0])} test seeds x "
          f"{args.frames} frames (recognition on the whole take; the real row: the real "
          f"{TRUTH_FRAMES} frames after each seed)")
    for row, vals in table.items():
        print(f"   {row:24s} " + " ".join(f"{c} {vals[c]:.3g}" for c in cols if vals.get(c) is not None))
    print(f"   retention per 100-frame block: {out['retention_blocks']}")

    # the reference of the accuracy targets: the real test takes, whole, as the classifier's card
    takes = test.take_positions()          # every take with a window, in the order of its ids
    real_labels = {f: test.labels.decode(f, v) for f, v in test.take_label_ids().items()}
    out["real_takes"] = {"acc": _accuracy(clf, takes, real_labels)[0], "takes": len(takes)}
    print(f"   real test takes (whole, {len(takes)}): accuracy {out['real_takes']['acc']}")

    # 2. the same seeds asked for another content (and a random style): control, and the
    #    label-shuffled control of FID
    seed, _ = test.seeds(args.n_seeds, TRUTH_FRAMES)
    own = {f: list(test.labels.decode(f, v)) for f, v in test.seed_labels(args.n_seeds, TRUTH_FRAMES).items()}
    styles = clf.vocabularies["style"]
    other = {"content": [rng.choice([c for c in CONTENTS if c != mine]) for mine in own["content"]],
             "style": [rng.choice(styles) for _ in own["style"]]}
    frames = generate(cond, seed, args.frames, labels=other, verbose=0)
    acc, _ = _accuracy(clf, frames[:, TRANSITION:], other)
    scorer = RecognitionScorer(clf, test, args.n_seeds, TRUTH_FRAMES)
    shuffled = scorer.score(frames, requested={f: _ids(clf, f, other[f]) for f in clf.fields})
    out["other_labels"] = {"acc": acc, "fid": shuffled["fid"], "diversity": shuffled["diversity"],
                           "retention_blocks": _blocks(frames, ref)}
    print(f"\n2. the seeds asked for another content and a random style (accuracy after "
          f"{TRANSITION} frames): {acc}; FID {shuffled['fid']:.3g} (label-shuffled control)")

    # 3. no seed: the labels' neutral pose, every content x style
    grid = [(c, s) for c in CONTENTS for s in styles]
    asked = {"content": [c for c, _ in grid], "style": [s for _, s in grid]}
    frames = generate(cond, neutral_seed(cond, asked), args.frames, labels=asked, verbose=0)
    acc, _ = _accuracy(clf, frames[:, TRANSITION:], asked)
    out["no_seed"] = {"acc": acc, "takes": len(grid), "retention_blocks": _blocks(frames, ref)}
    print(f"\n3. seed=None, {len(grid)} takes (10 contents x 15 styles): accuracy {acc}, "
          f"retention per block {out['no_seed']['retention_blocks']}")

    # 4. sampling: several draws per seed and labels, at a few temperatures (independent
    #    per-frame draws add jitter: retention above 1 at full temperature)
    k, draws = min(16, len(seed)), 5
    mine = {f: v[:k] for f, v in own.items()}
    out["sampling"] = {"draws": draws, "seeds": k, "temperatures": {}}
    for temperature in args.temperatures:
        takes = np.concatenate([generate(cond, seed[:k], args.frames, labels=mine, sample=True,
                                         temperature=temperature, random_state=d, verbose=0)
                                for d in range(draws)])
        _, feats = _accuracy(clf, takes, {f: v * draws for f, v in mine.items()})
        mm = recognition.multimodality(feats, np.tile(np.arange(k), draws), n_pairs=draws,
                                       random_state=0)
        blocks = _blocks(takes, ref)
        out["sampling"]["temperatures"][str(temperature)] = {"multimodality_same_seed": mm,
                                                             "retention_blocks": blocks}
        print(f"\n4. sample=True, temperature {temperature}: {draws} draws of {k} seeds: "
              f"multimodality within a seed and its labels {mm:.3g}; retention per block {blocks}")
    t_long = min(args.temperatures, key=lambda t: abs(
        np.mean(out["sampling"]["temperatures"][str(t)]["retention_blocks"]) - 1))
    long = generate(cond, seed[:8], args.long_frames, labels={f: v[:8] for f, v in own.items()},
                    sample=True, temperature=t_long, random_state=0, verbose=0)
    out["sampling"]["long"] = {
        "temperature": t_long, "finite": bool(np.isfinite(long).all()),
        "retention_per_1000": [round(float(metrics.mean_step(long[:, max(0, i - 1):i + 1000]) / ref), 3)
                               for i in range(0, args.long_frames, 1000)]}
    print(f"   {args.long_frames} frames x 8 sampled at temperature {t_long}: {out['sampling']['long']}")

    # 5. a 3-label schedule over 900 frames (the style: the seed's)
    n = min(len(seed), 36)
    plans = [SCHEDULES[i % len(SCHEDULES)] for i in range(n)]
    starts = (0, 300, 600)
    schedule = [(start, {"content": [p[j] for p in plans], "style": own["style"][:n]})
                for j, start in enumerate(starts)]
    frames = generate(cond, seed[:n], 900, labels=schedule, verbose=0)
    per_segment = segment_accuracy(clf, frames, schedule, transition=TRANSITION)["content"]
    out["schedule"] = {"per_segment_content_accuracy": per_segment, "takes": n,
                       "retention_blocks": _blocks(frames, ref)}
    print(f"\n5. schedules of 3 contents over 900 frames, {n} takes: content accuracy per segment "
          f"after {TRANSITION} frames {per_segment}")
    # 6. path following: a 10 m loop, walked at the model's own speed
    out["path"] = follow_path(cond, seed, own, test, ref)
    if args.strips is not None:
        out["strips"] = strips(cond, seed[0], args.strips)
    out["seconds"] = time.perf_counter() - t0
    return out


STRIP_STYLES = ("normal", "old", "proud", "tired", "childish", "giant")


def strips(model, seed: np.ndarray, folder: Path, n_frames: int = 300) -> list[str]:
    """Pose strips from one test seed: every content (style normal), then walk in six styles."""
    from motionzoo import plots

    folder.mkdir(parents=True, exist_ok=True)
    skeleton, written = model.conventions.skeleton, []
    for name, asks in (("content", [{"content": c, "style": "normal"} for c in CONTENTS]),
                       ("style", [{"content": "walk", "style": s} for s in STRIP_STYLES])):
        rows = {}
        for ask in asks:
            frames = generate(model, seed[None], n_frames, labels=ask, verbose=0)[0]
            rows[ask[name]] = (np.concatenate([seed, frames]), skeleton, len(seed))
        path = folder / f"control_{name}.png"
        plots.plot_pose_strip(rows, path, columns=7, fps=30, view="side")
        written.append(str(path))
    print(f"   strips: {', '.join(written)}")
    return written


def loop_path(circumference_cm: float = 1000.0, points: int = 24):
    """A closed circle of ``circumference_cm`` through the start, turning left."""
    from motionzoo.control import RootPath

    r = circumference_cm / (2 * np.pi)
    a = np.linspace(0, 2 * np.pi, points + 1)
    return RootPath.from_waypoints(np.stack([r * (1 - np.cos(a)), r * np.sin(a)], axis=1), loop=True)


def follow_path(model, seed, own, test, ref, n_frames: int = 600, n: int = 32) -> dict:
    """Mean root distance from a commanded 10 m loop over ``n_frames``, and foot skate with and
    without the path, on ``n`` test seeds asked to walk (their own style)."""
    from motionzoo.control import path_error, seed_start
    from motionzoo.feet import foot_scores

    n = min(n, len(seed))
    labels = {"content": ["walk"] * n, "style": own["style"][:n]}
    rep = model.conventions.representation
    path = loop_path()
    origin, _ = seed_start(rep, seed[:n])
    free = generate(model, seed[:n], n_frames, labels=labels, verbose=0)
    steered = generate(model, seed[:n], n_frames, labels=labels, path=path, verbose=0)
    # the same two with planted feet locked (generate(..., fix_feet=True), motionzoo.feet)
    free_fixed = generate(model, seed[:n], n_frames, labels=labels, fix_feet=True, verbose=0)
    steered_fixed = generate(model, seed[:n], n_frames, labels=labels, path=path, fix_feet=True,
                             verbose=0)

    def skate(frames):
        s = foot_scores(frames, seed[:n], test.parents, test.joint_names, fps=test.fps)
        return float(s["skate_travel"].sum() / max(s["skate_steps"].sum(), 1))

    result = {"path_cm": path.length_cm, "frames": n_frames, "takes": n,
              "mean_distance_cm": path_error(steered, path, rep, 1.0, origin),
              "free_mean_distance_cm": path_error(free, path, rep, 1.0, origin),
              "skate_cm_per_contact_step": skate(steered),
              "free_skate_cm_per_contact_step": skate(free),
              "fix_feet_skate_cm_per_contact_step": skate(steered_fixed),
              "fix_feet_free_skate_cm_per_contact_step": skate(free_fixed),
              "fix_feet_mean_distance_cm": path_error(steered_fixed, path, rep, 1.0, origin),
              "retention_blocks": _blocks(steered, ref)}
    print(f"\n6. a {path.length_cm / 100:.0f} m loop over {n_frames} frames, {n} walks: mean root distance "
          f"{result['mean_distance_cm']:.1f} cm (unsteered: {result['free_mean_distance_cm']:.1f}); "
          f"foot skate {result['skate_cm_per_contact_step']:.3f} cm per contact step (unsteered "
          f"{result['free_skate_cm_per_contact_step']:.3f}); with fix_feet "
          f"{result['fix_feet_skate_cm_per_contact_step']:.3f} (unsteered "
          f"{result['fix_feet_free_skate_cm_per_contact_step']:.3f}, distance "
          f"{result['fix_feet_mean_distance_cm']:.1f} cm); retention per block {result['retention_blocks']}")
    return result


if __name__ == "__main__":
    main()
