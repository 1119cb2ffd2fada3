"""What a training does, settled before anything is written: a new run's settings, resume
planning and the differences a resume refuses, and the run's splits (``splits.json``)."""
from __future__ import annotations

import importlib.resources
import json
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

from motionzoo import distributed
from motionzoo._io import load_yaml, yaml_error_summary
from motionzoo.models.registry import apply_overrides, resolve_config
from motionzoo.runs.checks import _check_model_argument, check_config
from motionzoo.runs.directory import (
    _TRAINED_FILES,
    HISTORY,
    LAST_MODEL,
    NORMALIZER,
    RUN_CONFIG,
    SPLITS,
    STATE,
    SYNTHETIC_DATA,
    Run,
    _load_normalizer,
    _read_run_config,
    _read_state,
)
from motionzoo.runs.errors import RunError
from motionzoo.runs.fingerprint import _absolute, _data_source, _describe, _run_source, data_fingerprint
from motionzoo.runs.staging import _Place

_DEFAULT_EPOCHS = 100
_DEFAULT_PATIENCE = 5
#: MotionQuality's generation per epoch: recorded in the run (``training.quality_frames`` /
#: ``quality_seeds``), since it decides what a training scheme may monitor. A run trained before
#: they were recorded had these.
_QUALITY_DEFAULTS = {"quality_frames": 60, "quality_seeds": 8}
#: How a run's data were split; recorded in config.yaml so evaluation finds the same test windows.
SPLIT_FIELDS = ("seed", "val", "test", "by", "joints", "cm_per_unit", "joint_map", "min_shared",
                "labels")


def make_splits(config: Mapping, source: Any, *, seed: int = 0, val: Any = None, test: Any = None,
                cm_per_unit: float | None = None, by: str = "window", joints: Any = None,
                normalizer: Any = None, verbose: Any = "auto", joint_map: Any = None,
                min_shared: float | None = None, labels: Any = None):
    """Train / validation / test MotionSequences for ``config``'s data settings.

    Args:
        config: a resolved zoo config (its ``data`` field gives window, step, batch_size, targets).
        source: BVH paths, a directory, or position arrays.
        seed: file order and shuffling.
        val, test: held-out windows or fractions; default 500/500 for big data, else 10 % each
            (by file: one file each where 10 % would leave training less than half; see
            :func:`motionzoo.data.splits.default_parts`).
        cm_per_unit: centimetres per position unit, for the metrics (None: unknown).
        by: ``"window"`` or ``"file"``.
        joints: None, ``"shared"`` (the joints all files share by name) or a list of names.
        joint_map: rename the joints first (see :mod:`motionzoo.data.joint_map`).
        min_shared: the least share of joints ``joints="shared"`` keeps (default 0.5).
        normalizer: a fitted Normalizer to use instead of fitting one (a resumed run's).
        verbose: progress while reading the files (see :class:`motionzoo.data.MotionSequence`).
        labels: label fields per take for every part (see :mod:`motionzoo.data.labels`; a run
            passes its recorded labels config); default the config's ``data.labels``, if any.
    """
    from motionzoo.data import MotionSequence, split
    from motionzoo.data.splits import default_parts

    data = dict(config.get("data", {}))
    kwargs = {k: data[k] for k in ("window", "step", "batch_size", "targets", "root", "representation",
                                   "fps", "augment", "up_axis") if k in data}
    if normalizer is not None:
        kwargs["normalizer"] = normalizer
    labels = data.get("labels") if labels is None else labels
    if labels is not None:
        kwargs["labels"] = labels
    if val is None or test is None:
        with warnings.catch_warnings():   # the split below reads the same files and says it once
            warnings.simplefilter("ignore")
            probe = MotionSequence(source, window=kwargs.get("window", 200), step=kwargs.get("step", 100),
                                   normalize=False, shuffle=False, joints=joints, fps=kwargs.get("fps"),
                                   joint_map=joint_map, min_shared=0.5 if min_shared is None else min_shared,
                                   verbose=verbose)
        try:
            default_val, default_test = default_parts(probe._store.lengths, probe.window,
                                                      probe.step, by=by, seed=seed)
        except ValueError as error:
            raise RunError(str(error)) from None
        val = default_val if val is None else val
        test = default_test if test is None else test
    return split(source, val=val, test=test, by=by, seed=seed, cm_per_unit=cm_per_unit,
                 joints=joints, verbose=verbose, joint_map=joint_map,
                 min_shared=0.5 if min_shared is None else min_shared, **kwargs)


