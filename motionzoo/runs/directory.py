"""The run directory: its files, reading and writing them, :class:`Run` and :func:`load_run`."""
from __future__ import annotations

import csv
import io
import json
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import keras
import numpy as np
import yaml

from motionzoo._io import atomic_open, atomic_path, dump_yaml, load_yaml, yaml_error_summary
from motionzoo.runs.checks import _whole, check_config
from motionzoo.runs.errors import RunError

RUN_CONFIG = "config.yaml"
BEST_MODEL = "model.keras"
LAST_MODEL = "last.keras"
NORMALIZER = "normalizer.json"
SKELETON = "skeleton.bvh"
HISTORY = "history.csv"
STATE = "state.json"
METRICS = "metrics.json"
SPLITS = "splits.json"
#: The data files left out for being shorter than a window plus its target, one a line.
SKIPPED = "skipped_files.txt"
LOCK = ".lock"
SYNTHETIC_DATA = "synthetic_data"
#: Files that make a directory a trained run (training into it needs resume or overwrite).
_TRAINED_FILES = (BEST_MODEL, LAST_MODEL, STATE, METRICS)
_RUN_FILES = (RUN_CONFIG, BEST_MODEL, LAST_MODEL, NORMALIZER, SKELETON, HISTORY, STATE, METRICS,
              SPLITS, SKIPPED)
#: An epoch's new best model until ``state.json`` names it (``{epoch}`` 1-based; see
#: :class:`_Checkpoint`).
PENDING_BEST = ".model.pending-{epoch}.keras"


@dataclass
class Run:
    """A trained run loaded from its directory.

    Attributes:
        directory: the run directory.
        config: the resolved config (``config.yaml``).
        model: the best model (``model.keras``; ``last.keras`` when that is unreadable).
        normalizer: the fitted ``Normalizer`` or None.
        skeleton: the data's ``Skeleton`` or None (array data without one).
        metrics: the final validation figures (``metrics.json``), may be empty.
        training: how the run was trained (data source, seed, cm_per_unit, ...).
        trained_epochs: the epochs the :func:`train_run` call that returned this Run trained
            (0: nothing was left to train; None: loaded by :func:`load_run`).
    """

    directory: Path
    config: dict
    model: keras.Model
    normalizer: Any = None
    skeleton: Any = None
    metrics: dict = field(default_factory=dict)
    training: dict = field(default_factory=dict)
    trained_epochs: int | None = None

    @property
    def name(self) -> str:
        return str(self.config.get("name", self.directory.name))

    @property
    def cm_per_unit(self) -> float | None:
        """Centimetres per unit of the run's data; None when the scale is unknown."""
        value = self.training.get("cm_per_unit")
        return None if value is None else float(value)

    @property
    def representation(self) -> Any:
        """The model's frame representation (a ``LocalRepresentation``) or None for global
        positions; ``generate(..., representation=run.representation)`` undoes it."""
        from motionzoo.data.representation import make_representation

        name = self.config.get("data", {}).get("representation", "global")
        if name == "global":
            return None
        if self.skeleton is None:
            raise RunError(f"{self.directory}: representation {name!r} needs {SKELETON}, which is missing")
        return make_representation(name, self.skeleton.names, self.skeleton.parents)

    @property
    def window(self) -> int:
        """Frames per input window (the config's ``data.window``)."""
        return int(self.config["data"].get("window", 200))


def _write_json(path: Path, data: Mapping) -> None:
    with atomic_open(path, "w") as handle:
        handle.write(json.dumps(data, indent=2, default=float))


def _save_model(model: keras.Model, path: Path) -> None:
    # Atomic: a crash or Ctrl-C mid-save must not destroy the previous checkpoint.
    with atomic_path(path, suffix=".keras") as tmp:
        model.save(tmp)


