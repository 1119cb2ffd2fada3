"""Writing and reading an :class:`~motionzoo.evaluation.EvaluationReport`: Markdown, CSV, JSON, arrays.

Every file is written through a temporary file in the same folder and renamed
(:func:`atomic_write`), so a reader never sees half a table. ``EvaluationReport.save`` writes
the folder (``table.md``, ``table.csv``, ``table.json``, :func:`write_arrays`' ``arrays.npz``)
and :func:`read_report` reads it back as the report's fields. The report's methods (``to_markdown``, ``save``,
``load``, ...) are the public way in; these functions are what they run.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

from motionzoo._io import atomic_open
from motionzoo.evaluation.columns import is_length_column

__all__ = ["atomic_write", "write_text", "markdown", "csv_text", "report_dict", "json_text",
           "write_arrays", "read_report", "ARRAY_KEYS"]

#: the per-model arrays in arrays.npz (``<key>/<row index>``)
ARRAY_KEYS = ("ijv_per_frame", "ijv_per_joint", "ijv_per_sample", "energy", "mid", "retention_per_block")


def atomic_write(path: Path, write: Callable[[Any], Any]) -> None:
    """Write through a temporary file in the same folder and rename: never a half file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path, "wb") as fh:
        write(fh)


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write(Path(path), lambda fh: fh.write(text.encode()))


def _clean(v: Any) -> float | None:
    return float(v) if v is not None and np.isfinite(v) else None


def _csv_field(text: str) -> str:
    return '"' + text.replace('"', '""') + '"' if any(c in text for c in ',"\n') else text


def markdown(report: Any, digits: int = 3) -> str:
    """The report's table as Markdown (see ``EvaluationReport.to_markdown``)."""
    unit = " cm" if report.settings.get("cm_known", True) else " units"
    head = "| metric | " + " | ".join(report.names) + " |"
    lines = [head, "|---" * (len(report.names) + 1) + "|"]
    for col in report.columns:
        with_unit = is_length_column(col)
        cells = []
        for name in report.names:
            v = report.table[name][col]
            if v is None or not np.isfinite(v):
                cells.append("nan")
            else:
                cells.append(f"{v:.{digits}f}" + (unit if with_unit else ""))
        lines.append(f"| {col} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    for name, frame in (report.settings.get("diverged") or {}).items():
        text += f"\n{name}: diverged (NaN or infinite output) at generated frame {frame}\n"
    for line in report.settings.get("overlap") or []:   # evaluate --allow-overlap
        text += f"\nwarning: not held out: {line}\n"
    rec = report.settings.get("recognition")
    if rec:   # evaluate --classifier: what the recognition columns were computed on
        text += (f"\nrecognition ({rec['classifier']}): acc_* against {rec['requested']}; fid over "
                 f"{rec['reference_windows']} windows of the real test takes; diversity S_d = "
                 f"{rec['diversity_pairs']}, multimodality S_l = "
                 + ", ".join(f"{f}: {n}" for f, n in rec["multimodality_pairs"].items())
                 + f", over {rec['takes']} takes\n")
        for line in rec.get("notes") or []:
            text += f"note: {line}\n"
    return text


def csv_text(report: Any) -> str:
    """The report's table as CSV (see ``EvaluationReport.to_csv``)."""
    rows = ["model," + ",".join(report.columns)]
    for name in report.names:
        cells = [repr(float(report.table[name][c])) for c in report.columns]
        rows.append(_csv_field(name) + "," + ",".join(cells))
    return "\n".join(rows) + "\n"


def report_dict(report: Any) -> dict[str, Any]:
    """The report as plain JSON-able values, NaN as None (see ``EvaluationReport.to_dict``)."""
    return {
        "columns": report.columns,
        "models": report.names,
        "table": {n: {c: _clean(report.table[n][c]) for c in report.columns} for n in report.names},
        "ijv_per_frame": {n: report.ijv_per_frame[n].tolist() for n in report.names},
        "ijv_per_joint": {n: report.ijv_per_joint[n].tolist() for n in report.names},
        "retention_per_block": {n: [_clean(v) for v in np.asarray(r).tolist()]
                                for n, r in report.retention_per_block.items()},
        "position_error": {n: {str(ms): _clean(v) for ms, v in e.items()}
                           for n, e in report.position_error.items()},
        "joints": report.joints.tolist(),
        "joint_names": report.joint_names,
        "settings": report.settings,
    }


def json_text(report: Any) -> str:
    """:func:`report_dict` as indented JSON text."""
    return json.dumps(report_dict(report), indent=2)


def write_arrays(report: Any, path: str | os.PathLike) -> None:
    """Write the report's per-model arrays to ``path`` (arrays.npz; see ``EvaluationReport.save``)."""
    arrays: dict[str, np.ndarray] = {"joints": report.joints, "names": np.asarray(report.names, dtype=str)}
    # keys use the row's position so any model name is safe; "names" maps them back
    for key in ARRAY_KEYS:
        for i, name in enumerate(report.names):
            values = getattr(report, key)
            if name in values:
                arrays[f"{key}/{i}"] = np.asarray(values[name])
    atomic_write(Path(path), lambda fh: np.savez(fh, **arrays))


def read_report(directory: str | os.PathLike) -> dict[str, Any]:
    """The fields of the report saved in ``directory``, as keyword arguments of ``EvaluationReport``.

    Folders from before retention / position errors read too (those fields come back empty).
    """
    directory = Path(directory)
    meta = json.loads((directory / "table.json").read_text())
    with np.load(directory / "arrays.npz", allow_pickle=False) as f:
        names = [str(n) for n in f["names"]]
        per = {key: {n: f[f"{key}/{i}"] for i, n in enumerate(names) if f"{key}/{i}" in f.files}
               for key in ARRAY_KEYS}
        joints = f["joints"]
    table = {n: {c: (np.nan if v is None else v) for c, v in meta["table"][n].items()} for n in names}
    errors = {n: {int(ms): (np.nan if v is None else float(v)) for ms, v in e.items()}
              for n, e in meta.get("position_error", {}).items()}
    return dict(names=names, table=table, joints=joints, joint_names=meta.get("joint_names"),
                settings=meta.get("settings", {}), position_error=errors, **per)