def model_kind(config: Mapping) -> str:
    """``"classifier"`` for an entry whose builder makes a motion classifier (it is trained on
    labelled windows, with cross-entropy; no next-frame callbacks), else ``"next_frame"``."""
    from motionzoo.models.classifier import CLASSIFIER_BUILDERS

    return "classifier" if config.get("builder") in CLASSIFIER_BUILDERS else "next_frame"


def describe_labels(record: Mapping | None) -> str:
    """A labels config as messages name it: its source and the sizes of its vocabularies.

    Example:
        >>> describe_labels({"preset": "bandai", "pattern": "x", "table": None,
        ...                  "vocabularies": {"content": ["bow", "walk"]}})
        "preset 'bandai' (content: 2 labels)"
    """
    if not record:
        return "none"
    if record.get("preset"):
        what = f"preset {record['preset']!r}"
    elif record.get("pattern") is not None:
        what = f"pattern {record['pattern']!r}"
    else:
        table = record.get("table")
        what = f"table {table}" if isinstance(table, str) else "an inline table"
    vocab = record.get("vocabularies") or {}
    sizes = ", ".join(f"{f}: {len(v)} labels" for f, v in vocab.items())
    return what + (f" ({sizes})" if sizes else "")


def _labels_record(labels: Any, source: Any) -> dict | None:
    """What a run records of its labels: the config of ``labels`` (a preset's name, a CSV/JSON
    path, a config mapping or a TakeLabels) with the vocabularies of all the run's files, checked
    on every file now, so a file the pattern or table does not label is refused before anything
    is written (the message names the file and the pattern or table)."""
    import copy

    from motionzoo.data.labels import LabelError, TakeLabels, resolve_labels
    from motionzoo.data.sources import resolve_paths

    if labels is None:
        return None
    try:
        resolved = resolve_labels(copy.deepcopy(labels) if isinstance(labels, TakeLabels) else labels)
        files = [str(p) for p in resolve_paths(source) or []]
        if not resolved.fitted:   # as MotionSequence fits them: a pattern on the files, a table on its rows
            resolved.fit(None if resolved.kind == "table" else files)
        resolved.file_ids(files)   # every file labelled, every label in the vocabularies
    except LabelError as error:
        raise RunError(f"labels: {error}") from None
    return resolved.get_config()


def run_splits(run: "Run"):
    """The (train, val, test) MotionSequences a run was trained and is evaluated on.

    Raises:
        RunError: the run's data no longer exist or changed since training (fingerprint).
    """
    source = _run_source(run.directory, run.training)
    return make_splits(run.config, source, normalizer=run.normalizer,
                       **{k: run.training[k] for k in SPLIT_FIELDS if k in run.training})


def read_splits(directory: str | os.PathLike) -> dict:
    """A run's split record: ``splits.json``, or, for a run trained before splits were
    recorded, the same record derived from its data (which must still match its fingerprint).

    The record names, per part (``train``, ``val``, ``test``), its windows, batches and files,
    each with its content digest and the ``[start, stop)`` frame ranges the part's windows and
    their targets cover (:func:`motionzoo.data.splits.split_record`).

    Raises:
        RunError: ``splits.json`` is corrupt, or it is missing and the data cannot be read.

    Example:
        >>> [f["file"] for f in read_splits("runs/lstm3")["test"]["files"]]   # doctest: +SKIP
        ['/data/mocap/walk_07.bvh']
    """
    directory = Path(directory)
    path = directory / SPLITS
    if path.is_file():
        try:
            record = json.loads(path.read_text(encoding="utf-8"))
            if not isinstance(record, dict) or not isinstance(record.get("train"), dict):
                raise ValueError("expected a mapping with 'train', 'val' and 'test' parts")
        except (ValueError, UnicodeDecodeError) as error:
            raise RunError(f"{path}: not a motionzoo split record ({error})") from None
        return record
    config, training = _read_run_config(directory)
    digests: dict = {}
    source = _run_source(directory, training, digests)
    train, val, test = make_splits(config, source, verbose=0,
                                   **{k: training[k] for k in SPLIT_FIELDS if k in training})
    plan = _Plan(config, dict(training), source, 0, 0, digests=digests)
    return {**_split_file(plan, {"train": train, "val": val, "test": test}),
            "derived": f"{SPLITS} was not written by this run's training; derived from its data"}


