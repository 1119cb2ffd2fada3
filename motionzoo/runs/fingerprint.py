"""The run's data: fingerprints, and the sources a run reads (checked against them)."""
from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any, Mapping

from motionzoo.runs.directory import RUN_CONFIG, SYNTHETIC_DATA
from motionzoo.runs.errors import RunError
from motionzoo.runs.staging import _Place


def _absolute(item: Any) -> str:
    return str(Path(item).expanduser().resolve())


def data_fingerprint(source: Any, digests: dict | None = None) -> dict:
    """Files, total bytes and a BLAKE2b hash over each file's name, size and content hash.

    The content hash is the one the position cache keys entries by; moving the data to
    another folder keeps the fingerprint, renaming or editing a file changes it.

    Args:
        source: BVH paths or a directory.
        digests: a dict to fill with each file's content hash (by its path), for the split
            record (``splits.json``).
    """
    from motionzoo.data.cache import file_digest
    from motionzoo.data.sources import resolve_paths

    paths = resolve_paths(source) or []
    digest = hashlib.blake2b(digest_size=20)
    total = 0
    for path in paths:
        data = path.read_bytes()
        content = file_digest(data)
        if digests is not None:
            digests[str(path)] = content
        digest.update(f"{path.name}\0{len(data)}\0{content}\n".encode())
        total += len(data)
    return {"files": len(paths), "bytes": total, "blake2b": digest.hexdigest()}


def _describe(fp: Mapping) -> str:
    return f"{fp.get('files')} files, {fp.get('bytes')} bytes, hash {str(fp.get('blake2b'))[:12]}"


def _data_source(data: Any, synthetic: bool, place: _Place, seed: int,
                 digests: dict | None = None) -> tuple[Any, dict]:
    """``(source to read now, what config.yaml records)``: the recorded synthetic paths are the
    run directory's, also while the run is staged elsewhere."""
    if synthetic:
        from motionzoo.datasets import make_synthetic

        data_dir = place.directory / SYNTHETIC_DATA
        paths = sorted(data_dir.glob("*.bvh")) if data_dir.is_dir() else []
        if not paths:
            paths = make_synthetic(data_dir, seed=seed)
        source = [_absolute(p) for p in paths]
        final_dir = Path(_absolute(place.final)) / SYNTHETIC_DATA
        return source, {"synthetic": True, "data": str(final_dir),
                        "source": [str(final_dir / Path(p).name) for p in paths],
                        "fingerprint": data_fingerprint(source, digests)}
    if data is None:
        raise RunError("no training data: pass data= (BVH files or a directory) or synthetic=True")
    items = [data] if isinstance(data, (str, os.PathLike)) else list(data)
    for item in items:
        if isinstance(item, (str, os.PathLike)) and not Path(item).exists():
            raise RunError(f"training data {item} does not exist")
    items = [_absolute(i) for i in items]
    source = items if len(items) > 1 else items[0]
    return source, {"synthetic": False, "data": items, "source": source,
                    "fingerprint": data_fingerprint(source, digests)}


def _run_source(directory: Path, training: Mapping, digests: dict | None = None) -> Any:
    """The data a run was trained on, checked against its recorded fingerprint (``digests``:
    filled with each file's content hash)."""
    source = training.get("source")
    if source is None:
        raise RunError(f"{directory / RUN_CONFIG} does not record the run's training data "
                       f"(training.source); pass --data")
    if training.get("synthetic"):  # written into the run directory: follow the directory
        names = [Path(s).name for s in (source if isinstance(source, list) else [source])]
        source = [str(directory / SYNTHETIC_DATA / n) for n in names]
    for item in source if isinstance(source, list) else [source]:
        if not Path(item).exists():
            raise RunError(f"the training data {item} of run {directory} does not exist (moved "
                           f"or deleted?); pass --data to use other data")
    recorded = training.get("fingerprint")
    if recorded or digests is not None:
        found = data_fingerprint(source, digests)
        if recorded and found != recorded:
            raise RunError(f"the training data of run {directory} changed since it was trained: "
                           f"it had {_describe(recorded)}, it now has {_describe(found)}; its "
                           f"split and normaliser no longer match the data (pass --data to "
                           f"evaluate on other data, or train a new run)")
    return source
