"""The table's columns: their names, their order and units, and one model's row from its scores.

A row is built from :func:`motionzoo.evaluation.score_motion`'s output by :func:`table_row`;
the column list and what each means are in the :mod:`motionzoo.evaluation` docstring.

Example:
    >>> error_column(400)
    'err_400ms'
    >>> is_length_column("MID_avg"), is_length_column("err_80ms"), is_length_column("kept")
    (True, True, False)
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from motionzoo import metrics

__all__ = ["GROUND_TRUTH", "COLUMNS", "error_column", "is_length_column", "table_row", "link_names"]

GROUND_TRUTH = "ground truth"
COLUMNS = ("IJV_avg", "IJV_bones", "MID_avg", "Energy_avg", "Energy_std")
# table columns printed with a length unit
LENGTH_COLUMNS = ("IJV_avg", "IJV_bones", "MID_avg", "IJV_above", "foot_skate", "penetration")
# where the rig has feet, their columns stand beside IJV
_FOOT_ORDER = ("IJV_avg", "IJV_bones", "foot_skate", "contact_share", "penetration", "below_ground",
               "MID_avg", "Energy_avg", "Energy_std")


def error_column(ms: int) -> str:
    """Table column of the position error at ``ms`` milliseconds, e.g. ``"err_400ms"``."""
    return f"err_{int(ms)}ms"


def is_length_column(column: str) -> bool:
    """Whether ``column`` is a length (printed with ``cm`` or ``units``): IJV, MID, foot figures, errors."""
    return column in LENGTH_COLUMNS or (column.startswith("err_") and column.endswith("ms"))


def table_row(scores: dict, threshold: float | None, horizons_ms: Sequence[int]) -> dict[str, float]:
    """One model's table row, in column order, from :func:`~motionzoo.evaluation.score_motion`'s dict.

    Args:
        scores: the dict of ``score_motion`` (``normalize="paper"``).
        threshold: the ``energy_threshold``: adds ``IJV_above`` and ``kept``; None for neither.
        horizons_ms: the position-error horizons, one ``err_<ms>ms`` column each (NaN where
            ``scores`` has none).
    """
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
        row = {k: row[k] for k in _FOOT_ORDER}
    errors = scores.get("position_error", {})
    for ms in horizons_ms:
        row[error_column(ms)] = float(errors.get(int(ms), np.nan))
    row["retention_worst"] = metrics.worst_retention(scores.get("retention", []))
    if threshold is not None:
        keep = e > threshold
        row["IJV_above"] = float(scores["ijv_per_sample"][keep].mean()) if keep.any() else float("nan")
        row["kept"] = float(keep.mean())
    return row


def link_names(joints: np.ndarray, names: list[str] | None) -> list:
    """The links of ``joints`` (each named by its child joint) as names, or indices without names."""
    return [int(j) for j in joints] if names is None else [names[j] for j in joints]
