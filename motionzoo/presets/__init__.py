"""Pretrained presets: trained zoo models that ship inside the package, and ``motionzoo.load``.

A preset is a directory ``motionzoo/presets/<name>/`` holding

    weights.npz   the model's weights (float16, in ``model.get_weights()`` order)
    card.json     the model card as data: zoo config, conventions (normaliser, skeleton, fps,
                  window, representation, cm per unit), the weights' sha256, how it was trained
                  (command, data, split), its licence, its quality table and the regression
                  figures a test checks
    PRESET.md     the same card for people

``load(name)`` checks the weights' sha256 before reading them, builds the zoo model from the
card's config, and gives it its conventions, so :func:`motionzoo.generate` needs nothing else.
A preset's licence is printed the first time it is loaded in a process.

A card whose ``kind`` is ``"classifier"`` holds a motion classifier
(:class:`motionzoo.models.classifier.MotionClassifier`, e.g. ``classifier_gru``) instead of a
generator: its card also holds the label vocabularies (``labels``) and, instead of a quality
table, the held-out accuracy per label field (``accuracy``); ``load`` gives the classifier, for
:func:`motionzoo.classify` and ``motionzoo evaluate --classifier``.

Example:
    >>> import motionzoo
    >>> motionzoo.list_presets()                                        # doctest: +SKIP
    ['lstm3_long_small']
    >>> model = motionzoo.load("lstm3_long_small")                      # doctest: +SKIP
    >>> motion = motionzoo.generate(model, "walk.bvh", 1000)            # doctest: +SKIP
"""
from __future__ import annotations

import difflib
import hashlib
import json
import math
import os
import sys
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from motionzoo.layout import to_features

__all__ = ["PresetError", "list_presets", "preset_card", "load_preset", "load", "classify", "preset_dir",
           "is_preset_dir", "preset_seed", "regression_figures", "PRESETS_DIR", "CARD", "WEIGHTS", "SEED"]

#: Where the shipped presets live (package data).
PRESETS_DIR = Path(__file__).resolve().parent
CARD = "card.json"
WEIGHTS = "weights.npz"
CARD_MD = "PRESET.md"
SEED = "seed.bvh"
_CARD_FORMAT = "motionzoo.preset/1"
_LICENCE_SHOWN: set[str] = set()


class PresetError(ValueError):
    """A preset is unknown, incomplete or corrupt; the message names the file and what is wrong."""


# ------------------------------------------------------------------ discovery
def list_presets() -> list[str]:
    """Names of the presets shipped with motionzoo, sorted.

    Example:
        >>> "lstm3_long_small" in list_presets()
        True
    """
    return sorted(p.name for p in PRESETS_DIR.iterdir() if (p / CARD).is_file())


def preset_dir(name: str) -> Path:
    """The directory of the shipped preset ``name``.

    Raises:
        PresetError: unknown name; the message lists the presets and suggests close names.
    """
    names = list_presets()
    if name in names:
        return PRESETS_DIR / name
    close = difflib.get_close_matches(str(name), names, n=3, cutoff=0.5)
    hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
    raise PresetError(f"unknown preset {name!r}{hint} Available presets: "
                      f"{', '.join(names) or 'none'} (motionzoo presets lists them)")


def _read_card(directory: Path) -> dict:
    path = directory / CARD
    if not path.is_file():
        raise PresetError(f"{path} is missing: {directory} is not a motionzoo preset")
    try:
        card = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise PresetError(f"{path}: not valid JSON ({error})") from None
    if not isinstance(card, dict) or card.get("format") != _CARD_FORMAT:
        found = card.get("format") if isinstance(card, dict) else type(card).__name__
        raise PresetError(f"{path}: expected a preset card of format {_CARD_FORMAT!r}, found "
                          f"{found!r}")
    for key in ("name", "config", "conventions", "input_dim", "weights", "licence"):
        if key not in card:
            raise PresetError(f"{path}: the card has no {key!r} field")
    _check_card_values(card, path)
    return card


