"""Table-1 evaluation (Khan et al. 2017) plus drift and freezing figures, for several models and ground truth.

:func:`evaluate_models` draws the same seed windows for every model, generates
``n_frames`` frames from each with :func:`motionzoo.synthesis.generate`, and scores
them next to the ground truth, i.e. the real continuation of the same seeds
(``truth_frames`` frames of it, default ``n_frames``).

IJV counts rigid links only. Which links are bones is decided once, from the real frames
(seeds and their true continuations, :func:`motionzoo.metrics.rigid_links`), recorded in
``settings["rigid_links"]`` / ``settings["non_rigid_links"]`` and used for every row: on
Bandai-Namco files the link Hips -> joint_Root carries the world translation and is left
out; on CMU-like files every link is kept.

Table columns (one row per model, then ``"ground truth"``):

- ``IJV_avg`` (cm): Table 1's figure, the paper's Eq. 2 over the rigid links divided by
  K = J, the total number of joints (``normalize="paper"``), reference the seed's first
  frame, averaged over samples and generated frames;
- ``IJV_bones`` (cm): the same errors as a mean per counted bone (``normalize="bones"``);
- ``foot_skate`` (cm per contact frame), ``contact_share``, ``penetration`` (cm) and
  ``below_ground`` (share of frames), where the rig's foot joints are found by name or given
  (``feet=``; :mod:`motionzoo.feet`): contacts, the ground and the thresholds come from each
  seed (real frames) and apply to that sample's generated frames and to its true continuation.
  Foot skate is the horizontal travel of foot joints in contact, summed over every sample and
  divided by the contact steps; ``contact_share`` is the share of (frame, foot joint) pairs in
  contact; penetration is the lowest foot joint's depth below the ground, mean over frames;
- ``MID_avg`` (cm): MID per sample, averaged over samples;
- ``Energy_avg`` / ``Energy_std``: energy per sample, then mean and (population)
  standard deviation over samples;
- ``err_80ms`` ... ``err_1000ms`` (cm): mean joint position error against the true
  continuation at each horizon (:func:`motionzoo.metrics.position_error`); NaN where the
  truth (or the generation) is shorter; 0 for the ground truth where it exists;
- ``retention_worst``: the block of generated frames whose per-step motion is furthest from
  the real continuations' (:func:`motionzoo.metrics.retention`, reference
  :func:`~motionzoo.metrics.mean_step` of the ground-truth continuations): ~1 moves like
  the data, ~0 has frozen, >> 1 explodes. NaN when no block is long enough.

Units: positions are multiplied by ``cm_per_unit`` before scoring, so IJV, MID and errors
are in cm and energy in cm^2 (the paper prints energy without a unit). When the scale is
unknown (``cm_per_unit`` None here and on the dataset) everything is in the data's own units
and the table says ``units``.

Example:
    >>> import motionzoo
    >>> report = motionzoo.evaluate_models({"LSTM3": m3}, test_ds, n_frames=400)   # doctest: +SKIP
    >>> print(report.to_markdown())                                               # doctest: +SKIP
    >>> report.save("results/table1")                                             # doctest: +SKIP
"""
from __future__ import annotations

import json
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from motionzoo import metrics
from motionzoo._io import atomic_open

__all__ = ["evaluate_models", "EvaluationReport", "score_motion", "GROUND_TRUTH", "error_column"]

GROUND_TRUTH = "ground truth"
COLUMNS = ("IJV_avg", "IJV_bones", "MID_avg", "Energy_avg", "Energy_std")
HORIZONS_MS = metrics.MARTINEZ_HORIZONS_MS
RETENTION_BLOCK = 100
# frame rate assumed when neither the data nor the caller gives one (the paper's, and
# MotionSequence's default for array sources)
DEFAULT_FPS = 120.0
# table columns printed with a length unit
_LENGTH_COLUMNS = ("IJV_avg", "IJV_bones", "MID_avg", "IJV_above", "foot_skate", "penetration")

# samples scored together: bounds the (chunk, F, K, 3) temporaries of IJV
_SCORE_CHUNK = 64


def error_column(ms: int) -> str:
    """Table column of the position error at ``ms`` milliseconds, e.g. ``"err_400ms"``."""
    return f"err_{int(ms)}ms"


@dataclass
class _Data:
    seed: np.ndarray            # (N, T, 3J) raw units
    truth: np.ndarray           # (N, F_truth, 3J) raw units
    parents: np.ndarray         # (J,)
    joint_names: list[str] | None
    normalizer: Any
    cm_per_unit: float
    fps: float = DEFAULT_FPS
    fps_known: bool = False