def check_writable(directory: Path) -> Path:
    """Create ``directory`` if needed and make sure files can be written there."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        probe = directory / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as error:
        raise RunError(f"cannot write to directory {directory}: {error.strerror or error}") from error
    return directory


def _read_run_config(directory: Path) -> tuple[dict, dict]:
    path = directory / RUN_CONFIG
    if not path.is_file():
        raise RunError(f"{path} is missing: {directory} is not a complete motionzoo run")
    try:
        saved = load_yaml(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as error:
        raise RunError(f"{path}: not a text file ({error.reason} at byte {error.start})") from None
    except yaml.YAMLError as error:
        raise RunError(f"{path}: not valid YAML: {yaml_error_summary(error)}") from None
    if not isinstance(saved, dict) or not isinstance(saved.get("config"), dict) \
            or not isinstance(saved.get("training"), dict):
        found = sorted(saved) if isinstance(saved, dict) else type(saved).__name__
        raise RunError(f"{path}: expected the mappings 'config' and 'training' that motionzoo "
                       f"train writes, found {found}")
    check_config(saved["config"], str(path))
    return saved["config"], saved["training"]


def _read_state(directory: Path) -> dict | None:
    path = directory / STATE
    if not path.is_file():
        return None
    try:
        text = path.read_text(encoding="utf-8")
        state = json.loads(text)
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise RunError(f"{path}: not valid JSON ({error}); delete the run or restore the "
                       f"file") from None
    done = state.get("epochs_done") if isinstance(state, dict) else None
    if _whole(done) is None or done < 0:
        raise RunError(f"{path}: expected {{\"epochs_done\": <whole number >= 0>, ...}}, found "
                       f"{text.strip()[:80]!r}")
    return state


def _pending_best(directory: Path, state: Mapping | None) -> Path | None:
    """The pending best model that ``state.json`` names and that is not yet renamed to
    model.keras (a crash fell between the two; see :class:`_Checkpoint`), or None."""
    name = state.get("best_pending") if isinstance(state, Mapping) else None
    if not isinstance(name, str) or Path(name).name != name:
        return None
    path = directory / name
    return path if path.is_file() else None


def _settle_pending_best(directory: Path, state: Mapping | None, recovered: int | None = None) -> None:
    """Finish the commit a crash interrupted: rename the pending best that ``state.json``
    names (or, ``recovered``, that of the 1-based epoch a resume adopts because ``last.keras``
    and ``history.csv`` hold it) to model.keras, and remove the other pending files (their
    epoch never reached ``state.json``)."""
    named = _pending_best(directory, state)
    if recovered is not None and (directory / PENDING_BEST.format(epoch=recovered)).is_file():
        named = directory / PENDING_BEST.format(epoch=recovered)
    if named is not None:
        os.replace(named, directory / BEST_MODEL)
    for stale in directory.glob(PENDING_BEST.format(epoch="*")):
        stale.unlink(missing_ok=True)


def _read_history(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    rows = []
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            for line, row in enumerate(csv.DictReader(handle), start=2):
                parsed = {}
                for key, value in row.items():
                    if key is None or value is None:
                        raise RunError(f"{path}: line {line}: expected one value per column of "
                                       f"the header, found a row of a different length")
                    try:
                        parsed[key] = float(value) if value != "" else math.nan
                    except ValueError:
                        raise RunError(f"{path}: line {line}: column {key!r}: expected a "
                                       f"number, found {value[:40]!r}") from None
                rows.append(parsed)
    except UnicodeDecodeError as error:
        raise RunError(f"{path}: not a text file ({error.reason} at byte {error.start})") from None
    except csv.Error as error:
        raise RunError(f"{path}: not a valid CSV file ({error})") from None
    return rows


def _truncate_history(path: Path, epochs_done: int) -> list[dict]:
    """Drop history rows of epochs that ``state.json`` does not count as finished."""
    rows = _read_history(path)
    keep = [r for r in rows if r.get("epoch", -1) < epochs_done]
    if len(keep) != len(rows):
        with open(path, newline="", encoding="utf-8") as handle:
            reader = csv.reader(handle)
            header = next(reader)
            raw = [r for r in reader if r and float(r[header.index("epoch")]) < epochs_done]
        buffer = io.StringIO()
        writer = csv.writer(buffer)
        writer.writerow(header)
        writer.writerows(raw)
        with atomic_open(path, "w", newline="") as handle:
            handle.write(buffer.getvalue())
    return keep


def _load_model(path: Path) -> keras.Model:
    import zipfile

    if path.is_file() and not zipfile.is_zipfile(path):
        # Keras says "File not found" for a file that is there but is no zip archive
        size = path.stat().st_size
        what = "empty" if size == 0 else "truncated or corrupt"
        raise RunError(f"{path}: cannot be read as a Keras model (the file is there, {size} bytes, "
                       f"but is not a .keras zip archive: {what})")
    try:
        return keras.saving.load_model(path)
    except Exception as error:  # noqa: BLE001 - Keras raises many kinds; name the file
        detail = " ".join(str(error).split())[:200] or type(error).__name__
        raise RunError(f"{path}: cannot be read as a Keras model ({type(error).__name__}: "
                       f"{detail})") from None


def _load_normalizer(path: Path):
    from motionzoo.data import Normalizer

    try:
        return Normalizer.load(path)
    except Exception as error:  # noqa: BLE001 - name the file whatever is wrong
        detail = " ".join(str(error).split())[:200] or type(error).__name__
        raise RunError(f"{path}: cannot be read as a motionzoo Normalizer ({detail})") from None


def _attach_conventions(net: Any, dataset: Any, config: Mapping) -> None:
    """Give a zoo model the conventions of the data it is trained on (saved with it)."""
    from motionzoo.conventions import Conventions

    if hasattr(type(net), "conventions"):
        net.conventions = Conventions.from_dataset(dataset, config)


def _run_conventions(directory: Path, config: Mapping, training: Mapping, normalizer: Any,
                     skeleton: Any, skeleton_fps: float | None) -> Any:
    """Conventions rebuilt from a run directory's files (for models saved without them)."""
    from motionzoo.conventions import Conventions

    data = config.get("data", {})
    name = data.get("representation", "global")
    if name != "global" and skeleton is None:
        raise RunError(f"{directory}: representation {name!r} needs {SKELETON}, which is missing")
    return Conventions(normalizer=normalizer, skeleton=skeleton,
                       fps=data.get("fps") or skeleton_fps, window=data.get("window", 200),
                       representation=name, cm_per_unit=training.get("cm_per_unit"))