def _check_card_values(card: Mapping, path: Path) -> None:
    """A copied or edited card gets the config checks a zoo YAML gets, and its conventions'
    numbers are checked, before anything is built (``fps: -5``, ``units: 999999``)."""
    from motionzoo.models.config_values import check_config_values
    from motionzoo.models.registry import ConfigError

    if not isinstance(card["config"], Mapping) or not isinstance(card["conventions"], Mapping):
        raise PresetError(f"{path}: fields 'config' and 'conventions' must be mappings")
    try:
        check_config_values(card["config"], f"{path}: config")
    except ConfigError as error:
        raise PresetError(str(error)) from None
    dim = card["input_dim"]
    if isinstance(dim, bool) or not isinstance(dim, int) or dim < 3 or dim % 3:
        raise PresetError(f"{path}: input_dim: expected a whole multiple of 3 (3 x joints), "
                          f"found {dim!r}")
    conventions = card["conventions"]
    for key in ("fps", "window", "cm_per_unit"):
        value = conventions.get(key)
        if value is None and key == "cm_per_unit":
            continue  # units unknown: figures are reported in the data's units
        number = value if isinstance(value, (int, float)) and not isinstance(value, bool) else math.nan
        whole = key != "window" or float(number).is_integer()
        if not (math.isfinite(number) and number > 0 and whole):
            want = "a whole number >= 1" if key == "window" else "a finite number > 0"
            raise PresetError(f"{path}: conventions.{key}: expected {want}, found {value!r}")


def _check_weight_count(card: Mapping, weights: Sequence[np.ndarray], path: Path) -> None:
    """Refuse an architecture far bigger than the shipped weights before building it: every
    recurrent layer holds at least units x units recurrent weights."""
    arch = card["config"].get("architecture", {})
    units = arch.get("units", 0)
    sizes = list(units) if isinstance(units, (list, tuple)) else [units] * int(arch.get("layers", 1))
    needed = sum(int(u) * int(u) for u in sizes)
    held = int(sum(w.size for w in weights))
    if needed > held:
        raise PresetError(f"{path}: the card's architecture (units {units!r}, {len(sizes)} layers) "
                          f"needs at least {needed:,} weights; {path.parent / WEIGHTS} holds "
                          f"{held:,}: the card does not describe these weights")


def preset_card(name_or_dir: str | os.PathLike) -> dict:
    """The model card (``card.json``) of a preset name or preset directory, as a dict."""
    directory = Path(name_or_dir)
    if not (directory / CARD).is_file():
        directory = preset_dir(str(name_or_dir))
    return _read_card(directory)