def held_out_seed(directory: str | os.PathLike) -> tuple[Path, int]:
    """A clip the run never trained on, to continue when no seed is given: the first file of
    its test part (else of its validation part) that is still on disk, unchanged, and the first
    frame of that part's range in it.

    Args:
        directory: a run directory (with ``splits.json``, or data it can be derived from).

    Returns:
        ``(path, start)``: the BVH file and the frame the seed window starts at.

    Raises:
        RunError: the run holds out no file, or none of them is still there as trained.

    Example:
        >>> held_out_seed("runs/lstm3")   # doctest: +SKIP
        (PosixPath('/data/mocap/walk_07.bvh'), 355)
    """
    from motionzoo.data.cache import file_digest

    directory = Path(directory)
    record = read_splits(directory)
    tried = []
    for part in ("test", "val"):
        for entry in (record.get(part) or {}).get("files", []):
            path = Path(entry["file"])
            if not path.is_file():   # a synthetic run's data moved with its directory
                path = directory / SYNTHETIC_DATA / path.name
            ranges = entry.get("frames") or [[0, None]]
            if not path.is_file():
                tried.append(f"{entry['file']} (no longer there)")
            elif entry.get("digest") and file_digest(path.read_bytes()) != entry["digest"]:
                tried.append(f"{path} (changed since training)")
            else:
                return path, int(ranges[0][0])
    found = "; tried " + ", ".join(tried[:3]) if tried else ": its test and validation parts name no file"
    raise RunError(f"{directory}: no held-out clip to continue{found}")


def _short_list(names: Sequence[str], most: int = 3) -> str:
    shown = ", ".join(names[:most])
    return shown + (f" and {len(names) - most} more" if len(names) > most else "")


def overlap_lines(held_out: Mapping, held_label: str,
                  trainers: Sequence[tuple[str, Mapping]]) -> list[str]:
    """One line per model that trained on frames of the held-out data it is scored on.

    Args:
        held_out: a part of a split record (``read_splits(run)["test"]``, or the evaluation
            files' record).
        held_label: what the held-out data are, e.g. ``"the test split of runs/a"``.
        trainers: ``(label, training part)`` per model (a run's ``read_splits(...)["train"]``;
            a preset's training takes with ``"match": "name"``).

    Example:
        >>> overlap_lines(read_splits("runs/a")["test"], "the test split of runs/a",
        ...               [("runs/b", read_splits("runs/b")["train"])])        # doctest: +SKIP
        ['runs/b trained on 2 of the 3 files of the test split of runs/a (walk.bvh, run.bvh)']
    """
    from motionzoo.data.splits import split_overlap

    lines = []
    n_files = len(held_out.get("files", []))
    for label, part in trainers:
        found = split_overlap(part, held_out)
        if found:
            names = [f"{Path(f['file']).name} frames "
                     + ",".join(f"{a}:{b}" for a, b in f["frames"][:2])
                     + ("..." if len(f["frames"]) > 2 else "") for f in found]
            lines.append(f"{label} trained on {len(found)} of the {n_files} file"
                         f"{'s' if n_files != 1 else ''} of {held_label} ({_short_list(names)})")
    return lines


