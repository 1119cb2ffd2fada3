"""Turn a trained run directory into a preset (``tools/make_preset.py`` is its command line)."""
from __future__ import annotations

import datetime
import json
import math
import os
import warnings
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from motionzoo._io import atomic_open
from motionzoo.data.splits import file_split  # noqa: F401  (re-exported for tools/make_preset.py)
from motionzoo.presets import (
    _CARD_FORMAT,
    CARD,
    CARD_MD,
    PRESETS_DIR,
    WEIGHTS,
    PresetError,
    load_preset,
    regression_figures,
    sha256_file,
)

#: The licence of weights trained on Bandai-Namco data (the data's own licence).
BANDAI_NAMCO_LICENCE = {
    "name": "CC BY-NC 4.0",
    "url": "https://creativecommons.org/licenses/by-nc/4.0/",
    "attribution": "trained on Bandai-Namco-Research-Motiondataset, (c) Bandai Namco Research "
                   "Inc., CC BY-NC 4.0 (https://github.com/BandaiNamcoResearchInc/"
                   "Bandai-Namco-Research-Motiondataset); non-commercial use only",
}

QUALITY_COLUMNS = ("IJV_bones", "IJV_avg", "MID_avg", "Energy_avg", "Energy_std", "err_80ms",
                   "err_400ms", "err_1000ms", "retention_worst")
REGRESSION_COLUMNS = ("IJV_bones", "MID_avg", "Energy_avg", "err_400ms")


def _clean(value: Any) -> Any:
    if isinstance(value, (float, np.floating)):
        return None if not math.isfinite(float(value)) else round(float(value), 6)
    return value


def _write_text(path: Path, text: str) -> None:
    with atomic_open(path, "w", encoding="utf-8") as handle:
        handle.write(text)


def _write_weights(path: Path, weights: Sequence[np.ndarray], dtype: str) -> None:
    with atomic_open(path, "wb", suffix=".npz") as handle:
        np.savez_compressed(handle, **{f"w{i:03d}": w.astype(dtype) for i, w in enumerate(weights)})


def _scale(cm_per_unit: Any) -> str:
    return "unknown" if cm_per_unit is None else f"{cm_per_unit:g}"


def _overrides(overrides: Mapping | None) -> str:
    """`` with `units: 384` `` for a run whose entry was trained with overrides, else ``""``."""
    if not overrides:
        return ""
    return " with " + ", ".join(f"`{k}: {v}`" for k, v in overrides.items())


def _licence_and_training(card: Mapping) -> list[str]:
    """The card's licence section and the first lines of its training section (every preset)."""
    t = card["training"]
    return ["## Licence", "",
            f"{card['licence']['name']} ({card['licence']['url']}): {card['licence']['attribution']}.",
            "", "## Training", "",
            f"- recipe: zoo entry `{card['config']['name']}`{_overrides(t.get('overrides'))} "
            f"({card['n_params']:,} parameters)",
            f"- command: `{t['command']}`", f"- data: {t['data']}", f"- split: {t['split']}"]