def sha256_file(path: str | os.PathLike) -> str:
    """Hex sha256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


# ------------------------------------------------------------------ loading
def _show_licence(card: Mapping) -> None:
    name = str(card["name"])
    if name in _LICENCE_SHOWN:
        return
    _LICENCE_SHOWN.add(name)
    lic = card["licence"]
    print(f"motionzoo: preset {name!r}: weights licensed {lic.get('name')} ({lic.get('url', '')})"
          f"; {lic.get('attribution', '')}".rstrip("; "), file=sys.stderr)


def load_preset(name_or_dir: str | os.PathLike, *, quiet: bool = False) -> Any:
    """Build a preset's model, with its weights (sha256-checked) and its conventions.

    Args:
        name_or_dir: a shipped preset's name (``list_presets()``) or a preset directory.
        quiet: do not print the licence (it is printed once per preset and process otherwise).

    Returns:
        A ``motionzoo.models.MotionModel`` carrying ``conventions`` (ready for ``generate``),
        compiled with its config's optimizer; ``model.preset_card`` holds the card and
        ``model.reference_clip`` the path of the clip it ships (None without one). A
        classifier preset (card ``kind: classifier``) gives a
        :class:`~motionzoo.models.classifier.MotionClassifier` with its labels and conventions.

    Raises:
        PresetError: unknown name, a missing / corrupt card or weights file, a sha256 that does
            not match the card (the message names the file, the expected and the found hash),
            or weights that do not fit the model.

    Example:
        >>> model = load_preset("lstm3_long_small")
        >>> model.conventions.fps, model.conventions.window
        (30.0, 60)
    """
    from motionzoo.models import build

    card, path = _checked_file(name_or_dir, "weights", WEIGHTS)
    try:
        with np.load(path, allow_pickle=False) as arrays:
            weights = [arrays[f"w{i:03d}"] for i in range(len(arrays.files))]
    except Exception as error:  # noqa: BLE001 - name the file whatever numpy raises
        raise PresetError(f"{path}: cannot be read as the preset's weights ({error})") from None
    _check_weight_count(card, weights, path.parent / CARD)
    if card.get("kind") == "classifier":
        if not isinstance(card.get("labels"), Mapping):
            raise PresetError(f"{path.parent / CARD}: a classifier card needs its 'labels' (the "
                              f"label fields and vocabularies); found {card.get('labels')!r}")
        model = build(card["config"], input_dim=int(card["input_dim"]), compile=True,
                      window=int(card["conventions"]["window"]), labels=card["labels"])
    elif card.get("conditioning"):   # the labels it was trained on, and their neutral poses
        from motionzoo.models.conditioning import LabelConditioning

        conditioning = LabelConditioning.from_config(card["conditioning"])
        model = build(card["config"], input_dim=int(card["input_dim"]), compile=True,
                      labels=conditioning.labels.get_config())
        model.conditioning = conditioning
    else:
        model = build(card["config"], input_dim=int(card["input_dim"]), compile=True)
    expected = [tuple(w.shape) for w in model.get_weights()]
    got = [tuple(w.shape) for w in weights]
    if expected != got:
        raise PresetError(f"{path}: expected {len(expected)} weight arrays of shapes "
                          f"{expected[:3]}..., found {len(got)} of shapes {got[:3]}...")
    model.set_weights([w.astype(np.float32) for w in weights])
    model.conventions = card["conventions"]
    object.__setattr__(model, "preset_card", card)
    try:   # the clip it ships: a take of its rig (motionzoo.data.retarget shapes seeds by it)
        clip = _checked_file(path.parent, "seed", SEED)[1]
    except PresetError:
        clip = None
    object.__setattr__(model, "reference_clip", clip)
    if not quiet:
        _show_licence(card)
    return model


def _checked_file(name_or_dir: str | os.PathLike, entry: str, default: str) -> tuple[dict, Path]:
    """(card, path) of the file the card's ``entry`` names, its sha256 checked against the card."""
    directory = Path(name_or_dir)
    if not (directory / CARD).is_file():
        directory = preset_dir(str(name_or_dir))
    card = _read_card(directory)
    info = card.get(entry)
    if not info:
        raise PresetError(f"{directory / CARD}: preset {card['name']!r} lists no {entry} file")
    path = directory / str(info.get("file", default))
    if not path.is_file():
        raise PresetError(f"{path} is missing: preset {card['name']!r} lists it as its {entry} file")
    found = sha256_file(path)
    if found != info.get("sha256"):
        raise PresetError(f"{path}: sha256 mismatch: the card {directory / CARD} expects "
                          f"{info.get('sha256')}, the file has {found} (it is corrupt or was "
                          f"replaced; reinstall motionzoo)")
    return card, path


def preset_seed(name_or_dir: str | os.PathLike) -> Path:
    """The short BVH clip shipped with a preset, so it can generate with no data at hand.

    The clip is the first window of a take held out from the preset's training (the card's
    ``seed`` entry names it); its sha256 is checked like the weights'.

    Example:
        >>> preset_seed("lstm3_long_small").name
        'seed.bvh'
    """
    return _checked_file(name_or_dir, "seed", SEED)[1]