def describe_run(directory: str | os.PathLike) -> str:
    """What ``motionzoo info RUN`` prints: the run's model, data, epochs (the one kept in
    model.keras and the last), and its train / validation / test files with their frames.

    Example:
        >>> print(describe_run("runs/lstm3"))          # doctest: +SKIP
        run runs/lstm3: lstm3_small, trained on 4 files (...)
    """
    directory = Path(directory)
    config, training = _read_run_config(directory)
    state = _read_state(directory)
    fp = training.get("fingerprint") or {}
    data = "synthetic data" if training.get("synthetic") else ", ".join(map(str, training.get("data") or []))
    lines = [f"run {directory}: {config.get('name')}, trained on {data}"
             + (f" ({_describe(fp)})" if fp else "")]
    if state is not None:
        kept = state.get("kept_epoch")
        if kept is None and state.get("best_epoch") is not None:
            kept = int(state["best_epoch"]) + 1
        lines.append(f"epochs: {state['epochs_done']} finished"
                     + ("" if state.get("completed") else " (not completed)")
                     + (f"; model.keras holds epoch {kept} (lowest {state.get('monitor')}), "
                        f"last.keras epoch {state['epochs_done']}" if kept is not None else ""))
    try:
        record = read_splits(directory)
    except RunError as error:
        lines.append(f"splits: unknown ({error})")
        return "\n".join(lines)
    lines.append(f"split: by {record.get('by')}, seed {record.get('seed')}, window "
                 f"{record.get('window')}, step {record.get('step')}; frames as start:stop "
                 f"(stop exclusive)" + (f" [{record['derived']}]" if record.get("derived") else ""))
    if training.get("labels"):
        lines.append(f"labels: {describe_labels(training['labels'])}")
    files = [f["file"] for part in ("train", "val", "test") for f in record.get(part, {}).get("files", [])]
    root = os.path.commonpath([str(Path(f).parent) for f in files]) if files else ""
    if root:
        lines.append(f"files under {root}")
    for part, title in (("train", "train"), ("val", "val"), ("test", "test")):
        entry = record.get(part) or {}
        entries = entry.get("files", [])
        lines.append(f"{title}: {entry.get('windows', 0)} windows, {entry.get('batches', 0)} "
                     f"batches, {len(entries)} file{'s' if len(entries) != 1 else ''}")
        for f in entries:
            name = os.path.relpath(f["file"], root) if root else f["file"]
            ranges = ", ".join(f"{a}:{b}" for a, b in f.get("frames", []))
            lines.append(f"  {name}  frames {ranges}")
    return "\n".join(lines)


def _progress(state: Mapping | None, history: list[dict], epochs_done: int, monitor: str) -> dict:
    """Best value, best epoch and wait count: from state.json, else from the history."""
    if state and state.get("best") is not None and state.get("monitor", monitor) == monitor:
        return {"best": float(state["best"]), "best_epoch": int(state["best_epoch"]),
                "wait": int(state.get("wait", epochs_done - 1 - int(state["best_epoch"])))}
    values = [(row.get(monitor, math.nan), int(row.get("epoch", i))) for i, row in enumerate(history)]
    finite = [(v, e) for v, e in values if math.isfinite(v)]
    if not finite:
        return {"best": None, "best_epoch": None, "wait": 0}
    best, best_epoch = min(finite, key=lambda ve: (ve[0], ve[1]))
    return {"best": best, "best_epoch": best_epoch, "wait": epochs_done - 1 - best_epoch}


def _override_value(config: Mapping, key: str) -> Any:
    if key == "learning_rate":
        opt = config.get("optimizer")
        return opt.get("config", {}).get("learning_rate") if isinstance(opt, Mapping) else None
    if key in ("optimizer", "loss"):
        return config.get(key)
    # an override addresses the section that holds its field (registry.apply_overrides)
    for section in ("architecture", "training", "generation"):
        if key in (config.get(section) or {}):
            return config[section][key]
    return config.get("data", {}).get(key)


def _resume_differences(directory: Path, config: Mapping, training: Mapping, *, model: Any,
                        overrides: Mapping, data: Any, synthetic: bool,
                        settings: Mapping[str, Any]) -> list[str]:
    diffs = []
    if model is not None:
        if isinstance(model, (str, os.PathLike)) and str(model).endswith((".yaml", ".yml")) \
                and Path(model).is_file():
            try:  # before the registry's plain safe_load, which would expand an alias bomb
                load_yaml(Path(model).read_text(encoding="utf-8"))
            except yaml.YAMLError as error:
                raise RunError(f"{model}: not a valid config: {yaml_error_summary(error)}") from None
        name = model if isinstance(model, str) and not model.endswith((".yaml", ".yml")) \
            else resolve_config(model)["name"]
        if name != config.get("name"):
            diffs.append(f"model: the run trained {config.get('name')!r}, the command asks for {name!r}")
    if overrides:
        changed = apply_overrides(dict(config), dict(overrides))
        for key in overrides:
            old, new = _override_value(config, key), _override_value(changed, key)
            if old != new:
                diffs.append(f"{key}: the run has {old!r}, the command asks for {new!r}")
    if synthetic and not training.get("synthetic"):
        diffs.append("data: the run was trained on --data, the command asks for --synthetic")
    if data is not None:
        items = [data] if isinstance(data, (str, os.PathLike)) else list(data)
        missing = [str(i) for i in items if not Path(i).exists()]
        if missing:
            diffs.append(f"data: {missing[0]} does not exist")
        else:
            items = [_absolute(i) for i in items]
            asked = data_fingerprint(items if len(items) > 1 else items[0])
            recorded = training.get("fingerprint")
            if recorded is None:
                recorded_items = training.get("data")
                if recorded_items != items:
                    diffs.append(f"data: the run was trained on {recorded_items}, the command "
                                 f"asks for {items}")
            elif asked != recorded:
                diffs.append(f"data: the run was trained on {_describe(recorded)}, the command's "
                             f"--data has {_describe(asked)}")
    for key, value in settings.items():
        if value is not None and value != training.get(key):
            had = training.get(key)
            diffs.append(f"{key}: the run has {'none' if had is None else repr(had)}, the command "
                         f"asks for {value!r}")
    return diffs