def _markdown(card: Mapping) -> str:
    q = card["quality"]
    names = list(q["table"])
    lines = [f"# Preset `{card['name']}`", "", card.get("description", ""), "",
             "```bash", f"motionzoo generate --preset {card['name']} --seed walk.bvh --frames 1000 "
             f"--out walk.gif", "```", "",
             *_licence_and_training(card),
             *([f"- held-out takes ({len(card['training']['held_out'])}, never trained on; "
                f"card.json lists them under training.held_out, the training takes under "
                f"training.train_files): "
                + ", ".join(f"`{n}`" for n in card["training"]["held_out"])]
               if card["training"].get("held_out") else []),
             f"- trained: {card['training']['epochs']} epochs, best val_loss "
             f"{card['training'].get('best_val_loss')}",
             f"- conventions: {card['conventions']['representation']} representation, "
             f"{card['conventions']['fps']:g} fps, {card['conventions']['window']}-frame window, "
             f"cm_per_unit {_scale(card['conventions'].get('cm_per_unit'))}",
             f"- weights: `{card['weights']['file']}`, {card['weights']['dtype']}, sha256 "
             f"`{card['weights']['sha256']}` (checked on load)",
             *([f"- seed clip: `{card['seed']['file']}`, {card['seed']['source']}, so "
                f"`motionzoo.generate(model, preset_seed(name), n)` needs no data"]
               if card.get("seed") else []),
             "",
             "## Quality", "", q["protocol"], "",
             "| metric | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for col in q["columns"]:
        cells = [q["table"][n].get(col) for n in names]
        lines.append(f"| {col} | " + " | ".join("" if v is None else f"{v:.3f}" for v in cells) + " |")
    lines += ["", q["note"] + ".",
              "", "## Regression test", "",
              f"`tests/test_presets.py` regenerates {card['regression']['n_frames']} frames from the "
              f"first {card['regression']['seed_frames']} frames of "
              f"{', '.join('`' + f + '`' for f in card['regression']['files'])} "
              f"({card['regression']['data']}) and checks, within a relative tolerance of "
              f"{card['regression']['rtol']:.0%}:", "",
              "| figure | recorded |", "|---|---|"]
    lines += [f"| {k} | {v:.4f} |" for k, v in card["regression"]["figures"].items()]
    return "\n".join(lines) + "\n"


def write_seed(directory: str | os.PathLike, take: str | os.PathLike, frames: int) -> dict:
    """Write the first ``frames`` frames of the held-out BVH ``take`` as the preset's seed clip
    and record it (file, sha256, source) in the card; returns the card's ``seed`` entry."""
    from motionzoo.bvh import Motion, read_bvh, write_bvh
    from motionzoo.presets import CARD, SEED, sha256_file

    directory, take = Path(directory), Path(take)
    motion = read_bvh(take)
    if motion.n_frames < frames:
        raise ValueError(f"{take}: {motion.n_frames} frames, the seed clip needs {frames}")
    write_bvh(directory / SEED, Motion(motion.skeleton, motion.channels[:frames], motion.frame_time,
                                       position_channels=motion.position_channels))
    entry = {"file": SEED, "sha256": sha256_file(directory / SEED), "frames": int(frames),
             "source": f"{take.name}, frames 0-{frames - 1} (held out from training)"}
    card = json.loads((directory / CARD).read_text())
    card["seed"] = entry
    _write_text(directory / CARD, json.dumps(card, indent=1))
    _write_text(directory / CARD_MD, _markdown(card))
    return entry


def _train_files(training: Mapping) -> list[str]:
    """The file names of a run's training data (its recorded source)."""
    from motionzoo.data.sources import resolve_paths

    try:
        return sorted(p.name for p in resolve_paths(training.get("source")) or [])
    except (TypeError, ValueError, OSError):   # moved or array data: not recorded
        return []


def make_preset(run_dir: str | os.PathLike, name: str, *, out_root: str | os.PathLike = PRESETS_DIR,
                test_files: Sequence[str], regression_files: Sequence[str],
                bvh_root: str | os.PathLike, regression_data: str = "bandai_namco_dataset1",
                command: str, data: str, split: str, description: str | None = None,
                licence: Mapping[str, str] = BANDAI_NAMCO_LICENCE, n_seeds: int = 128,
                n_frames: int = 400, truth_frames: int = 60, regression_frames: int = 120,
                regression_rtol: float = 0.05, dtype: str = "auto",
                max_change: float = 0.02) -> Path:
    """Write ``out_root/name`` (float16 weights, card.json, PRESET.md) from a trained run.

    The card's quality table is measured here: ``n_frames`` generated frames (stateful) from up
    to ``n_seeds`` seed windows of ``test_files`` (the model's window, step 10, at its fps),
    scored against ``truth_frames`` real frames, for the float16 preset, the float32 run and the
    zero-velocity baseline. The regression figures are measured on the float16 preset.

    Args:
        run_dir: a completed run directory (``motionzoo train``).
        name: the preset's name (a directory name).
        out_root: where presets live (default: the package's ``motionzoo/presets``).
        test_files: BVH takes never seen in training (the run's held-out takes).
        regression_files: a few of them, by file name, for the CI check.
        bvh_root: the directory holding ``regression_data`` (tests: the ``bvh_dir`` fixture).
        command, data, split: how the run was trained, for the card.
        description: one line (default: the zoo entry's).
        licence: ``name``, ``url`` and ``attribution`` of the weights' licence.
        dtype: ``"float16"``, ``"float32"`` or ``"auto"`` (default): float16 unless a quality
            figure of the float16 weights moves by ``max_change`` (2 %) or more against the
            float32 run, then float32 (the card records both figures).

    Returns:
        The preset directory.
    """
    from motionzoo.data import MotionSequence
    from motionzoo.evaluation import GROUND_TRUTH, evaluate_models
    from motionzoo.models import build
    from motionzoo.runs import load_run

    run = load_run(run_dir)
    state_path = Path(run_dir) / "state.json"
    state = json.loads(state_path.read_text()) if state_path.is_file() else {}
    if not state.get("completed"):
        warnings.warn(f"{state_path}: the run has not completed", stacklevel=2)
    model, conv = run.model, run.model.conventions
    weights = model.get_weights()
    if any(np.abs(w).max(initial=0) >= 65504 for w in weights):
        raise PresetError(f"{run_dir}: a weight exceeds float16's range; keep float32")
    if dtype not in ("auto", "float16", "float32"):
        raise ValueError(f"make_preset: dtype must be 'auto', 'float16' or 'float32'; found {dtype!r}")
    directory = Path(out_root) / name
    directory.mkdir(parents=True, exist_ok=True)
    stored = "float32" if dtype == "float32" else "float16"
    _write_weights(directory / WEIGHTS, weights, stored)
    config = dict(run.config)
    card: dict[str, Any] = {
        "format": _CARD_FORMAT, "name": name,
        "description": description or config.get("description", ""),
        "config": config, "input_dim": int(model.input_dim), "n_params": int(model.count_params()),
        "conventions": conv.get_config(),
        # a conditioned model's label fields, vocabularies and neutral poses (None: unconditioned)
        "conditioning": (None if getattr(model, "conditioning", None) is None
                         else model.conditioning.get_config()),
        "weights": {"file": WEIGHTS, "dtype": stored, "sha256": sha256_file(directory / WEIGHTS),
                    "bytes": (directory / WEIGHTS).stat().st_size},
        "licence": dict(licence),
        "training": {"command": command, "data": data, "split": split,
                     "overrides": run.training.get("overrides") or None,
                     "epochs": run.metrics.get("epochs", state.get("epochs_done")),
                     "best_val_loss": state.get("best"),
                     "validation": {k: _clean(v) for k, v in run.metrics.items()},
                     "fingerprint": run.training.get("fingerprint"),
                     "windows": run.training.get("windows"),
                     # by name: motionzoo evaluate refuses scoring the preset on its training takes
                     "held_out": [Path(f).name for f in test_files],
                     "train_files": _train_files(run.training)},
        "created": datetime.date.today().isoformat(),
    }
    _write_text(directory / CARD, json.dumps(card, indent=1))
    preset = load_preset(directory, quiet=True)

    # a conditioned model is asked, per seed, for the labels of the take it comes from
    labels = None if getattr(model, "conditioning", None) is None else model.conditioning.labels
    test = MotionSequence(list(test_files), window=conv.window, step=10, normalize=False,
                          shuffle=False, cm_per_unit=conv.cm_per_unit, fps=conv.fps, verbose=False,
                          labels=labels)
    baseline = build("zero_velocity", input_dim=3 * test.n_joints, compile=False)
    report = evaluate_models({name: preset, "float32 run": model, "zero_velocity": baseline}, test,
                             n_frames=n_frames, truth_frames=truth_frames, n_seeds=n_seeds,
                             mode="stateful", verbose=0)
    table = {row: {c: _clean(report.table[row][c]) for c in QUALITY_COLUMNS}
             for row in (name, "zero_velocity", GROUND_TRUTH)}
    change = {c: (report.table[name][c] - report.table["float32 run"][c])
              / abs(report.table["float32 run"][c])
              for c in QUALITY_COLUMNS if report.table["float32 run"][c]}
    worst = float(max(abs(v) for v in change.values()))
    note = (f"{stored} weights against the float32 run: largest relative change of a figure "
            f"{worst:.2%}")
    if dtype == "auto" and stored == "float16" and worst >= max_change:
        # float16 moved a figure too much: ship float32, whose figures are the run's own
        note = (f"float16 weights moved a figure by {worst:.2%} (>= {max_change:.0%}: "
                f"{', '.join(f'{k} {v:+.2%}' for k, v in change.items())}), so the weights are "
                f"stored as float32")
        stored = "float32"
        _write_weights(directory / WEIGHTS, weights, stored)
        card["weights"].update(dtype=stored, sha256=sha256_file(directory / WEIGHTS),
                               bytes=(directory / WEIGHTS).stat().st_size)
        _write_text(directory / CARD, json.dumps(card, indent=1))
        preset = load_preset(directory, quiet=True)
        table[name] = {c: _clean(report.table["float32 run"][c]) for c in QUALITY_COLUMNS}
    card["quality"] = {
        "note": note,
        "protocol": (f"{report.settings['n_seeds']} seed windows of {conv.window} frames (step 10) "
                     f"from the {len(test.files)} of the {len(test_files)} held-out test takes "
                     f"long enough for a window, {n_frames} generated frames "
                     f"each (stateful), scored against the next {truth_frames} real frames; IJV over "
                     f"the rigid bones (non-rigid links left out: "
                     f"{report.settings['non_rigid_links']}); "
                     f"{'cm' if report.settings['cm_known'] else 'data units'}."),
        "columns": list(QUALITY_COLUMNS), "table": table,
        "test_files": [Path(f).name for f in test_files],
        "settings": {k: _clean(v) if not isinstance(v, list) else v
                     for k, v in report.settings.items()},
        "float16_relative_change": {c: round(float(v), 6) for c, v in change.items()},
        "float16_max_relative_change": round(float(max(abs(v) for v in change.values())), 6),
    }
    spec = {"data": regression_data, "files": [Path(f).name for f in regression_files],
            "seed_frames": conv.window, "truth_frames": truth_frames,
            "n_frames": regression_frames, "columns": list(REGRESSION_COLUMNS),
            "rtol": regression_rtol}
    spec["figures"] = {k: round(v, 6) for k, v in regression_figures(preset, bvh_root, spec).items()}
    card["regression"] = spec
    _write_text(directory / CARD, json.dumps(card, indent=1))
    write_seed(directory, Path(bvh_root) / regression_data / spec["files"][0], conv.window)
    return directory


# ------------------------------------------------------------------ a classifier preset
def _classifier_markdown(card: Mapping) -> str:
    acc = card["accuracy"]
    fields = list(acc["fields"])
    lines = [f"# Preset `{card['name']}` (motion classifier)", "", card.get("description", ""), "",
             "```python", "import motionzoo",
             f"motionzoo.classify({card['name']!r}, \"take.bvh\")   # {{field: {{label, probabilities}}}}",
             "```", "", "```bash",
             f"motionzoo evaluate --classifier {card['name']} ...   # recognition accuracy, FID, "
             f"diversity, multimodality", "```", "",
             *_licence_and_training(card),
             "- labels: " + ", ".join(f"{f} ({len(v)} labels)"
                                      for f, v in card["labels"]["vocabularies"].items()),
             f"- weights: `{card['weights']['file']}`, {card['weights']['dtype']}, sha256 "
             f"`{card['weights']['sha256']}` (checked on load)", "",
             "## Held-out accuracy", "", acc["protocol"], "",
             "| field | take accuracy | float32 | chance (uniform) | chance (majority) |",
             "|---|---|---|---|---|"]
    for f in fields:
        row = acc["fields"][f]
        lines.append(f"| {f} | {row['take_accuracy']:.3f} | {row['float32_take_accuracy']:.3f} | "
                     f"{row['chance_uniform']:.3f} | {row['chance_majority']:.3f} "
                     f"({row['majority_label']}) |")
    if acc.get("skipped"):
        lines += ["", "Takes too short for one window (not counted): "
                  + ", ".join(f"`{n}`" for n in acc["skipped"]) + "."]
    lines += ["", "card.json lists each held-out take's predicted labels under "
              "`accuracy.predictions`; `tests/test_classifier_preset.py` classifies "
              f"{', '.join('`' + f + '`' for f in card['regression']['files'])} again and checks "
              f"the labels and the probabilities (within {card['regression']['atol']:g})."]
    return "\n".join(lines) + "\n"


def _classified(model: Any, files: Sequence[str]) -> tuple[dict, list[str]]:
    """``{file name: classify(...)}`` of the takes long enough for a window, and the others."""
    from motionzoo.models.classifier import classify

    out, skipped = {}, []
    window = model.conventions.window
    for path in files:
        try:
            out[Path(path).name] = classify(model, path)
        except ValueError as err:   # shorter than a window: named in the card, not counted
            if f"needs at least {window} frames" not in str(err):
                raise
            skipped.append(Path(path).name)
    return out, skipped


def make_classifier_preset(model: Any, name: str, *, out_root: str | os.PathLike = PRESETS_DIR,
                           test_files: Sequence[str], train_files: Sequence[str],
                           regression_files: Sequence[str], command: str, data: str, split: str,
                           training: Mapping[str, Any] | None = None,
                           description: str | None = None,
                           licence: Mapping[str, str] = BANDAI_NAMCO_LICENCE,
                           regression_atol: float = 0.02) -> Path:
    """Write ``out_root/name`` (float16 weights, card.json, PRESET.md) from a trained classifier.

    The card's accuracy is measured here, with the float16 preset as ``motionzoo.classify``
    runs it: each held-out take is classified (the mean of its windows' probabilities) and
    its predicted label per field compared with the one its file name gives; the float32
    model's accuracy is recorded beside it. Each take's predictions are kept in the card, and
    the probabilities of the ``regression_files`` for the CI check.

    Args:
        model: a :class:`~motionzoo.models.classifier.MotionClassifier` carrying conventions.
        name: the preset's name (a directory name).
        out_root: where presets live (default: the package's ``motionzoo/presets``).
        test_files: the held-out BVH takes (never trained on), as paths.
        train_files: the takes it was trained on (names are recorded, for the overlap check of
            ``motionzoo evaluate``).
        regression_files: a few test takes, by file name, for the CI check.
        command, data, split: how it was trained, for the card.
        training: more figures of the training (epochs, kept epoch, ...), for the card.
        description: one line (default: the zoo entry's).
        licence: ``name``, ``url`` and ``attribution`` of the weights' licence.
        regression_atol: the CI check's tolerance on a probability.

    Returns:
        The preset directory.

    Example:
        >>> make_classifier_preset(motionzoo.load("runs/clf/classifier_gru.keras"), "classifier_gru",
        ...                        test_files=test, train_files=train, regression_files=[...],
        ...                        command="...", data="...", split="...")   # doctest: +SKIP
    """
    from collections import Counter

    from motionzoo.models.classifier import MotionClassifier

    if not isinstance(model, MotionClassifier):
        raise PresetError(f"make_classifier_preset: expected a MotionClassifier, found "
                          f"{type(model).__name__}")
    conv = model.conventions
    if conv is None or conv.skeleton is None:
        raise PresetError("make_classifier_preset: the classifier carries no conventions (train "
                          "it with fit_classifier or a run)")
    weights = model.get_weights()
    if any(np.abs(w).max(initial=0) >= 65504 for w in weights):
        raise PresetError(f"{name}: a weight exceeds float16's range")
    directory = Path(out_root) / name
    directory.mkdir(parents=True, exist_ok=True)
    _write_weights(directory / WEIGHTS, weights, "float16")
    labels = model.labels.get_config()
    config = dict(model.zoo_config or {})
    config["data"] = {**(config.get("data") or {}), "labels": labels}
    held_out = [Path(f).name for f in test_files]
    trained_on = sorted(Path(f).name for f in train_files)
    if set(held_out) & set(trained_on):
        raise PresetError(f"{name}: {len(set(held_out) & set(trained_on))} takes are both held out "
                          f"and trained on, e.g. {sorted(set(held_out) & set(trained_on))[0]}")
    card: dict[str, Any] = {
        "format": _CARD_FORMAT, "kind": "classifier", "name": name,
        "description": description or config.get("description", ""),
        "config": config, "input_dim": int(model.input_dim), "n_params": int(model.count_params()),
        "conventions": conv.get_config(), "labels": labels,
        "weights": {"file": WEIGHTS, "dtype": "float16", "sha256": sha256_file(directory / WEIGHTS),
                    "bytes": (directory / WEIGHTS).stat().st_size},
        "licence": dict(licence),
        "training": {"command": command, "data": data, "split": split,
                     **{k: _clean(v) for k, v in (training or {}).items()},
                     "held_out": held_out, "train_files": trained_on},
        "created": datetime.date.today().isoformat(),
    }
    _write_text(directory / CARD, json.dumps(card, indent=1))
    preset = load_preset(directory, quiet=True)

    got16, skipped = _classified(preset, test_files)
    got32, _ = _classified(model, test_files)
    truth = {n: model.labels.labels_for(n) for n in got16}
    train_labels = [model.labels.labels_for(n) for n in trained_on]
    fields: dict[str, Any] = {}
    for field, vocab in model.vocabularies.items():
        majority = Counter(row[field] for row in train_labels).most_common(1)[0][0]
        fields[field] = {
            "take_accuracy": round(float(np.mean([got16[n][field]["label"] == truth[n][field]
                                                  for n in got16])), 6),
            "float32_take_accuracy": round(float(np.mean([got32[n][field]["label"] == truth[n][field]
                                                          for n in got16])), 6),
            "chance_uniform": round(1.0 / len(vocab), 6),
            "chance_majority": round(float(np.mean([truth[n][field] == majority for n in got16])), 6),
            "majority_label": majority}
    step = max(1, conv.window // 2)
    card["accuracy"] = {
        "protocol": (f"motionzoo.classify on each of the {len(got16)} held-out takes at least one "
                     f"window long (of {len(held_out)} held out): {conv.window}-frame windows every "
                     f"{step} frames at {conv.fps:g} fps, probabilities averaged over the take's "
                     f"windows, the most probable label against the file name's (float16 weights)."),
        "test_takes": len(got16), "skipped": skipped, "fields": fields,
        "predictions": {n: {f: got16[n][f]["label"] for f in model.fields} for n in got16},
    }
    missing = [f for f in regression_files if f not in got16]
    if missing:
        raise PresetError(f"{name}: regression takes {missing} are not classified held-out takes")
    card["regression"] = {
        "files": list(regression_files), "atol": regression_atol,
        "probabilities": {n: {f: {k: round(v, 6) for k, v in got16[n][f]["probabilities"].items()}
                              for f in model.fields} for n in regression_files}}
    _write_text(directory / CARD, json.dumps(card, indent=1))
    _write_text(directory / CARD_MD, _classifier_markdown(card))
    return directory
