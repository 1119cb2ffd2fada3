"""The evaluation's result: :class:`EvaluationReport`, Table 1 and the arrays behind the figures.

The report holds the table (name -> {column: value}, columns as
:mod:`motionzoo.evaluation.columns` builds them) and the per-model arrays; its text and file
outputs are :mod:`motionzoo.evaluation.writers`'.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from motionzoo.evaluation import writers

__all__ = ["EvaluationReport"]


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
        return writers.markdown(self, digits)

    def to_csv(self, path: str | os.PathLike | None = None) -> str:
        """The table as CSV, one row per model (``model`` then the columns; NaN as ``nan``);
        written when ``path`` given."""
        text = writers.csv_text(self)
        if path is not None:
            writers.write_text(path, text)
        return text

    def to_dict(self) -> dict[str, Any]:
        """Table, settings, joint names, per-frame / per-joint IJV, retention and position errors
        as plain JSON-able values (NaN as None)."""
        return writers.report_dict(self)

    def to_json(self, path: str | os.PathLike | None = None) -> str:
        """:meth:`to_dict` as JSON text; written when ``path`` given."""
        text = writers.json_text(self)
        if path is not None:
            writers.write_text(path, text)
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
        writers.write_text(directory / "table.md", self.to_markdown())
        self.to_csv(directory / "table.csv")
        self.to_json(directory / "table.json")
        writers.write_arrays(self, directory / "arrays.npz")
        return directory

    @classmethod
    def load(cls, directory: str | os.PathLike) -> "EvaluationReport":
        """Read a folder written by :meth:`save` (folders from before retention / position errors too)."""
        return cls(**writers.read_report(directory))
