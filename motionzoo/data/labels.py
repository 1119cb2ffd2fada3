"""Labels per take: one or more label fields (content, style, ...) for every file of a dataset.

A :class:`TakeLabels` gives each file a label per field, from one of two sources:

- a regular expression searched in each file's name (not its folder) whose named groups are the
  fields, e.g. ``dataset-1_(?P<content>[^_]+)_(?P<style>[^_]+)_[0-9]+\\.bvh``. Named presets ship
  as package data (``label_presets.yaml`` beside this module, see :func:`label_presets`):
  ``"bandai"`` (Bandai-Namco dataset 1) and ``"bandai_2"`` (dataset 2);
- a table: a CSV file whose header is ``file,FIELD,...`` (one row per file), a JSON file of
  ``{"FILE": {"FIELD": "LABEL", ...}}`` or ``[{"file": "FILE", "FIELD": "LABEL", ...}]``, or such a
  mapping or list itself. A row's ``file`` is a file name (``walk_01.bvh``) or the end of a path
  (``subject1/walk_01.bvh``); a file takes the row whose ``file`` ends its path most specifically.

Each field has a vocabulary: its labels, sorted (code-point order) and without repeats; a label's
id is its place there. Presets fix their vocabularies; otherwise :meth:`TakeLabels.fit` learns
them (a pattern from the files it is given, a table from all its rows), as a
:class:`motionzoo.data.MotionSequence` does on the files it reads. The configuration
(:meth:`TakeLabels.get_config`) holds the vocabularies, so a model's conventions can encode and
decode labels without the files or the table.

A left/right mirror of a take (data augmentation, a mirrored generation) can change its label:
mirrored, a walk-left is a walk-right. ``mirror={field: {label: label}}`` says which labels swap
(given one way, it holds both ways); :meth:`TakeLabels.mirror_ids` gives the id map. The
``bandai`` preset swaps content walk-left and walk-right; ``bandai_2`` its left and right
contents.

Example:
    >>> labels = TakeLabels.from_preset("bandai")
    >>> labels.fields
    ('content', 'style')
    >>> labels.labels_for("data/dataset-1_walk-back_not-confident_001.bvh")
    {'content': 'walk-back', 'style': 'not-confident'}
    >>> labels.encode("style", ["normal", "old"]).tolist(), labels.decode("content", 15)
    ([9, 11], 'walk-right')
    >>> table = TakeLabels(table={"a.bvh": {"speed": "fast"}, "b.bvh": {"speed": "slow"}}).fit()
    >>> table.vocabularies
    {'speed': ['fast', 'slow']}
"""
from __future__ import annotations

import csv
import difflib
import functools
import io
import json
import os
import re
from pathlib import Path, PurePosixPath
from typing import Any, Mapping, Sequence

import numpy as np

#: the built-in presets' data (package data)
PRESETS_FILE = Path(__file__).with_name("label_presets.yaml")
_CONFIG_KEYS = ("preset", "pattern", "table", "vocabularies", "mirror")


class LabelError(ValueError):
    """Labels that cannot be read or applied; the message names the file, the pattern or table,
    the value and what was expected."""


def _short(items: Sequence[str], shown: int = 5) -> str:
    more = f" and {len(items) - shown} more" if len(items) > shown else ""
    return ", ".join(items[:shown]) + more


def _hint(value: str, known: Sequence[str]) -> str:
    close = difflib.get_close_matches(value, list(known), n=2, cutoff=0.6)
    return f" Did you mean {' or '.join(repr(c) for c in close)}?" if close else ""


# ------------------------------------------------------------------ presets
@functools.lru_cache(maxsize=1)
def _presets() -> dict[str, dict]:
    from motionzoo._io import load_yaml

    data = load_yaml(PRESETS_FILE.read_text(encoding="utf-8")) or {}
    presets = data.get("presets") or {}
    for name, entry in presets.items():
        if not isinstance(entry, Mapping) or not isinstance(entry.get("pattern"), str):
            raise LabelError(f"{PRESETS_FILE}: preset {name!r} has no pattern (the package's label "
                             f"presets are broken; reinstall motionzoo)")
    return {str(k): dict(v) for k, v in presets.items()}


def label_presets() -> list[str]:
    """Names ``labels=`` takes for a built-in preset, sorted.

    Example:
        >>> label_presets()
        ['bandai', 'bandai_2']
    """
    return sorted(_presets())