def resolve_data(data: Any, n_seeds: int, n_frames: int, *, cm_per_unit: float | None = None,
                 normalizer: Any = None, what: str = "test_data", truth_frames: int | None = None,
                 fps: float | None = None) -> _Data:
    """Seeds, ground-truth continuations and skeleton facts from a dataset or a tuple.

    Args:
        data: a ``motionzoo.data.MotionSequence`` (anything with ``seeds(n, f)``,
            ``parents``; optional ``normalizer``, ``cm_per_unit``, ``joint_names``, ``fps``), or a
            tuple ``(seed (N, T, 3J), truth (N, F, 3J), parents[, joint_names])`` in raw units
            (the first ``n_seeds`` samples and ``truth_frames`` frames of truth are used).
        n_seeds, n_frames: how many seeds and generated frames.
        cm_per_unit: overrides the dataset's; default the dataset's, else 1.
        normalizer: overrides the dataset's.
        what: the argument name used in error messages.
        truth_frames: frames of real continuation needed after each seed; default ``n_frames``.
        fps: overrides the dataset's frame rate; default the dataset's, else 120.
    """
    need = int(n_frames) if truth_frames is None else int(truth_frames)
    need_name = "n_frames" if truth_frames is None else "truth_frames"
    if need < 1:
        raise ValueError(f"{what}: {need_name} must be >= 1, found {need}")
    if hasattr(data, "seeds") and hasattr(data, "parents"):
        parents = data.parents
        if parents is None:
            raise ValueError(
                f"{what}: the dataset has no skeleton (parents is None); IJV needs the parent of "
                f"every joint: build it from BVH files or pass skeleton=")
        seed, truth = data.seeds(n_seeds, need)
        names = getattr(data, "joint_names", None)
        if normalizer is None:
            normalizer = getattr(data, "normalizer", None)
        if cm_per_unit is None:
            cm_per_unit = getattr(data, "cm_per_unit", None)
        if fps is None:
            fps = getattr(data, "fps", None)
    elif isinstance(data, (tuple, list)) and len(data) in (3, 4):
        seed, truth, parents = (np.asarray(a) for a in data[:3])
        names = list(data[3]) if len(data) == 4 and data[3] is not None else None
        seed, truth = seed[:n_seeds], truth[:n_seeds]
        if truth.ndim != 3 or truth.shape[1] < need:
            raise ValueError(
                f"{what}: truth must be (N, F, 3J) with F >= {need_name}={need}, found shape {truth.shape}")
        truth = truth[:, :need]
    else:
        raise TypeError(
            f"{what}: expected a MotionSequence (with .seeds() and .parents) or a tuple "
            f"(seed, truth, parents[, joint_names]), found {type(data).__name__}")
    seed = np.asarray(seed, dtype=np.float64)
    truth = np.asarray(truth, dtype=np.float64)
    parents = np.asarray(parents, dtype=np.int64)
    J = parents.size
    if seed.ndim != 3 or seed.shape[-1] != 3 * J:
        raise ValueError(f"{what}: seed must be (N, T, {3 * J}) for {J} joints, found shape {seed.shape}")
    if truth.ndim != 3 or truth.shape != (seed.shape[0], truth.shape[1], 3 * J):
        raise ValueError(
            f"{what}: truth must be ({seed.shape[0]}, F, {3 * J}) to match the seeds, "
            f"found shape {truth.shape}")
    if seed.shape[0] == 0:
        raise ValueError(f"{what}: no seed windows with {need} following frames were found")
    if names is not None and len(names) != J:
        raise ValueError(f"{what}: joint_names has {len(names)} entries but parents has {J}")
    fps_known = fps is not None
    fps = DEFAULT_FPS if fps is None else float(fps)
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"{what}: fps must be a positive frame rate, found {fps!r}")
    return _Data(seed, truth, parents, None if names is None else [str(n) for n in names],
                 normalizer, 1.0 if cm_per_unit is None else float(cm_per_unit), fps, fps_known)


def resolve_bones(bones: Any, data: _Data, what: str = "bones") -> tuple[np.ndarray, str]:
    """The (J,) mask of links IJV counts, and how it was chosen (``"rigid"``, ``"all"``, ``"given"``).

    ``"rigid"`` tests the real frames (seeds and truths) with :func:`metrics.rigid_links`; when
    no link is rigid there (not skeleton motion) it warns and counts every link.
    """
    has_parent = data.parents >= 0
    if isinstance(bones, str):
        if bones == "all":
            return has_parent, "all"
        if bones != "rigid":
            raise ValueError(f"{what}: expected 'rigid', 'all', a bool (J,) mask or joint indices, "
                             f"found {bones!r}")
        mask = metrics._rigid_links_of([data.seed, data.truth], data.parents)
        if not mask.any():
            warnings.warn("no link has a constant length in the seeds and their true continuations "
                          "(is this skeleton motion?); IJV counts every link", stacklevel=3)
            return has_parent, "all"
        return mask, "rigid"
    return np.asarray(metrics._bones_mask(data.parents, bones, what)), "given"