@dataclass
class _Plan:
    """What a training does, settled before the data are read: step 1 of :func:`train_run`.

    Attributes:
        config: the resolved zoo config (overrides applied).
        training: how the run is trained (what ``config.yaml`` records under ``training``).
        source: the data (absolute paths).
        epochs, patience: the most epochs in all, EarlyStopping's patience.
        normalizer: a resumed run's fitted Normalizer (None: fit one on the training split).
        epochs_done: epochs already finished (resume).
        state: the resumed run's ``state.json`` (None for a new run).
        place: where the run's files are written (a staging folder while ``overwrite``
            replaces a run; see :class:`_Place`).
    """

    config: dict
    training: dict
    source: Any
    epochs: int
    patience: int
    normalizer: Any = None
    epochs_done: int = 0
    state: dict | None = None
    place: _Place | None = None
    digests: dict = field(default_factory=dict)   # content hash per data file (splits.json)
    splits: dict | None = None                      # the split record (splits.json)


def _plan_new(model: Any, directory: Path, *, data, synthetic, epochs, patience, overwrite,
              overrides, seed, cm_per_unit, val, test, by, joints, joint_map=None,
              min_shared=None, quality_frames=None, quality_seeds=None, labels=None) -> _Plan:
    """Resolve the config and settings of a new run.

    Everything is checked before anything is written: with ``overwrite`` the new run is staged
    beside the old one (:class:`_Place`), which stays intact until the first epoch finishes.
    """
    found = [n for n in _TRAINED_FILES if (directory / n).exists()]
    if found and not overwrite:
        raise RunError(f"{directory} already holds a trained run ({', '.join(found)}); "
                       f"pass --resume to continue it or --overwrite to replace it")
    if model is None:
        raise RunError("train_run: pass the model (a zoo name, YAML path or config)")
    _check_model_argument(model)
    base = resolve_config(model)
    check_config(base, str(model) if not isinstance(model, Mapping) else "config dict")
    config = apply_overrides(base, overrides)
    check_config(config, f"config {config['name']!r}", overrides)
    epochs = int(epochs if epochs is not None else _DEFAULT_EPOCHS)
    patience = int(patience if patience is not None else _DEFAULT_PATIENCE)
    seed = int(seed if seed is not None else 0)
    if by not in (None, "window", "file"):
        raise RunError(f"by (--split-by) must be 'window' or 'file', found {by!r}")
    digests: dict = {}
    labels = (config.get("data") or {}).get("labels") if labels is None else labels
    if labels is None and model_kind(config) == "classifier":
        raise RunError(f"{config['name']} is a classifier: it trains on labelled takes; pass "
                       f"--labels (labels=: a preset such as 'bandai', a CSV/JSON table) or give "
                       f"its data section a labels: field")
    if not synthetic:   # checks the data and labels (and writes nothing) before the run is staged
        source, data_info = _data_source(data, False, _Place(directory), seed, digests)
        labels = _labels_record(labels, source)
    place = _Place.for_new_run(directory, overwrite)
    if synthetic:
        try:
            source, data_info = _data_source(data, True, place, seed, digests)
            labels = _labels_record(labels, source)
        except BaseException:
            place.discard()
            raise
    training = {"source": source, "seed": seed, "val": val, "test": test, "labels": labels,
                "by": by or "window", "joints": joints, "joint_map": joint_map,
                "min_shared": min_shared,
                # unknown unless given; the synthetic data are in cm
                "cm_per_unit": 1.0 if cm_per_unit is None and synthetic else cm_per_unit,
                "epochs": epochs, "patience": patience, "overrides": overrides,
                "quality_frames": _QUALITY_DEFAULTS["quality_frames"] if quality_frames is None
                else quality_frames,
                "quality_seeds": _QUALITY_DEFAULTS["quality_seeds"] if quality_seeds is None
                else quality_seeds, **data_info}
    return _Plan(config, training, source, epochs, patience, place=place, digests=digests)