# ------------------------------------------------------------------ tables
def _row_key(file: str) -> str:
    """A table's ``file`` as compared: forward slashes, no leading ``./``."""
    key = str(file).strip().replace("\\", "/")
    while key.startswith("./"):
        key = key[2:]
    return key


def _label_value(value: Any, where: str, field: str) -> str:
    if isinstance(value, bool) or not isinstance(value, (str, int)):
        found = "nothing" if value is None else f"{type(value).__name__} {value!r}"
        raise LabelError(f"{where}: field {field!r}: expected a label (a string), found {found}")
    text = str(value).strip()
    if not text:
        raise LabelError(f"{where}: field {field!r} is empty; every file needs a label per field")
    return text


def _check_rows(rows: Sequence[tuple[str, Any, Mapping]], where: str,
                fields: Sequence[str] | None = None) -> tuple[tuple[str, ...], dict[str, dict[str, str]]]:
    """``[(row place, file, {field: label})]`` -> (fields, {key: {field: label}}), checked."""
    if not rows:
        raise LabelError(f"{where}: no rows; expected one row per file (file,FIELD,...)")
    table: dict[str, dict[str, str]] = {}
    place: dict[str, str] = {}
    for at, file, labels in rows:
        file = os.fspath(file) if isinstance(file, os.PathLike) else file
        if not isinstance(file, str) or not _row_key(file):
            raise LabelError(f"{where}: {at}: expected a file name, found {file!r}")
        if not isinstance(labels, Mapping):
            raise LabelError(f"{where}: {at} ({file}): expected a mapping of field: label, found "
                             f"{type(labels).__name__}")
        if fields is None:
            fields = tuple(str(f) for f in labels)
            if not fields:
                raise LabelError(f"{where}: {at} ({file}): no label fields; expected file,FIELD,...")
        missing = [f for f in fields if f not in labels]
        extra = [str(f) for f in labels if f not in fields]
        if missing or extra:
            raise LabelError(f"{where}: {at} ({file}): fields {sorted(map(str, labels))}, expected "
                             f"{list(fields)}" + (f" (missing {missing})" if missing else "")
                             + (f" (unexpected {extra})" if extra else ""))
        key = _row_key(file)
        if key in table:
            raise LabelError(f"{where}: file {file!r} is listed twice ({place[key]} and {at})")
        table[key] = {f: _label_value(labels[f], f"{where}: {at} ({file})", f) for f in fields}
        place[key] = at
    return tuple(fields), table


def _read_csv(text: str, where: str) -> tuple[tuple[str, ...], dict[str, dict[str, str]]]:
    lines = [(n, row) for n, row in enumerate(csv.reader(io.StringIO(text)), start=1)
             if any(cell.strip() for cell in row)]
    if not lines:
        raise LabelError(f"{where}: the file is empty; expected a header file,FIELD,... and a row "
                         f"per file")
    n0, header = lines[0]
    header = [h.strip() for h in header]
    if not header or header[0] != "file" or len(header) < 2 or not all(header[1:]):
        raise LabelError(f"{where}: line {n0}: expected the header file,FIELD,... (the first column "
                         f"'file', then one named column per label field), found {','.join(header)!r}")
    fields = header[1:]
    twice = sorted({f for f in fields if fields.count(f) > 1})
    if twice or "file" in fields:
        raise LabelError(f"{where}: line {n0}: column(s) {twice or ['file']} appear twice in the header")
    rows = []
    for n, row in lines[1:]:
        if len(row) != len(header):
            raise LabelError(f"{where}: line {n}: {len(row)} values, expected {len(header)} "
                             f"({','.join(header)})")
        rows.append((f"line {n}", row[0].strip(), dict(zip(fields, row[1:]))))
    return _check_rows(rows, where, fields)


def _json_rows(data: Any, where: str) -> list[tuple[str, Any, Mapping]]:
    if isinstance(data, Mapping):
        return [(f"entry {file!r}", file, labels) for file, labels in data.items()]
    if isinstance(data, list):
        rows = []
        for i, row in enumerate(data):
            if not isinstance(row, Mapping) or "file" not in row:
                raise LabelError(f"{where}: row {i}: expected an object with a 'file' key and one "
                                 f"key per label field, found {row!r}")
            rows.append((f"row {i}", row["file"], {k: v for k, v in row.items() if k != "file"}))
        return rows
    raise LabelError(f"{where}: expected {{file: {{field: label}}}} or a list of "
                     f"{{\"file\": ..., field: label}} rows, found {type(data).__name__}")