def is_preset_dir(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a preset directory (it holds a ``card.json``), shipped or copied."""
    return Path(path).is_dir() and (Path(path) / CARD).is_file()


def _with_reference_clip(model: Any, run: Path) -> Any:
    """``model`` with ``reference_clip``: the run's first held-out take (a take of its rig, which
    :func:`motionzoo.data.retarget.retarget` shapes other rigs' seeds by), or None."""
    from motionzoo.runs import RunError, held_out_seed

    try:
        clip = held_out_seed(run)[0]
    except (RunError, OSError, ValueError):   # no take of its rig at hand
        clip = None
    object.__setattr__(model, "reference_clip", clip)
    return model


def load(path_or_preset: str | os.PathLike) -> Any:
    """A model that carries its conventions, from a ``.keras`` file, a run directory or a preset.

    Args:
        path_or_preset: a ``.keras`` file saved by motionzoo (``model.keras`` of a run, or
            ``model.save``), a run directory written by ``motionzoo train`` (its best model),
            a preset directory, or the name of a shipped preset (``list_presets()``).

    Returns:
        The ``keras.Model``; zoo models carry ``conventions`` (normaliser, skeleton, fps,
        window, representation, cm per unit), so ``motionzoo.generate(model, seed, n)`` needs
        nothing else. A preset's or a run's also has ``reference_clip``: a take of its rig
        (the clip it ships, the run's first held-out take; None where there is none).

    Raises:
        PresetError: neither an existing file or directory nor a known preset (the message lists
            the presets), or a corrupt preset.
        motionzoo.runs.RunError: a run directory or ``.keras`` file that cannot be read.

    Example:
        >>> model = motionzoo.load("lstm3_long_small")                  # a shipped preset  # doctest: +SKIP
        >>> model = motionzoo.load("runs/long")                         # a run directory   # doctest: +SKIP
        >>> model = motionzoo.load("runs/long/model.keras")             # a .keras file     # doctest: +SKIP
    """
    from motionzoo.runs.directory import BEST_MODEL, LAST_MODEL, _load_model, load_run

    path = Path(path_or_preset)
    if path.is_file():
        if path.suffix != ".keras":
            raise PresetError(f"{path}: expected a .keras model file, a run directory or a preset "
                              f"name, found a {path.suffix or 'extensionless'} file")
        return _load_model(path)
    if path.is_dir():
        if (path / CARD).is_file():
            return load_preset(path)
        if (path / BEST_MODEL).is_file() or (path / LAST_MODEL).is_file():
            return _with_reference_clip(load_run(path).model, path)
        if str(path_or_preset) in list_presets():   # a folder of that name that is no model
            return load_preset(str(path_or_preset))
        raise PresetError(f"{path}: expected a run directory ({BEST_MODEL} or {LAST_MODEL}) or a "
                          f"preset directory ({CARD}), found neither")
    if os.sep in str(path_or_preset) or str(path_or_preset).endswith(".keras"):
        raise PresetError(f"{path_or_preset}: no such file or directory (and not a preset name; "
                          f"available presets: {', '.join(list_presets()) or 'none'})")
    return load_preset(str(path_or_preset))


def classify(classifier: Any, motion: Any, **kwargs: Any) -> dict[str, dict[str, Any]]:
    """``motionzoo.classify``: what a take is, per label field, with a classifier or the name
    of one.

    :func:`motionzoo.models.classifier.classify` (see there for how the take is read and what
    comes back), where ``classifier`` may also be what :func:`load` reads: a classifier
    preset's name (``"classifier_gru"``) or directory, a ``classifier_gru`` run directory or
    its ``.keras`` file. A name is loaded on every call: ``motionzoo.load`` it once to classify
    many takes.

    Args:
        classifier: a MotionClassifier, or a preset name, preset or run directory, ``.keras`` file.
        motion: a Motion, a BVH path, or global joint positions (T, 3J) / (T, J, 3).
        **kwargs: ``step``, ``batch_size``.

    Raises:
        PresetError: an unknown preset name (listing the presets).
        TypeError: the model there is not a classifier.

    Example:
        >>> out = motionzoo.classify("classifier_gru", "dataset-1_run_old_001.bvh")  # doctest: +SKIP
        >>> out["content"]["label"]                                             # doctest: +SKIP
        'run'
    """
    from motionzoo.models.classifier import classify as classify_model

    if isinstance(classifier, (str, os.PathLike)):
        classifier = load(classifier)
    return classify_model(classifier, motion, **kwargs)


# ------------------------------------------------------------------ the regression check
def _take_seed(model: Any, path: Path, seed_frames: int, truth_frames: int):
    from motionzoo.bvh import read_bvh
    from motionzoo.data.framerate import resample

    conv = model.conventions
    motion = read_bvh(path)
    names = list(motion.skeleton.names)
    positions = motion.positions()[:, [names.index(n) for n in conv.skeleton.names]]
    frames = to_features(positions).astype(np.float32)
    frames = resample(frames, motion.fps, conv.fps)
    need = seed_frames + truth_frames
    if len(frames) < need:
        raise PresetError(f"regression take {path} has {len(frames)} frames at {conv.fps:g} fps; "
                          f"it needs {need} ({seed_frames} seed + {truth_frames} truth)")
    return frames[:seed_frames], frames[seed_frames:need]


def regression_figures(model: Any, bvh_dir: str | os.PathLike, spec: Mapping[str, Any]) -> dict:
    """The figures a preset's card records for its regression test, measured now.

    Generates ``spec["n_frames"]`` frames (stateful) from the first ``seed_frames`` frames of
    each named take and scores them with :func:`motionzoo.evaluate_models` against the next
    ``truth_frames`` real frames.

    Args:
        model: a model carrying conventions (``load_preset(...)``).
        bvh_dir: the directory holding ``spec["data"]`` (a sub-directory) with the takes.
        spec: the card's ``regression`` mapping: ``data``, ``files``, ``seed_frames``,
            ``truth_frames``, ``n_frames``, ``columns``.

    Returns:
        column -> value for the model's row (``IJV_bones``, ``MID_avg``, ...).
    """
    from motionzoo.evaluation import evaluate_models

    root = Path(bvh_dir) / str(spec.get("data", ""))
    seeds, truths = [], []
    for name in spec["files"]:
        s, t = _take_seed(model, root / name, int(spec["seed_frames"]), int(spec["truth_frames"]))
        seeds.append(s)
        truths.append(t)
    conv = model.conventions
    data = (np.stack(seeds), np.stack(truths), conv.parents, conv.joint_names)
    labels = None
    if getattr(model, "conditioning", None) is not None:   # each take asked for its own labels
        rows = [model.conditioning.labels.labels_for(name) for name in spec["files"]]
        labels = {f: [row[f] for row in rows] for f in model.conditioning.fields}
    report = evaluate_models({"preset": model}, data, n_frames=int(spec["n_frames"]),
                             n_seeds=len(seeds), mode="stateful", cm_per_unit=conv.cm_per_unit,
                             fps=conv.fps, truth_frames=int(spec["truth_frames"]), verbose=0,
                             labels=labels)
    row = report.table["preset"]
    return {c: float(row[c]) for c in spec["columns"]}


def describe(name: str) -> str:
    """One line about a preset: name, recipe, size, licence (``motionzoo presets``)."""
    directory = preset_dir(name)
    card = _read_card(directory)
    size = (directory / str(card["weights"].get("file", WEIGHTS))).stat().st_size
    return (f"{name}: {card.get('description', '')} "
            f"[{size / 1e6:.1f} MB {card['weights'].get('dtype', '')}, "
            f"{card['licence'].get('name')}]")


def quality_rows(card: Mapping, columns: Sequence[str] | None = None) -> list[tuple[str, dict]]:
    """(row name, figures) of a card's quality table."""
    table = (card.get("quality") or {}).get("table") or {}
    return [(name, {c: row.get(c) for c in (columns or row)}) for name, row in table.items()]