def _resolve_feet(feet: Any, data: _Data) -> Any:
    """The rig's foot joints (``motionzoo.feet.Feet``) for the foot columns, or None for none."""
    from motionzoo.feet import FootError, contact_thresholds, find_feet

    if feet is None or feet is False:
        return None
    if isinstance(feet, str) and feet == "auto":
        try:
            found = find_feet(data.joint_names, data.parents)
            contact_thresholds(data.seed[:1], data.parents, fps=data.fps, feet=found)   # legs, 2 frames
            return found
        except FootError:           # no names, no foot joints, no leg above them: no foot columns
            return None
    return find_feet(data.joint_names, data.parents, feet)


def score_motion(frames: np.ndarray, seed: np.ndarray, parents, cm_per_unit: float = 1.0, *,
                 bones: Any = None, normalize: str = "bones", truth: np.ndarray | None = None,
                 fps: float | None = None, horizons_ms: Sequence[int] = HORIZONS_MS,
                 reference_speed: float | None = None, block: int = RETENTION_BLOCK,
                 feet: Any = None, joint_names: Sequence[str] | None = None, up: Any = "y") -> dict:
    """Per-sample / per-frame / per-bone metrics of generated frames (the raw material of the table).

    Args:
        frames: (N, F, 3J) generated (or true) frames in raw units.
        seed: (N, T, 3J) the seeds they continue; each seed's first frame is the IJV reference.
        parents: (J,) parent per joint.
        cm_per_unit: scale to centimetres.
        bones: links IJV counts (bool (J,) mask or indices; default every joint with a parent).
        normalize: ``"bones"`` (default: ``ijv_per_frame`` / ``ijv_per_sample`` are means per
            counted bone, as before) or ``"paper"`` (divided by J, Table 1's ``IJV_avg``).
        truth: (N, F', 3J) true continuations: adds ``position_error`` (needs ``fps``).
        fps: frame rate, for the position-error horizons.
        horizons_ms: position-error horizons in milliseconds.
        reference_speed: mean step of real motion in cm (``metrics.mean_step(truth, cm)``):
            adds ``retention`` per block of ``block`` frames.
        block: frames per retention block.
        feet: foot joints (a ``motionzoo.feet.Feet``, names or indices; None: no foot figures):
            with ``fps``, adds the foot figures of :func:`motionzoo.feet.foot_scores` (contacts,
            ground and thresholds from each seed) under ``"feet"``.
        joint_names: (J,) names, to resolve ``feet`` given as names.
        up: the up axis of the positions (``"y"``).

    Returns:
        dict with ``ijv_per_frame`` (F,) mean over samples, ``ijv_per_sample`` (N,) mean over
        frames (both per ``normalize``), ``ijv_bones_per_sample`` (N,) per counted bone,
        ``ijv_per_joint`` (K,) mean over samples and frames (bones in
        ``metrics.bone_joints(parents, bones)`` order), ``bones`` (K,) those joints, ``mid`` (N,),
        ``energy`` (N,); with ``truth`` and ``fps``, ``position_error`` {ms: cm}; with
        ``reference_speed``, ``retention`` (n_blocks,) (empty when no block is long enough).

    Example:
        >>> import numpy as np
        >>> seed = np.zeros((1, 2, 6)); seed[..., 3] = 1.0               # 2 joints, bone length 1
        >>> gen = np.zeros((1, 3, 6)); gen[..., 3] = [1.0, 2.0, 2.0]      # grows to 2 at frame 1
        >>> s = score_motion(gen, seed, [-1, 0], normalize="paper", truth=seed[:, :1].repeat(3, 1),
        ...                  fps=25, horizons_ms=(40, 80))
        >>> s["ijv_per_frame"].tolist(), s["ijv_bones_per_sample"].tolist()   # paper: / J=2
        ([0.0, 0.5, 0.5], [0.6666666666666666])
        >>> s["position_error"][40], s["position_error"][80]              # frames 0 and 1
        (0.0, 0.5)
    """
    frames = np.asarray(frames, dtype=np.float64)
    seed = np.asarray(seed, dtype=np.float64)
    parents = np.asarray(parents)
    if normalize not in ("bones", "paper"):
        raise ValueError(f"normalize: expected 'bones' or 'paper', found {normalize!r}")
    joints = metrics.bone_joints(parents, bones)
    J = parents.size
    n, f = frames.shape[:2]
    factor = 1.0 if normalize == "bones" else joints.size / J     # per-bone mean -> paper's 1/K
    per_sample = np.empty(n)
    per_frame = np.zeros(f)
    per_joint = np.zeros(joints.size)
    for start in range(0, n, _SCORE_CHUNK):
        sl = slice(start, start + _SCORE_CHUNK)
        err = metrics.ijv(frames[sl], parents, seed[sl, 0], per_joint=True, scale=cm_per_unit,
                          bones=joints)                                          # (c, F, K)
        per_sample[sl] = err.mean(axis=(1, 2))
        per_frame += err.mean(axis=2).sum(axis=0)
        per_joint += err.sum(axis=(0, 1))
    out = {
        "ijv_per_frame": per_frame / n * factor,
        "ijv_per_joint": per_joint / (n * f),
        "ijv_per_sample": per_sample * factor,
        "ijv_bones_per_sample": per_sample,
        "bones": joints,
        "mid": np.atleast_1d(metrics.mid(frames, scale=cm_per_unit)),
        "energy": np.atleast_1d(metrics.energy(frames, scale=cm_per_unit)),
    }
    if truth is not None and fps is not None:
        out["position_error"] = metrics.position_error(frames, np.asarray(truth, dtype=np.float64), fps,
                                                       horizons_ms, scale=cm_per_unit)
    if reference_speed is not None:
        if f >= 2:
            out["retention"] = metrics.retention(frames, reference_speed, block=block, scale=cm_per_unit)
        else:
            out["retention"] = np.zeros(0)
    if feet is not None and fps is not None and f >= 2 and seed.shape[1] >= 2:
        from motionzoo.feet import foot_scores

        if np.isfinite(frames).all():
            out["feet"] = foot_scores(frames, seed, parents, joint_names, fps=fps, up=up, feet=feet,
                                      scale=cm_per_unit)
        else:                                        # diverged: NaN figures, as IJV's
            nan = np.full(n, np.nan)
            out["feet"] = {"skate_travel": nan, "skate_steps": np.ones(n), "contact_share": nan,
                           "penetration": nan, "below_ground": nan}
    return out