def _read_table(path: Path) -> tuple[tuple[str, ...], dict[str, dict[str, str]]]:
    where = f"labels table {path}"
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise LabelError(f"{where}: the file does not exist") from None
    except (OSError, UnicodeDecodeError) as err:
        raise LabelError(f"{where}: cannot read it ({err.__class__.__name__}: {err})") from None
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise LabelError(f"{where}: line {err.lineno}, column {err.colno}: {err.msg}") from None
        return _check_rows(_json_rows(data, where), where)
    return _read_csv(text, where)


# ------------------------------------------------------------------ the labels
class TakeLabels:
    """One or more label fields per take (file), from a file-name pattern or a table.

    Args:
        pattern: a regular expression searched in each file's name; its named groups are the
            fields (use unnamed groups for parts that are no label, such as a take number).
        table: instead of ``pattern``: the path of a CSV (``file,FIELD,...``) or JSON file, or a
            mapping ``{file: {field: label}}`` or list of ``{"file": ..., field: label}`` rows.
            A path is read when first needed, so a configuration whose table is gone still
            encodes and decodes.
        vocabularies: ``{field: [labels]}`` to fix the vocabularies (sorted here); default: learnt
            by :meth:`fit`.
        preset: the preset's name, when it is one (see :meth:`from_preset`); for messages and
            the configuration.
        mirror: ``{field: {label: label}}``, the labels a left/right mirror swaps (e.g.
            ``{"content": {"walk-left": "walk-right"}}``; one direction is enough). Labels not
            named keep their label when mirrored.

    Raises:
        LabelError: neither or both sources, a pattern that does not compile or has no named
            group, vocabularies whose fields differ from the source's, or a mirror that is not
            a one-to-one swap.

    Example:
        >>> labels = TakeLabels(r"(?P<subject>[0-9]+)_[0-9]+\\.bvh$").fit(["01_01.bvh", "07_02.bvh"])
        >>> labels.vocabularies, labels.encode("subject", "07")
        ({'subject': ['01', '07']}, 1)
    """

    def __init__(self, pattern: str | None = None, *, table: Any = None,
                 vocabularies: Mapping[str, Sequence[str]] | None = None,
                 preset: str | None = None,
                 mirror: Mapping[str, Mapping[str, str]] | None = None) -> None:
        if (pattern is None) == (table is None):
            raise LabelError("TakeLabels: give either pattern= (a regular expression over file "
                             "names) or table= (a CSV/JSON file or a mapping), not "
                             + ("both" if pattern is not None else "neither"))
        self.preset = None if preset is None else str(preset)
        self._regex: re.Pattern | None = None
        self._table_path: Path | None = None
        self._table: dict[str, dict[str, str]] | None = None
        self._fields: tuple[str, ...] | None = None
        self._names: dict[str, list[str]] | None = None
        if pattern is not None:
            if not isinstance(pattern, str):
                raise LabelError(f"TakeLabels: pattern must be a string, found {type(pattern).__name__}")
            try:
                self._regex = re.compile(pattern)
            except re.error as err:
                raise LabelError(f"labels pattern {pattern!r} does not compile: {err}") from None
            groups = sorted(self._regex.groupindex.items(), key=lambda kv: kv[1])
            if not groups:
                raise LabelError(f"labels pattern {pattern!r} has no named group; name each field "
                                 f"with (?P<field>...)")
            self._fields = tuple(name for name, _ in groups)
        elif isinstance(table, (str, os.PathLike)):
            self._table_path = Path(table)
        else:
            rows = _json_rows(table, "labels table") if isinstance(table, (Mapping, list)) else None
            if rows is None:
                raise LabelError(f"TakeLabels: table must be a CSV/JSON path, a mapping or a list "
                                 f"of rows, found {type(table).__name__}")
            self._fields, self._table = _check_rows(rows, "labels table (given inline)")
        self._vocab: dict[str, list[str]] | None = None
        self._index: dict[str, dict[str, int]] = {}
        if vocabularies is not None:
            self._set_vocabularies(vocabularies, check_fields=self._fields is not None)
        self._mirror = _check_mirror(mirror, self.source)

    # ------------------------------------------------------------ construction
    @classmethod
    def from_preset(cls, name: str) -> "TakeLabels":
        """A built-in preset (:func:`label_presets`), with its fixed vocabularies.

        Raises:
            LabelError: an unknown name (the message lists the presets).

        Example:
            >>> TakeLabels.from_preset("bandai").n_labels
            {'content': 16, 'style': 15}
        """
        presets = _presets()
        if name not in presets:
            raise LabelError(f"unknown labels preset {name!r}.{_hint(str(name), list(presets))} "
                             f"Known presets: {', '.join(sorted(presets))}")
        entry = presets[name]
        return cls(entry["pattern"], vocabularies=entry.get("vocabularies"), preset=name,
                   mirror=entry.get("mirror"))

    def get_config(self) -> dict[str, Any]:
        """What rebuilds these labels (JSON-serialisable): the source and the vocabularies, and
        ``mirror`` (both directions) when labels swap under a mirror.

        Example:
            >>> cfg = TakeLabels.from_preset("bandai").get_config()
            >>> sorted(cfg), TakeLabels.from_config(cfg).get_config() == cfg
            (['mirror', 'pattern', 'preset', 'table', 'vocabularies'], True)
            >>> cfg["mirror"]
            {'content': {'walk-left': 'walk-right', 'walk-right': 'walk-left'}}
        """
        if self._table_path is not None:
            table: Any = str(self._table_path)
        elif self._table is not None:
            table = {k: dict(v) for k, v in self._table.items()}
        else:
            table = None
        vocab = None if self._vocab is None else {f: list(v) for f, v in self._vocab.items()}
        config = {"preset": self.preset,
                  "pattern": None if self._regex is None else self._regex.pattern, "table": table,
                  "vocabularies": vocab}
        if self._mirror:   # absent when nothing swaps: configs recorded before it read the same
            config["mirror"] = {f: dict(m) for f, m in self._mirror.items()}
        return config

    @classmethod
    def from_config(cls, config: Mapping[str, Any]) -> "TakeLabels":
        """The labels :meth:`get_config` describes; ``{"preset": NAME}`` alone is the preset
        (with the preset's mirror unless the config gives ``mirror``).

        Raises:
            LabelError: unknown keys, or a config that names no source.
        """
        if not isinstance(config, Mapping):
            raise LabelError(f"labels config must be a mapping, found {type(config).__name__}")
        unknown = sorted(set(map(str, config)) - set(_CONFIG_KEYS))
        if unknown:
            raise LabelError(f"labels config: unknown key(s) {unknown}; expected {list(_CONFIG_KEYS)}")
        if config.get("pattern") is None and config.get("table") is None:
            if config.get("preset") is None:
                raise LabelError("labels config names no source: expected preset, pattern or table")
            made = cls.from_preset(config["preset"])
            if config.get("vocabularies") is not None:
                made._set_vocabularies(config["vocabularies"])
            if "mirror" in config:
                made._mirror = _check_mirror(config["mirror"], made.source)
            return made
        return cls(config.get("pattern"), table=config.get("table"),
                   vocabularies=config.get("vocabularies"), preset=config.get("preset"),
                   mirror=config.get("mirror"))

    # ------------------------------------------------------------ properties
    @property
    def kind(self) -> str:
        """``"pattern"`` or ``"table"``."""
        return "pattern" if self._regex is not None else "table"

    @property
    def pattern(self) -> str | None:
        """The regular expression, or None for a table."""
        return None if self._regex is None else self._regex.pattern

    @property
    def source(self) -> str:
        """The pattern or table as messages name it."""
        if self._regex is not None:
            return f"labels pattern {self._regex.pattern!r}" + (
                f" (preset {self.preset!r})" if self.preset else "")
        if self._table_path is not None:
            return f"labels table {self._table_path}"
        return "labels table (given inline)"

    @property
    def fields(self) -> tuple[str, ...]:
        """The label fields, in the pattern's group order or the table's column order."""
        if self._fields is None:
            if self._vocab is not None and self._table is None and self._table_path is not None \
                    and not self._table_path.is_file():
                return tuple(self._vocab)   # the table is gone: its fields live on in the vocabularies
            self._load()
        assert self._fields is not None
        return self._fields

    @property
    def fitted(self) -> bool:
        """Whether the vocabularies are known (fixed, fitted or from a configuration)."""
        return self._vocab is not None

    @property
    def vocabularies(self) -> dict[str, list[str]]:
        """``{field: labels}``, each sorted: a label's id is its index (copies)."""
        return {f: list(v) for f, v in self._need_vocab().items()}

    @property
    def n_labels(self) -> dict[str, int]:
        """``{field: number of labels}``."""
        return {f: len(v) for f, v in self._need_vocab().items()}

    # ------------------------------------------------------------ fitting
    def fit(self, files: Sequence[Any] | None = None) -> "TakeLabels":
        """Learn the vocabularies: every label the ``files`` have (a table without ``files``:
        every label of its rows). Replaces fixed ones. Returns ``self``.

        Raises:
            LabelError: a pattern without files, or a file the source does not label.
        """
        if files is None:
            if self._regex is not None:
                raise LabelError(f"{self.source}: fit needs the files to learn the labels from")
            self._load()
            assert self._table is not None
            per_file = list(self._table.values())
        else:
            per_file = [self._raw_labels(f) for f in files]
            if not per_file:
                raise LabelError(f"{self.source}: fit got no files")
        self._set_vocabularies({f: [row[f] for row in per_file] for f in self.fields})
        return self

    def _set_vocabularies(self, vocabularies: Mapping[str, Sequence[str]], check_fields: bool = True) -> None:
        if not isinstance(vocabularies, Mapping):
            raise LabelError(f"{self.source}: vocabularies must be a mapping of field: [labels], found "
                             f"{type(vocabularies).__name__}")
        vocab: dict[str, list[str]] = {}
        for field, labels in vocabularies.items():
            if isinstance(labels, str) or not isinstance(labels, Sequence) or not labels:
                raise LabelError(f"{self.source}: vocabulary of {field!r}: expected a non-empty list "
                                 f"of labels, found {labels!r}")
            vocab[str(field)] = sorted({_label_value(v, f"{self.source}: vocabularies", str(field))
                                        for v in labels})
        if check_fields and tuple(vocab) != self.fields:
            if set(vocab) != set(self.fields):
                raise LabelError(f"{self.source}: vocabularies for fields {list(vocab)}, expected "
                                 f"the fields {list(self.fields)}")
            vocab = {f: vocab[f] for f in self.fields}
        self._vocab = vocab
        self._index = {f: {label: i for i, label in enumerate(v)} for f, v in vocab.items()}

    def _need_vocab(self) -> dict[str, list[str]]:
        if self._vocab is None:
            raise LabelError(f"{self.source}: the vocabularies are not known yet; call fit(files) "
                             f"(a MotionSequence does it on the files it reads)")
        return self._vocab

    def _load(self) -> None:
        if self._table is None and self._table_path is not None:
            fields, self._table = _read_table(self._table_path)
            if self._vocab is not None and set(self._vocab) != set(fields):
                raise LabelError(f"{self.source}: fields {list(fields)}, but the vocabularies are for "
                                 f"{list(self._vocab)}")
            self._fields = fields

    def _by_name(self) -> dict[str, list[str]]:
        """The table's keys by file name (built once), so lookups do not scan every row."""
        if self._names is None:
            self._names = {}
            for key in self._table or {}:
                self._names.setdefault(PurePosixPath(key).name, []).append(key)
        return self._names

    # ------------------------------------------------------------ labelling
    def _raw_labels(self, file: Any) -> dict[str, str]:
        """``{field: label}`` of one file, not checked against the vocabularies."""
        path = str(file)
        name = PurePosixPath(path.replace("\\", "/")).name
        if self._regex is not None:
            m = self._regex.search(name)
            if m is None:
                raise LabelError(f"{path}: the file name {name!r} does not match the {self.source}")
            out = {}
            for field in self.fields:
                value = m.group(field)
                if not value:
                    raise LabelError(f"{path}: group {field!r} of the {self.source} matched nothing "
                                     f"in the file name {name!r}")
                out[field] = value
            return out
        self._load()
        assert self._table is not None
        row = self._table.get(_row_key(path))
        if row is None:   # the most specific row whose file ends this path
            parts = PurePosixPath(_row_key(path)).parts
            best = 0
            for key in self._by_name().get(name, ()):
                kp = PurePosixPath(key).parts
                if len(kp) > best and tuple(parts[-len(kp):]) == kp:
                    row, best = self._table[key], len(kp)
        if row is None:
            listed = list(self._table)
            raise LabelError(f"{path}: not in the {self.source} ({len(listed)} files listed, e.g. "
                             f"{_short(listed, 3)}); add a row for it")
        return dict(row)

    def labels_for(self, file: Any) -> dict[str, str]:
        """``{field: label}`` of one file (a path or name), checked against the vocabularies when
        they are known.

        Raises:
            LabelError: the file name does not match the pattern / the file is not in the table
                (naming the file and the pattern or table), or a label outside the vocabulary.
        """
        labels = self._raw_labels(file)
        if self._vocab is not None:
            for field, value in labels.items():
                self._encode_one(field, value, where=f" (file {file})")
        return labels

    def file_ids(self, files: Sequence[Any]) -> dict[str, np.ndarray]:
        """``{field: (n_files,) int64 label ids}`` of ``files``, in their order.

        Example:
            >>> ids = TakeLabels.from_preset("bandai").file_ids(
            ...     ["dataset-1_run_old_001.bvh", "dataset-1_bow_normal_001.bvh"])
            >>> {f: v.tolist() for f, v in ids.items()}
            {'content': [10, 0], 'style': [11, 9]}
        """
        self._need_vocab()
        per_file = [self.labels_for(f) for f in files]   # per take, never per frame
        return {field: np.array([self._index[field][row[field]] for row in per_file], dtype=np.int64)
                for field in self.fields}

    # ------------------------------------------------------------ ids
    def _field(self, field: str) -> dict[str, int]:
        vocab = self._need_vocab()
        if field not in vocab:
            raise LabelError(f"unknown label field {field!r}.{_hint(str(field), list(vocab))} "
                             f"The fields are: {', '.join(vocab)}")
        return self._index[field]

    def _encode_one(self, field: str, value: Any, where: str = "") -> int:
        index = self._field(field)
        i = index.get(value) if isinstance(value, str) else None
        if i is None:
            known = self._vocab[field]   # type: ignore[index]
            raise LabelError(f"unknown {field} label {value!r}{where}.{_hint(str(value), known)} "
                             f"The known {field} labels: {', '.join(known)}")
        return i

    def encode(self, field: str, values: str | Sequence[str]) -> Any:
        """Label ids: an int for one label, an (n,) int64 array for a sequence of labels.

        Raises:
            LabelError: an unknown field or label (naming it and the known ones).
        """
        if isinstance(values, str):
            return self._encode_one(field, values)
        return np.array([self._encode_one(field, v) for v in values], dtype=np.int64)

    def decode(self, field: str, ids: Any) -> Any:
        """Labels of ids: a str for one id, a list of str for a sequence or array of ids.

        Raises:
            LabelError: an unknown field or an id out of range.
        """
        self._field(field)
        vocab = self._vocab[field]   # type: ignore[index]
        scalar = np.ndim(ids) == 0
        arr = np.atleast_1d(np.asarray(ids))
        if arr.size and not np.issubdtype(arr.dtype, np.integer):
            raise LabelError(f"{field} label ids must be integers, found {arr.dtype} {ids!r}")
        bad = arr[(arr < 0) | (arr >= len(vocab))]
        if bad.size:
            raise LabelError(f"{field} label id {int(bad[0])} is out of range: expected 0 to "
                             f"{len(vocab) - 1} ({len(vocab)} {field} labels)")
        out = [vocab[int(i)] for i in arr.reshape(-1)]
        return out[0] if scalar else out

    # ------------------------------------------------------------ mirror
    @property
    def mirror(self) -> dict[str, dict[str, str]]:
        """``{field: {label: mirrored label}}``, both directions; fields that swap nothing are
        absent (a copy)."""
        return {f: dict(m) for f, m in self._mirror.items()}

    def mirror_ids(self, field: str) -> np.ndarray:
        """The label id a left/right mirror gives each id of ``field``: ``(n_labels,)`` int64,
        ``out[i]`` the id of label ``i`` mirrored (``i`` itself for labels that do not swap).
        Index it with ids: ``labels.mirror_ids("content")[ids]``.

        Raises:
            LabelError: an unknown field, or a mirror label outside the field's vocabulary.

        Example:
            >>> labels = TakeLabels.from_preset("bandai")
            >>> m = labels.mirror_ids("content")
            >>> labels.decode("content", m[labels.encode("content", ["walk-left", "run"])])
            ['walk-right', 'run']
            >>> bool((labels.mirror_ids("style") == np.arange(15)).all())
            True
        """
        index = self._field(field)
        out = np.arange(len(index), dtype=np.int64)
        for label, other in self._mirror.get(field, {}).items():
            missing = [x for x in (label, other) if x not in index]
            if missing:
                raise LabelError(f"{self.source}: mirror of {field!r} swaps {label!r} and {other!r}, "
                                 f"but {missing[0]!r} is not a {field} label; the known {field} "
                                 f"labels: {', '.join(self._vocab[field])}")   # type: ignore[index]
            out[index[label]] = index[other]
        return out

    def __repr__(self) -> str:
        what = f"preset={self.preset!r}" if self.preset else (
            f"pattern={self.pattern!r}" if self._regex is not None else
            f"table={str(self._table_path) if self._table_path is not None else '<inline>'}")
        sizes = ", ".join(f"{f}: {n}" for f, n in self.n_labels.items()) if self.fitted else "not fitted"
        return f"TakeLabels({what}; {sizes})"


