"""The embedded default (``motionzoo demo``): the whole loop on synthetic data, on a CPU.

Makes synthetic 64-joint BVH data, trains the zoo's long-horizon recipe (``lstm3_long_small``),
the paper's recipe at CPU size (``lstm3_small``) and the zero-velocity baseline for a fixed time
budget, evaluates 400-frame generations against the real continuation (Table 1 with bone error,
position error and motion retention), and writes the figures, a GIF of the headline model's
generation and a generated BVH file. Next to them it shows what the same recipe reaches with real
data: the shipped preset continuing its seed clip (a GIF, and ``demo_vs_preset.png``, poses of
both generations side by side), with the quality its card records; and the conditioned preset
``lstm3_long_small_cond`` asked for a label schedule from its seed clip (walk, then run, then
bow: ``lstm3_long_small_cond_schedule.gif`` and a pose strip per segment).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from motionzoo import plots
from motionzoo.datasets import make_synthetic
from motionzoo.evaluation import evaluate_models
from motionzoo.export import save_generated
from motionzoo.presets import list_presets, load_preset, preset_seed, quality_rows
from motionzoo.runs import run_splits, train_run
from motionzoo.synthesis import generate, seed_window

#: The model whose generation the GIF and the BVH show.
HEADLINE = "lstm3_long_small"
#: The conditioned preset that shows a label schedule, and the labels of its three segments.
CONDITIONED = "lstm3_long_small_cond"
SCHEDULE = ({"content": "walk", "style": "normal"}, {"content": "run", "style": "normal"},
            {"content": "bow", "style": "normal"})

#: (run name, zoo entry, overrides): the headline recipe, the paper's recipe at CPU size and the
#: baseline, all at the headline's 30 fps and 2-second window so one test set serves them all.
DEMO_MODELS = (
    (HEADLINE, HEADLINE, {}),
    ("lstm3_small", "lstm3_small", {"fps": 30, "window": 60, "step": 5}),
    ("zero_velocity", "zero_velocity", {"fps": 30, "window": 60, "step": 5}),
)
#: share of the training time each trainable model gets (the rest split evenly)
_SHARES = {HEADLINE: 0.7}


def run_demo(out: str | Path = "demo_out", *, minutes: float = 5.0, seed: int = 0,
             n_files: int = 12, n_frames: int = 2400, eval_frames: int = 400,
             eval_seeds: int = 32, models=DEMO_MODELS, verbose: int = 1) -> dict[str, Path]:
    """Run the demo and return the paths it wrote.

    Args:
        out: output directory.
        minutes: training time shared by all trainable models.
        seed: data and split seed.
        n_files, n_frames: size of the synthetic data (120 fps).
        eval_frames: frames generated per test seed (the paper: 400).
        eval_seeds: test seeds evaluated.
        models: (run name, zoo entry, overrides) triples.
        verbose: 1 prints progress and Keras' progress bars, 0 is quiet.

    Example:
        >>> from motionzoo.demo import run_demo
        >>> paths = run_demo("demo_out", minutes=3)                # doctest: +SKIP
        >>> paths["table"]                                          # doctest: +SKIP
        PosixPath('demo_out/evaluation/table.md')
    """
    def say(message: str) -> None:
        if verbose:
            print(f"[demo] {message}", flush=True)

    started = time.perf_counter()
    out = Path(out)
    data_dir = out / "data"
    say(f"writing {n_files} synthetic 64-joint BVH files of {n_frames} frames to {data_dir}")
    paths = sorted(data_dir.glob("*.bvh")) if data_dir.is_dir() else []
    if len(paths) != n_files:
        paths = make_synthetic(data_dir, n_files=n_files, n_frames=n_frames, seed=seed)
    source = [str(p) for p in paths]

    trainable = [m[0] for m in models if m[1] != "zero_velocity"]
    shares = {n: _SHARES[n] for n in trainable if n in _SHARES}
    rest = [n for n in trainable if n not in shares]
    left = max(1.0 - sum(shares.values()), 0.0) if rest else 0.0
    shares.update({n: left / len(rest) for n in rest})
    total = sum(shares.values()) or 1.0
    runs = {}
    for run_name, entry, overrides in models:
        budget = minutes * 60.0 * shares[run_name] / total if run_name in shares else None
        say(f"training {run_name} ({entry}{', ' + str(overrides) if overrides else ''})"
            + (f" for up to {budget:.0f} s" if budget else ""))
        runs[run_name] = train_run(entry, out / "runs" / run_name, data=source, epochs=1000,
                                   overwrite=True, patience=5, overrides=overrides, seed=seed,
                                   time_budget=budget,
                                   quality_frames=60, quality_seeds=4, verbose=verbose and 2,
                                   cm_per_unit=1.0)   # the synthetic data are in cm

    first = next(iter(runs.values()))
    _, _, test = run_splits(first)
    say(f"evaluating {len(runs)} models on up to {eval_seeds} test seeds x {eval_frames} frames")
    # each run's model carries its normaliser and representation
    report = evaluate_models({name: run.model for name, run in runs.items()},
                             test, n_frames=eval_frames, n_seeds=eval_seeds, mode="auto",
                             truth_frames=min(eval_frames, 100), verbose=0)
    eval_dir = out / "evaluation"
    report.save(eval_dir)
    written = {"table": eval_dir / "table.md", "csv": eval_dir / "table.csv",
               **plots.save_figures(report, eval_dir)}

    best = runs.get(HEADLINE, first)
    seeds, _ = test.seeds(1, min(eval_frames, 100))
    generated = generate(best.model, seeds, eval_frames, mode="auto", parents=test.parents,
                         verbose=0)[0]
    motion = np.concatenate([seeds[0], generated])
    written["gif"] = save_generated(out / f"{best.name}_generated.gif", motion,
                                     seed_frames=len(seeds[0]), skeleton=best.skeleton, fps=test.fps)
    written["bvh"] = save_generated(out / f"{best.name}_generated.bvh", motion,
                                     seed_frames=len(seeds[0]), skeleton=best.skeleton, fps=test.fps)
    preset_rows, card = _preset_generation(out, eval_frames, written, verbose=verbose)
    if "preset_gif" in written:
        # the skeleton, not bare parents: its rest offsets choose the links drawn
        demo_motion = (motion, best.skeleton if best.skeleton is not None else test.parents, len(seeds[0]))
        strip = {f"this demo's {best.name}\n(synthetic, minutes)": demo_motion, **preset_rows}
        plots.plot_pose_strip(strip, out / "demo_vs_preset.png", fps=test.fps)
        written["strip"] = out / "demo_vs_preset.png"
    _schedule_generation(out, written, max(eval_frames // len(SCHEDULE), 30), verbose=verbose)
    if verbose:
        print()
        print(report.to_markdown())
        print()
        if card:
            row = dict(quality_rows(card)).get(HEADLINE, {})
            figures = ", ".join(f"{k} {row[k]:.3g}" for k in ("IJV_bones", "err_400ms", "retention_worst")
                                if row.get(k) is not None)
            print(f"preset {HEADLINE} (trained on real data, {card['training']['data'].split(';')[0]}): "
                  f"{figures} on its held-out takes; see {written['strip']}")
            print()
        for key, path in written.items():
            print(f"  {key:>10}: {path}")
        print(f"  {'runs':>10}: {out / 'runs'}")
        print(f"[demo] done in {time.perf_counter() - started:.0f} s")
    return written


def _schedule_generation(out: Path, written: dict, segment: int, *, verbose: int) -> None:
    """The conditioned preset asked for a label schedule (walk, then run, then bow, ``segment``
    frames each) from its seed clip: a GIF and a pose strip per segment (nothing if the preset
    is not installed)."""
    if CONDITIONED not in list_presets():
        return
    model = load_preset(CONDITIONED, quiet=not verbose)
    seed, skeleton, fps = seed_window(model, preset_seed(CONDITIONED))
    schedule = [(i * segment, dict(labels)) for i, labels in enumerate(SCHEDULE)]
    n_frames = segment * len(SCHEDULE)
    generated = generate(model, seed[None], n_frames, labels=schedule, verbose=0)[0]
    whole = np.concatenate([seed, generated])
    written["schedule_gif"] = save_generated(out / f"{CONDITIONED}_schedule.gif", whole,
                                             seed_frames=len(seed), skeleton=skeleton, fps=fps,
                                             cm_per_unit=model.conventions.cm_per_unit)
    rows = {f"{lab['content']} (frames {start}-{start + segment})":
            (np.concatenate([seed, generated[start:start + segment]]), skeleton, len(seed))
            for start, lab in schedule}
    plots.plot_pose_strip(rows, out / f"{CONDITIONED}_schedule.png", fps=fps)
    written["schedule_strip"] = out / f"{CONDITIONED}_schedule.png"


def _preset_generation(out: Path, n_frames: int, written: dict, *, verbose: int) -> tuple[dict, dict | None]:
    """The shipped preset of the headline recipe continuing its own seed clip (a held-out real
    take): what the recipe reaches with real data and more than a demo's minutes. Adds the GIF
    to ``written`` and returns its row for the pose strip and the preset's card (nothing if the
    preset is not installed)."""
    if HEADLINE not in list_presets():
        return {}, None
    model = load_preset(HEADLINE, quiet=not verbose)
    seed, skeleton, fps = seed_window(model, preset_seed(HEADLINE))
    generated = generate(model, seed[None], n_frames, mode="auto", verbose=0)[0]
    whole = np.concatenate([seed, generated])
    written["preset_gif"] = save_generated(out / f"preset_{HEADLINE}_generated.gif", whole,
                                           seed_frames=len(seed), skeleton=skeleton, fps=fps,
                                           cm_per_unit=model.conventions.cm_per_unit)
    return {f"preset {HEADLINE}\n(real takes)": (whole, skeleton, len(seed))}, model.preset_card