def _plan_resume(model: Any, directory: Path, *, data, synthetic, epochs, patience, overrides,
                 seed, cm_per_unit, val, test, by, joints, joint_map=None,
                 min_shared=None, quality_frames=None, quality_seeds=None, labels=None) -> _Plan:
    """Read a run's settings back and refuse a resume that asks for different ones."""
    if not (directory / RUN_CONFIG).is_file():
        raise RunError(f"cannot resume {directory}: it holds no run ({RUN_CONFIG} is "
                       f"missing); train without --resume first")
    config, training = _read_run_config(directory)
    training = {**_QUALITY_DEFAULTS, **training}   # a run from before they were recorded
    diffs = _resume_differences(
        directory, config, training, model=model, overrides=overrides, data=data,
        synthetic=synthetic,
        settings={"seed": seed, "cm_per_unit": cm_per_unit, "val": val, "test": test,
                  "by": by, "joints": joints, "joint_map": joint_map, "min_shared": min_shared,
                  "quality_frames": quality_frames, "quality_seeds": quality_seeds})
    if labels is not None:
        diffs += _labels_difference(directory, training, labels)
    if diffs:
        raise RunError(f"cannot resume {directory} with different settings: "
                       + "; ".join(diffs) + ". Resume with the run's own settings "
                       "(leave them out), or train a new run (another --out, or "
                       "--overwrite)")
    if not (directory / LAST_MODEL).is_file():
        raise RunError(f"cannot resume {directory}: no epoch finished, so there is no "
                       f"{LAST_MODEL}; train again without --resume")
    state = _read_state(directory)
    if state is None:
        raise RunError(f"cannot resume {directory}: {directory / STATE} is missing, so the "
                       f"number of finished epochs is unknown")
    if not (directory / HISTORY).is_file():
        raise RunError(f"cannot resume {directory}: {directory / HISTORY} is missing, so the "
                       f"figures of the finished epochs (EarlyStopping's best, metrics.json) are "
                       f"unknown; restore the file, or train a new run (--overwrite)")
    training = dict(training)
    epochs = int(epochs if epochs is not None else training.get("epochs", _DEFAULT_EPOCHS))
    patience = int(patience if patience is not None
                   else training.get("patience", _DEFAULT_PATIENCE))
    training["epochs"], training["patience"] = epochs, patience
    digests: dict = {}
    source = _run_source(directory, training, digests)
    if not (directory / NORMALIZER).is_file():
        raise RunError(f"cannot resume {directory}: {directory / NORMALIZER} is missing "
                       f"(refitting it would change the units the model was trained in)")
    normalizer = _load_normalizer(directory / NORMALIZER)
    return _Plan(config, training, source, epochs, patience, normalizer,
                 int(state["epochs_done"]), state, _Place(directory), digests)


def _labels_difference(directory: Path, training: Mapping, labels: Any) -> list[str]:
    """The resume's ``labels`` against the run's recorded ones (source and vocabularies)."""
    recorded = training.get("labels")
    try:
        asked = _labels_record(labels, _run_source(directory, training))
    except RunError as error:
        return [f"labels: the run has {describe_labels(recorded)}, the command asks for labels "
                f"that do not fit its data ({error})"]
    same = recorded is not None and all(asked.get(k) == recorded.get(k)
                                        for k in ("preset", "pattern", "table", "vocabularies"))
    if same:
        return []
    return [f"labels: the run has {describe_labels(recorded)}, the command asks for "
            f"{describe_labels(asked)}"]