def _check_mirror(mirror: Any, where: str) -> dict[str, dict[str, str]]:
    """``{field: {label: label}}`` completed both ways and checked one-to-one (None: {})."""
    if mirror is None:
        return {}
    if not isinstance(mirror, Mapping):
        raise LabelError(f"{where}: mirror must be a mapping {{field: {{label: label}}}}, found "
                         f"{type(mirror).__name__}")
    out: dict[str, dict[str, str]] = {}
    for field, pairs in mirror.items():
        if not isinstance(pairs, Mapping):
            raise LabelError(f"{where}: mirror of {field!r}: expected a mapping {{label: label}}, "
                             f"found {pairs!r}")
        swap: dict[str, str] = {}
        for a, b in pairs.items():
            a, b = (_label_value(v, f"{where}: mirror", str(field)) for v in (a, b))
            for x, y in ((a, b), (b, a)):
                if swap.get(x, y) != y:
                    raise LabelError(f"{where}: mirror of {field!r} maps {x!r} to both "
                                     f"{swap[x]!r} and {y!r}; a mirror swaps pairs of labels")
                swap[x] = y
        if any(a != b for a, b in swap.items()):
            out[str(field)] = dict(sorted((a, b) for a, b in swap.items() if a != b))
    return out


def resolve_labels(spec: Any) -> TakeLabels | None:
    """A :class:`TakeLabels` from what ``labels=`` accepts.

    Args:
        spec: None (no labels); a TakeLabels (returned as is); a preset's name
            (:func:`label_presets`); the path of a CSV or JSON table; or a configuration
            mapping (:meth:`TakeLabels.get_config`'s keys, e.g. ``{"pattern": "..."}`` as a zoo
            entry's YAML would write it).

    Raises:
        LabelError: an unknown preset, a missing file, or a bad configuration.

    Example:
        >>> resolve_labels("bandai").preset
        'bandai'
        >>> resolve_labels({"pattern": "(?P<take>[0-9]+)"}).fields
        ('take',)
    """
    if spec is None or isinstance(spec, TakeLabels):
        return spec
    if isinstance(spec, Mapping):
        return TakeLabels.from_config(spec)
    if isinstance(spec, (str, os.PathLike)):
        text = str(spec)
        if text in _presets():
            return TakeLabels.from_preset(text)
        path = Path(text)
        if path.suffix.lower() in (".csv", ".json") or path.exists():
            if not path.is_file():
                raise LabelError(f"labels table {path}: the file does not exist")
            return TakeLabels(table=path)
        raise LabelError(f"unknown labels {text!r}.{_hint(text, list(_presets()))} Expected a preset "
                         f"({', '.join(label_presets())}), a CSV/JSON table (file,FIELD,...), or "
                         f"{{'pattern': REGEX}}")
    raise LabelError(f"labels must be a preset's name, a CSV/JSON path, a mapping or a TakeLabels; "
                     f"found {type(spec).__name__}")