def _atomic_write(path: Path, write) -> None:
    """Write through a temporary file in the same folder and rename: never a half file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path, "wb") as fh:
        write(fh)


@dataclass
class EvaluationReport:
    """Table 1 of the paper, drift and freezing figures, and the arrays behind Figs. 1-4.

    Attributes:
        names: row names, the models in the order given, then ``"ground truth"``.
        table: name -> {column: float}; columns ``IJV_avg``, ``IJV_bones``, ``MID_avg``,
            ``Energy_avg``, ``Energy_std``, ``err_<ms>ms`` per horizon, ``retention_worst``; where
            the rig has feet, ``foot_skate``, ``contact_share``, ``penetration``, ``below_ground``
            after ``IJV_bones``; with
            an ``energy_threshold`` also "IJV_above" (IJV_avg over samples whose energy exceeds
            it) and "kept" (their share). See the module docstring.
        ijv_per_frame: name -> (F,) IJV (as IJV_avg: rigid links, / J) per generated frame,
            averaged over samples (Fig. 1).
        ijv_per_joint: name -> (K,) IJV per counted (rigid) bone, averaged over samples and
            frames (Fig. 2).
        ijv_per_sample: name -> (N,) IJV (as IJV_avg) per sample, averaged over frames (Fig. 3).
        energy: name -> (N,) energy per sample (Fig. 3).
        mid: name -> (N,) MID per sample.
        joints: (K,) indices of the joints whose links are counted (the columns of ``ijv_per_joint``).
        joint_names: (K,) names of those joints, or None when the data had none.
        settings: n_frames, truth_frames, n_seeds, mode, cm_per_unit, cm_known, fps, fps_known,
            horizons_ms, retention_block, reference_step (cm per frame), bones, rigid_links,
            non_rigid_links, energy_threshold, feet (the foot joints' names, None without foot
            columns), up; ``overlap``: lines naming models scored on frames they trained on
            (``motionzoo evaluate --allow-overlap``), printed under the Markdown table.
        retention_per_block: name -> (n_blocks,) retention of each block of generated frames (Fig. 4).
        position_error: name -> {ms: cm} mean joint position error at each horizon (NaN where
            the truth is shorter).
    """

    names: list[str]
    table: dict[str, dict[str, float]]
    ijv_per_frame: dict[str, np.ndarray]
    ijv_per_joint: dict[str, np.ndarray]
    ijv_per_sample: dict[str, np.ndarray]
    energy: dict[str, np.ndarray]
    mid: dict[str, np.ndarray]
    joints: np.ndarray
    joint_names: list[str] | None = None
    settings: dict[str, Any] = field(default_factory=dict)
    retention_per_block: dict[str, np.ndarray] = field(default_factory=dict)
    position_error: dict[str, dict[int, float]] = field(default_factory=dict)

    @property
    def columns(self) -> list[str]:
        """Table columns in the order the rows hold them (Table 1's, then errors, retention, threshold)."""
        return list(self.table[self.names[0]])

    def ijv_above_energy(self, thresholds) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Fig. 3's data: IJV over samples whose energy exceeds each threshold, and their share.

        Args:
            thresholds: (T,) energy thresholds.

        Returns:
            (ijv, kept): name -> (T,) mean IJV of the kept samples (NaN where none is kept),
            name -> (T,) fraction of samples kept.
        """
        t = np.asarray(thresholds, dtype=np.float64).reshape(-1)
        ijv_out, kept_out = {}, {}
        for name in self.names:
            mask = self.energy[name][None, :] > t[:, None]               # (T, N)
            count = mask.sum(axis=1)
            total = (mask * self.ijv_per_sample[name][None, :]).sum(axis=1)
            with np.errstate(invalid="ignore", divide="ignore"):
                ijv_out[name] = np.where(count > 0, total / np.maximum(count, 1), np.nan)
            kept_out[name] = count / mask.shape[1]
        return ijv_out, kept_out

    # --- text outputs -------------------------------------------------------------------
    def to_markdown(self, digits: int = 3) -> str:
        """The table as Markdown in the paper's layout: metrics as rows, models as columns.

        IJV, MID and position errors carry their unit: ``cm`` when ``cm_per_unit`` was given or
        known, else ``units`` (the data's own); NaN prints as ``nan``.
        """
        unit = " cm" if self.settings.get("cm_known", True) else " units"
        head = "| metric | " + " | ".join(self.names) + " |"
        lines = [head, "|---" * (len(self.names) + 1) + "|"]
        for col in self.columns:
            with_unit = col in _LENGTH_COLUMNS or (col.startswith("err_") and col.endswith("ms"))
            cells = []
            for name in self.names:
                v = self.table[name][col]
                if v is None or not np.isfinite(v):
                    cells.append("nan")
                else:
                    cells.append(f"{v:.{digits}f}" + (unit if with_unit else ""))
            lines.append(f"| {col} | " + " | ".join(cells) + " |")
        text = "\n".join(lines) + "\n"
        for name, frame in (self.settings.get("diverged") or {}).items():
            text += f"\n{name}: diverged (NaN or infinite output) at generated frame {frame}\n"
        for line in self.settings.get("overlap") or []:   # evaluate --allow-overlap
            text += f"\nwarning: not held out: {line}\n"
        return text

    def to_csv(self, path: str | os.PathLike | None = None) -> str:
        """The table as CSV, one row per model (``model`` then the columns; NaN as ``nan``);
        written when ``path`` given."""
        rows = ["model," + ",".join(self.columns)]
        for name in self.names:
            cells = [repr(float(self.table[name][c])) for c in self.columns]
            rows.append(_csv_field(name) + "," + ",".join(cells))
        text = "\n".join(rows) + "\n"
        if path is not None:
            _atomic_write(Path(path), lambda fh: fh.write(text.encode()))
        return text

    def to_dict(self) -> dict[str, Any]:
        """Table, settings, joint names, per-frame / per-joint IJV, retention and position errors
        as plain JSON-able values (NaN as None)."""
        return {
            "columns": self.columns,
            "models": self.names,
            "table": {n: {c: _clean(self.table[n][c]) for c in self.columns} for n in self.names},
            "ijv_per_frame": {n: self.ijv_per_frame[n].tolist() for n in self.names},
            "ijv_per_joint": {n: self.ijv_per_joint[n].tolist() for n in self.names},
            "retention_per_block": {n: [_clean(v) for v in np.asarray(r).tolist()]
                                    for n, r in self.retention_per_block.items()},
            "position_error": {n: {str(ms): _clean(v) for ms, v in e.items()}
                               for n, e in self.position_error.items()},
            "joints": self.joints.tolist(),
            "joint_names": self.joint_names,
            "settings": self.settings,
        }

    def to_json(self, path: str | os.PathLike | None = None) -> str:
        """:meth:`to_dict` as JSON text; written when ``path`` given."""
        text = json.dumps(self.to_dict(), indent=2)
        if path is not None:
            _atomic_write(Path(path), lambda fh: fh.write(text.encode()))
        return text

    def save(self, directory: str | os.PathLike) -> Path:
        """Write table.md, table.csv, table.json and arrays.npz into ``directory``.

        arrays.npz holds, for the i-th row name ``names[i]``: ``ijv_per_frame/<i>`` (F,),
        ``ijv_per_joint/<i>`` (K,), ``ijv_per_sample/<i>`` (N,), ``energy/<i>`` (N,),
        ``mid/<i>`` (N,), ``retention_per_block/<i>`` (n_blocks,), plus ``joints`` (K,) and
        ``names``; table.json holds ``position_error``. :meth:`load` reads the folder back.
        """
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        md = self.to_markdown()
        _atomic_write(directory / "table.md", lambda fh: fh.write(md.encode()))
        self.to_csv(directory / "table.csv")
        self.to_json(directory / "table.json")
        arrays: dict[str, np.ndarray] = {"joints": self.joints, "names": np.asarray(self.names, dtype=str)}
        # keys use the row's position so any model name is safe; "names" maps them back
        for key in _ARRAY_KEYS:
            for i, name in enumerate(self.names):
                values = getattr(self, key)
                if name in values:
                    arrays[f"{key}/{i}"] = np.asarray(values[name])
        _atomic_write(directory / "arrays.npz", lambda fh: np.savez(fh, **arrays))
        return directory

    @classmethod
    def load(cls, directory: str | os.PathLike) -> "EvaluationReport":
        """Read a folder written by :meth:`save` (folders from before retention / position errors too)."""
        directory = Path(directory)
        meta = json.loads((directory / "table.json").read_text())
        with np.load(directory / "arrays.npz", allow_pickle=False) as f:
            names = [str(n) for n in f["names"]]
            per = {key: {n: f[f"{key}/{i}"] for i, n in enumerate(names) if f"{key}/{i}" in f.files}
                   for key in _ARRAY_KEYS}
            joints = f["joints"]
        table = {n: {c: (np.nan if v is None else v) for c, v in meta["table"][n].items()} for n in names}
        errors = {n: {int(ms): (np.nan if v is None else float(v)) for ms, v in e.items()}
                  for n, e in meta.get("position_error", {}).items()}
        return cls(names=names, table=table, joints=joints, joint_names=meta.get("joint_names"),
                   settings=meta.get("settings", {}), position_error=errors, **per)


_ARRAY_KEYS = ("ijv_per_frame", "ijv_per_joint", "ijv_per_sample", "energy", "mid", "retention_per_block")


def _clean(v: Any) -> float | None:
    return float(v) if v is not None and np.isfinite(v) else None


def _csv_field(text: str) -> str:
    return '"' + text.replace('"', '""') + '"' if any(c in text for c in ',"\n') else text


def _row(scores: dict, threshold: float | None, horizons_ms: Sequence[int]) -> dict[str, float]:
    e = scores["energy"]
    row = {
        "IJV_avg": float(scores["ijv_per_sample"].mean()),
        "IJV_bones": float(scores["ijv_bones_per_sample"].mean()),
        "MID_avg": float(scores["mid"].mean()),
        "Energy_avg": float(e.mean()),
        "Energy_std": float(e.std()),
    }
    if "feet" in scores:              # beside IJV: foot skate, contact share, penetration
        fs = scores["feet"]
        steps = fs["skate_steps"].sum()
        row["foot_skate"] = float(fs["skate_travel"].sum() / steps) if steps > 0 else float("nan")
        row["contact_share"] = float(fs["contact_share"].mean())
        row["penetration"] = float(fs["penetration"].mean())
        row["below_ground"] = float(fs["below_ground"].mean())
        row = {k: row[k] for k in ("IJV_avg", "IJV_bones", "foot_skate", "contact_share", "penetration",
                                   "below_ground", "MID_avg", "Energy_avg", "Energy_std")}
    errors = scores.get("position_error", {})
    for ms in horizons_ms:
        row[error_column(ms)] = float(errors.get(int(ms), np.nan))
    row["retention_worst"] = metrics.worst_retention(scores.get("retention", []))
    if threshold is not None:
        keep = e > threshold
        row["IJV_above"] = float(scores["ijv_per_sample"][keep].mean()) if keep.any() else float("nan")
        row["kept"] = float(keep.mean())
    return row


def _link_names(joints: np.ndarray, names: list[str] | None) -> list:
    return [int(j) for j in joints] if names is None else [names[j] for j in joints]


def _unpack_entry(entry: Any, normalizer: Any, representation: Any,
                  explicit_normalizer: Any = None) -> tuple[Any, Any, Any]:
    """``model`` or ``(model, normalizer)`` or ``(model, normalizer, representation)``.

    A model that carries its conventions uses its own normaliser and representation; a tuple
    for such a model still wins, with a DeprecationWarning (tuples go away next release).
    """
    from motionzoo.conventions import get_conventions

    if isinstance(entry, tuple):
        if len(entry) not in (2, 3):
            raise ValueError(f"evaluate_models: a model entry tuple is (model, normalizer[, "
                             f"representation]); found {len(entry)} items")
        conv = get_conventions(entry[0])
        if conv is not None:
            warnings.warn("evaluate_models: (model, normalizer[, representation]) tuples are no "
                          "longer needed, the model carries its own (model.conventions); the "
                          "tuple's are used for now, and tuples go away in the next release",
                          DeprecationWarning, stacklevel=3)
        if len(entry) == 2:
            return entry[0], entry[1], representation if conv is None else conv.representation
        return entry
    if get_conventions(entry) is not None:
        return entry, explicit_normalizer, None    # generate uses the model's own
    return entry, normalizer, representation


def evaluate_models(
    models: Mapping[str, Any],
    test_data: Any,
    n_frames: int = 400,
    n_seeds: int = 500,
    mode: str = "stateful",
    batch_size: int = 32,
    cm_per_unit: float | None = None,
    energy_threshold: float | None = None,
    *,
    normalizer: Any = None,
    verbose: Any = "auto",
    truth_frames: int | None = None,
    fps: float | None = None,
    horizons_ms: Sequence[int] = HORIZONS_MS,
    retention_block: int = RETENTION_BLOCK,
    bones: Any = "rigid",
    feet: Any = "auto",
    up: Any = "y",
) -> EvaluationReport:
    """Generate from the same seeds with every model and score them next to ground truth.

    Args:
        models: name -> model (a ``keras.Model``; see :func:`motionzoo.synthesis.generate`);
            a model that carries its conventions (``motionzoo.load``, ``train_run``) uses its
            own normaliser and representation. Deprecated (DeprecationWarning for such models,
            kept for one release): name -> ``(model, normalizer)`` for models trained with their
            own normaliser, or
            name -> ``(model, normalizer, representation)`` when a model also has its own frame
            representation (a dataset's ``representation_``; None for global positions). The
            seeds are always global positions; each model's are encoded for it.
        test_data: a ``MotionSequence`` (seeds from ``test_data.seeds(n_seeds, truth_frames)``,
            skeleton, normaliser, ``fps`` and ``cm_per_unit`` from it) or a tuple
            ``(seed (N, T, 3J), truth (N, F>=truth_frames, 3J), parents[, joint_names])`` in raw units.
        n_frames: frames generated per seed (the paper: 400).
        n_seeds: seed windows (the paper: 500); fewer when the data has fewer.
        mode: generation scheme, ``"stateful"`` (fast, zoo models) or ``"window"`` (the paper's,
            any model); ``"auto"`` picks per model.
        batch_size: seeds generated together.
        cm_per_unit: centimetres per position unit; default the dataset's, else 1.
        energy_threshold: when given, the table also has ``IJV_above`` (IJV_avg over the samples
            whose energy exceeds it, in the same cm^2 units as Energy_avg) and ``kept``.
        normalizer: overrides the dataset's normaliser (the one the models were trained with).
        verbose: passed to ``generate``.
        truth_frames: frames of real continuation needed after each seed (default ``n_frames``).
            Shorter truths let short takes qualify (Bandai-Namco: median 140 frames at 30 fps,
            so 400-frame truths rarely exist); generation still makes ``n_frames``, the ground
            truth row is scored on the ``truth_frames`` it has, and position errors beyond it
            are NaN.
        fps: frame rate for the position-error horizons; default the dataset's, else 120
            (``settings["fps_known"]`` says which).
        horizons_ms: position-error horizons (columns ``err_<ms>ms``).
        retention_block: frames per retention block.
        bones: links IJV counts: ``"rigid"`` (default; links of constant length in the seeds
            and truths), ``"all"`` (every joint with a parent, the behaviour before), or a bool
            (J,) mask / joint indices.
        feet: foot joints for the columns ``foot_skate``, ``contact_share``, ``penetration`` and
            ``below_ground`` (:mod:`motionzoo.feet`): ``"auto"`` (default) finds them by name and
            leaves the columns out when the rig has none (``settings["feet"]`` is then None);
            names or indices to give them; None for no foot columns.
        up: the up axis of the positions (``"y"``), for the foot figures.

    Returns:
        An :class:`EvaluationReport`; rows are the models in order, then ``"ground truth"``.

    Example:
        >>> report = evaluate_models({"LSTM1": m1, "LSTM3": m3}, test_ds, n_frames=400)  # doctest: +SKIP
        >>> report.table["LSTM3"]["IJV_avg"], report.table["LSTM3"]["err_400ms"]        # doctest: +SKIP
        (0.94, 7.1)
        >>> report.settings["non_rigid_links"]            # Bandai-Namco      # doctest: +SKIP
        ['Hips']
    """
    from motionzoo.synthesis import GenerationDiverged, generate  # late: keeps the import light

    if not models:
        raise ValueError("evaluate_models: models is empty; expected a dict name -> model")
    if GROUND_TRUTH in models:
        raise ValueError(f"evaluate_models: {GROUND_TRUTH!r} is reserved for the real continuation")
    horizons = [int(h) for h in horizons_ms]
    for h in horizons:
        metrics.horizon_frame(h, 1000.0)                # validates (> 0) before any generation
    if isinstance(retention_block, bool) or int(retention_block) != retention_block or retention_block < 2:
        raise ValueError(f"evaluate_models: retention_block must be an integer >= 2, "
                         f"found {retention_block!r}")
    known_cm = cm_per_unit is not None or getattr(test_data, "cm_per_unit", None) is not None
    data = resolve_data(test_data, n_seeds, n_frames, cm_per_unit=cm_per_unit, normalizer=normalizer,
                        truth_frames=truth_frames, fps=fps)
    mask, bones_how = resolve_bones(bones, data)
    counted = np.flatnonzero(mask)
    left_out = np.flatnonzero((data.parents >= 0) & ~mask)
    cm = data.cm_per_unit
    ref = metrics.mean_step(data.truth, scale=cm) if data.truth.shape[1] >= 2 else float("nan")
    ref_ok = bool(np.isfinite(ref) and ref > 0)
    common = dict(bones=counted, normalize="paper", truth=data.truth, fps=data.fps, horizons_ms=horizons,
                  reference_speed=ref if ref_ok else None, block=int(retention_block))
    found_feet = _resolve_feet(feet, data)
    if found_feet is not None:
        common.update(feet=found_feet, up=up)
    names = [str(n) for n in models] + [GROUND_TRUTH]
    diverged: dict[str, int] = {}
    scores = {}
    for name, entry in models.items():
        # (model, normalizer[, representation]): a model trained with its own normaliser and
        # frame representation (e.g. one per run); else the test data's.
        model, model_normalizer, representation = _unpack_entry(
            entry, data.normalizer, getattr(test_data, "representation_", None), normalizer)
        with warnings.catch_warnings():   # a tuple's deprecation was said once, above
            if isinstance(entry, tuple):
                warnings.simplefilter("ignore", DeprecationWarning)
            try:
                frames = generate(model, data.seed, n_frames, mode=mode, batch_size=batch_size,
                                  normalizer=model_normalizer, verbose=verbose,
                                  representation=representation, parents=data.parents)
            except GenerationDiverged as error:   # scored as NaN, marked as diverged
                frames = np.asarray(error.frames, dtype=np.float64)
                diverged[str(name)] = int(error.frame)
        scores[str(name)] = score_motion(frames, data.seed, data.parents, cm, **common)
    scores[GROUND_TRUTH] = score_motion(data.truth, data.seed, data.parents, cm, **common)
    return EvaluationReport(
        names=names,
        table={n: _row(scores[n], energy_threshold, horizons) for n in names},
        ijv_per_frame={n: scores[n]["ijv_per_frame"] for n in names},
        ijv_per_joint={n: scores[n]["ijv_per_joint"] for n in names},
        ijv_per_sample={n: scores[n]["ijv_per_sample"] for n in names},
        energy={n: scores[n]["energy"] for n in names},
        mid={n: scores[n]["mid"] for n in names},
        joints=counted,
        joint_names=None if data.joint_names is None else [data.joint_names[j] for j in counted],
        retention_per_block={n: scores[n].get("retention", np.zeros(0)) for n in names},
        position_error={n: scores[n]["position_error"] for n in names},
        settings={"n_frames": int(n_frames), "truth_frames": int(data.truth.shape[1]),
                  "n_seeds": int(data.seed.shape[0]), "mode": mode,
                  "cm_per_unit": cm, "cm_known": bool(known_cm),
                  "fps": data.fps, "fps_known": data.fps_known, "horizons_ms": horizons,
                  "retention_block": int(retention_block), "reference_step": ref if ref_ok else None,
                  "bones": bones_how,
                  "rigid_links": _link_names(counted, data.joint_names),
                  "non_rigid_links": _link_names(left_out, data.joint_names),
                  "energy_threshold": energy_threshold,
                  "feet": None if found_feet is None else list(found_feet.names), "up": up,
                  # model -> first generated frame that was NaN or infinite (its figures are NaN)
                  "diverged": diverged},
    )