def _rewrite_training(directory: Path, config: Mapping, training: Mapping) -> None:
    """Record the epochs and patience a resume trained with."""
    with atomic_open(directory / RUN_CONFIG, "w") as handle:
        handle.write(dump_yaml({"config": dict(config), "training": dict(training)}))


def _write_skeleton(path: Path, skeleton: Any, fps: float) -> None:
    from motionzoo.bvh import Motion, write_bvh

    rest = np.zeros((1, skeleton.n_channels))
    write_bvh(path, Motion(skeleton, rest, 1.0 / float(fps or 120.0)))


def load_run(directory: str | os.PathLike) -> Run:
    """Load a run directory written by :func:`train_run`.

    ``model.keras`` (the best) is loaded; when it is missing or unreadable ``last.keras`` is,
    with a warning saying so. The model carries its conventions (``run.model.conventions``:
    normaliser, skeleton, fps, window, representation, cm per unit); for a run saved before
    models carried them they are rebuilt from the run's files. An unreadable ``metrics.json`` is
    ignored with a warning.

    Raises:
        RunError: the directory, its config or both models are missing or corrupt (the
            message names the file).
    """
    from motionzoo.bvh import read_bvh

    directory = Path(directory)
    if not directory.is_dir():
        raise RunError(f"run directory {directory} does not exist")
    best, last = directory / BEST_MODEL, directory / LAST_MODEL
    try:
        # a crash between state.json and the rename left the kept epoch under its pending name
        best = _pending_best(directory, _read_state(directory)) or best
    except RunError:
        pass   # a corrupt state.json does not block loading the model
    if not best.is_file() and not last.is_file():
        raise RunError(f"{directory} is not a trained run: no {BEST_MODEL} or {LAST_MODEL} in it")
    config, training = _read_run_config(directory)
    normalizer = _load_normalizer(directory / NORMALIZER) if (directory / NORMALIZER).is_file() \
        else None
    skeleton_motion = read_bvh(directory / SKELETON) if (directory / SKELETON).is_file() else None
    skeleton = skeleton_motion.skeleton if skeleton_motion is not None else None
    metrics: dict = {}
    if (directory / METRICS).is_file():
        try:
            metrics = json.loads((directory / METRICS).read_text(encoding="utf-8"))
            if not isinstance(metrics, dict):
                raise ValueError(f"expected a mapping, found {type(metrics).__name__}")
        except (ValueError, UnicodeDecodeError) as error:
            warnings.warn(f"{directory / METRICS} is unreadable ({error}); ignoring it",
                          stacklevel=2)
            metrics = {}
    try:
        model = _load_model(best) if best.is_file() else None
    except RunError as error:
        if not last.is_file():
            raise
        warnings.warn(f"{error}; using {last} (the latest epoch, not necessarily the best)",
                      stacklevel=2)
        model = None
    if model is None:
        if not best.is_file():
            warnings.warn(f"{best} is missing; using {last} (the latest epoch, not necessarily "
                          f"the best)", stacklevel=2)
        model = _load_model(last)
    if hasattr(type(model), "conventions") and model.conventions is None:
        # a run trained before models carried their conventions: rebuild them from its files
        model.conventions = _run_conventions(
            directory, config, training, normalizer, skeleton,
            skeleton_motion.fps if skeleton_motion is not None else None)
    return Run(directory, config, model, normalizer, skeleton, metrics, training)