def _plan_splits(plan: _Plan, verbose: Any = "auto"):
    """Step 2: the train / validation / test MotionSequences and their window counts."""
    train_ds, val_ds, test_ds = make_splits(
        plan.config, plan.source, normalizer=plan.normalizer, verbose=verbose,
        **{k: plan.training[k] for k in SPLIT_FIELDS if k in plan.training})
    if train_ds.n_windows == 0:
        raise RunError(f"no training windows: the data have fewer than window+1 = "
                       f"{train_ds.window + 1} frames per file")
    processes = distributed.world().size
    if train_ds.batch_size % processes:
        b = train_ds.batch_size
        raise RunError(f"data.batch_size {b} is not divisible by the {processes} processes of the "
                       f"run: each process reads batch_size / {processes} windows of every batch; "
                       f"pass batch_size={processes * max(1, round(b / processes))} (or another "
                       f"multiple of {processes})")
    windows = {"train": train_ds.n_windows, "val": val_ds.n_windows if val_ds else 0,
               "test": test_ds.n_windows if test_ds else 0}
    if distributed.world().rank == 0:   # rank 0 records and reports the split
        parts = {"train": train_ds, "val": val_ds, "test": test_ds}
        plan.splits = _split_file(plan, parts)
        for line in _small_data_warnings(plan, parts):
            warnings.warn(line, stacklevel=5)
    return train_ds, val_ds, test_ds, windows


def _split_file(plan: _Plan, parts: Mapping[str, Any]) -> dict:
    """``splits.json``: how the run's data were split, file by file (see
    :func:`motionzoo.data.splits.split_record`), with the files named as ``config.yaml``
    records them (the run directory's synthetic data, also while the run is staged)."""
    from motionzoo.data.splits import split_record

    read, recorded = plan.source, plan.training.get("source")
    labels = {}
    if isinstance(read, list) and isinstance(recorded, list) and len(read) == len(recorded):
        labels = {str(Path(a)): str(b) for a, b in zip(read, recorded)}
    first = next((s for s in parts.values() if s is not None), None)
    return {"format": "motionzoo.splits/1", "by": plan.training.get("by") or "window",
            "seed": plan.training.get("seed"), "window": getattr(first, "window", None),
            "step": getattr(first, "step", None),
            "frames": "[start, stop) frame ranges per file that the part's windows and their "
                      "targets cover",
            # the label fields per take and their vocabularies (None: no labels)
            "labels": plan.training.get("labels"),
            **split_record(parts, labels=labels, digests=plan.digests)}


def _small_data_warnings(plan: _Plan, parts: Mapping[str, Any]) -> list[str]:
    """A corpus too small for the recipe (its training split has fewer than
    ``MIN_BATCHES`` batches), then the held-out parts that are small or from one file."""
    from motionzoo.data.splits import MIN_BATCHES, split_warnings

    train = parts["train"]
    lines = []
    if len(train) < MIN_BATCHES:
        name, bs = plan.config.get("name"), train.batch_size
        total = sum(s.n_windows for s in parts.values() if s is not None)
        n_files = len(train.files)
        lines.append(
            f"the data are too small to train {name} on: {n_files} file{'s' if n_files != 1 else ''} "
            f"make {total} windows of {train.window} frames (step {train.step}), {train.n_windows} "
            f"for training: {len(train)} batch{'es' if len(train) != 1 else ''} of {bs} per epoch; "
            f"the recipe needs at least {MIN_BATCHES} batches ({MIN_BATCHES * bs} training windows)"
            f"{_recipe_reference(name)}. Add takes, or pass step= (smaller: more windows) or "
            f"batch_size= (smaller batches)")
    lines += [line for line in split_warnings(parts) if not line.startswith("the training split has")]
    return lines


def _recipe_reference(name: Any) -> str:
    """What the entry's shipped preset was trained on, when there is one."""
    try:
        # the card read as package data: importing motionzoo.presets here would be a cycle
        # (presets loads runs)
        card = importlib.resources.files("motionzoo") / "presets" / str(name) / "card.json"
        if not card.is_file():
            return ""
        training = json.loads(card.read_text(encoding="utf-8")).get("training", {})
        windows, files = (training.get("windows") or {}).get("train"), \
            (training.get("fingerprint") or {}).get("files")
    except Exception:  # noqa: BLE001 - a reference only; never stop a training for it
        return ""
    if not windows:
        return ""
    return f"; its preset was trained on {windows:,} windows" + (f" from {files} takes" if files else "")


def _nothing_to_train(plan: _Plan, progress: Mapping, monitor: str) -> str | None:
    """Why a resumed run has nothing left to train, or None."""
    done, epochs = plan.epochs_done, plan.epochs
    if done >= epochs:
        return (f"it already finished {done} of {epochs} epochs (pass a larger epochs to train "
                f"longer)")
    if plan.state.get("stopped_early") and progress["wait"] >= plan.patience:
        return (f"it stopped early: {monitor} has not improved for {progress['wait']} epochs "
                f"(pass a larger patience to train on)")
    return None
