"""Fetch a registered corpus into a local directory of BVH files (keras.datasets style).

Every file goes through ``keras.utils.get_file`` (download, progress bar, sha256 check) under a
temporary name, and is renamed into place only once complete and verified, so an interrupted or
corrupt download never leaves a file that looks finished: the next call downloads what is
missing and keeps what is there. Archives are extracted into a temporary folder renamed into
place when complete. A marker written last records that a corpus is complete, so later calls
return at once.

The cache root is ``cache_dir`` when given, else ``$MOTIONZOO_DATA``, else ``~/.keras/datasets``;
each corpus lives in ``<root>/<name>/`` (:func:`dataset_path`).

Offline, place the registry's files there by hand (the error of a failed download names the
folder and the files): ``load`` checks each against its pinned sha256 and downloads nothing
that is already there. A file already in the folder whose checksum fails is never deleted:
``load`` and :func:`verify` raise :class:`ChecksumError` naming it, the expected and the found
hash, and only ``repair=True`` moves it aside (``<file>.bad-<sha256 prefix>``) to download it
again.

Example:
    >>> from motionzoo.data.download import load
    >>> path = load("bandai_namco_1", accept_licence=True)      # doctest: +SKIP
    >>> len(sorted(path.rglob("*.bvh")))                        # doctest: +SKIP
    174
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import re
import shutil
import socket
import tarfile
import urllib.request
import warnings
import zipfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any, Iterator

from motionzoo._progress import resolve_verbose
from motionzoo.data.corpora import Corpus, DatasetError, RemoteFile, get_corpus

ENV_DATA = "MOTIONZOO_DATA"
ENV_ACCEPT = "MOTIONZOO_ACCEPT_LICENCES"
ENV_TIMEOUT = "MOTIONZOO_DOWNLOAD_TIMEOUT"
MARKER = ".motionzoo-complete.json"
#: Seconds a download may wait to connect or for its next bytes (``timeout=``, or
#: ``$MOTIONZOO_DOWNLOAD_TIMEOUT``).
DEFAULT_TIMEOUT = 30.0
_ARCHIVE_SUFFIXES = (".tar.gz", ".tar.bz2", ".tar.xz", ".tgz", ".tar", ".zip")


class LicenceNotAcceptedError(DatasetError, PermissionError):
    """The corpus's licence restricts use and was not accepted (the message says how to accept)."""


class UnverifiedDatasetError(DatasetError):
    """The corpus has no pinned checksums and ``allow_unverified=True`` was not given."""


class ChecksumError(DatasetError):
    """A file's sha256 is not the pinned one.

    A download that fails its check is not kept; a file already in the corpus's folder (placed
    by hand, or changed since) is kept as it is unless ``repair=True`` moves it aside.

    Attributes:
        path: the file (in the cache folder, or the registry path of a failed download).
        expected, found: the pinned and the actual sha256.
    """

    def __init__(self, message: str, *, path: Any = None, expected: str | None = None,
                 found: str | None = None) -> None:
        super().__init__(message)
        self.path, self.expected, self.found = path, expected, found


class DownloadError(DatasetError, OSError):
    """A download failed (network, HTTP status, connection closed early); nothing partial is kept."""


def default_data_dir() -> Path:
    """``$MOTIONZOO_DATA`` if set, else ``~/.keras/datasets`` (where ``keras.datasets`` caches)."""
    env = os.environ.get(ENV_DATA)
    return Path(env).expanduser() if env else Path.home() / ".keras" / "datasets"


def accepted_licences() -> set[str]:
    """Corpus names listed in ``$MOTIONZOO_ACCEPT_LICENCES`` (separated by commas or spaces)."""
    raw = os.environ.get(ENV_ACCEPT, "")
    return {n.strip().lower().replace("-", "_") for n in re.split(r"[,\s]+", raw) if n.strip()}


def sha256_file(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    """sha256 hex digest of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(chunk), b""):
            h.update(block)
    return h.hexdigest()


def _fingerprint(corpus: Corpus) -> str:
    rows = [[f.url, f.path, f.sha256, f.size, f.extract] for f in corpus.files]
    return hashlib.sha256(json.dumps(rows).encode()).hexdigest()


def _extract_dir(dest: Path) -> Path:
    name = dest.name
    for suffix in _ARCHIVE_SUFFIXES:
        if name.lower().endswith(suffix):
            return dest.with_name(name[: -len(suffix)])
    return dest.with_name(name + "_extracted")


def _is_complete(target: Path, corpus: Corpus) -> bool:
    """True when the marker matches this registry entry and every file is still there."""
    try:
        marker = json.loads((target / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    if marker.get("fingerprint") != _fingerprint(corpus):
        return False
    for f in corpus.files:
        dest = _destination(target, f)
        if not dest.is_file() or (f.size is not None and dest.stat().st_size != f.size):
            return False
        if f.extract and not _extract_dir(dest).is_dir():
            return False
    return True


@contextlib.contextmanager
def _keras_output(enabled: bool) -> Iterator[None]:
    """Let ``keras.utils.get_file`` print its messages and progress bar, or silence them."""
    from keras import config

    before = config.is_interactive_logging_enabled()
    if not enabled:
        config.disable_interactive_logging()
    try:
        yield
    finally:
        if before and not enabled:
            config.enable_interactive_logging()


def dataset_path(name: str, cache_dir: str | os.PathLike | None = None) -> Path:
    """The folder :func:`load` keeps corpus ``name`` in (and where to place its files by hand).

    Example:
        >>> dataset_path("cmu", cache_dir="/data").as_posix()
        '/data/cmu'
    """
    root = Path(cache_dir).expanduser() if cache_dir is not None else default_data_dir()
    return root / get_corpus(name).name


def _aside(dest: Path, found: str) -> Path:
    return dest.with_name(f"{dest.name}.bad-{found[:12]}")


def _placed_mismatch(corpus: Corpus, f: RemoteFile, dest: Path, found: str) -> ChecksumError:
    size = dest.stat().st_size
    return ChecksumError(
        f"{dest}: sha256 {found} ({size} bytes) is not the pinned {f.sha256}"
        f"{f' ({f.size} bytes)' if f.size is not None else ''} of {corpus.name}'s {f.path}. The "
        f"file was kept as it is: if you placed it by hand, it is another file or version (the "
        f"registry's comes from {f.url}). To move it aside to {_aside(dest, found).name} and "
        f"download it again, pass repair=True (motionzoo datasets verify {corpus.name} --repair, "
        f"then load again)", path=dest, expected=f.sha256, found=found)


def _check_placed(corpus: Corpus, f: RemoteFile, dest: Path, repair: bool) -> bool:
    """True when ``dest`` holds ``f``'s bytes (or ``f`` has no checksum); a file that fails
    the check raises ChecksumError, or with ``repair`` is moved aside (False: fetch it)."""
    if not dest.is_file():
        return False
    if f.sha256 is None:
        return True
    found = sha256_file(dest)
    if found == f.sha256:
        return True
    if not repair:
        raise _placed_mismatch(corpus, f, dest, found)
    os.replace(dest, _aside(dest, found))
    return False


def _causes(error: BaseException) -> Iterator[BaseException]:
    """``error`` and what it wraps: its cause or context, and a URLError's exception reason."""
    seen: set[int] = set()
    e: Any = error
    while isinstance(e, BaseException) and id(e) not in seen:
        seen.add(id(e))
        yield e
        reason = getattr(e, "reason", None)
        e = reason if isinstance(reason, BaseException) else (e.__cause__ or e.__context__)


def _network_reason(error: BaseException, timeout: float) -> str:
    """What went wrong, said plainly: a stall, an oversized response, or the error itself."""
    causes = list(_causes(error))
    for e in causes:
        if isinstance(e, _TooLarge):
            return str(e)
    if any(isinstance(e, TimeoutError) or "timed out" in str(e) for e in causes):
        return (f"no data for {timeout:g} s (the connection timed out; pass timeout= or set "
                f"${ENV_TIMEOUT} to wait longer)")
    return str(error)


class _TooLarge(OSError):
    """A response longer than the registered size (raised inside the download)."""


class _Capped(urllib.request.BaseHandler):
    """Counts a response's bytes and stops it at the registered size: a server that sends 30 MB
    for a 568 KB file is refused from its Content-Length, or at the first byte past the size."""

    handler_order = 1000   # after the default handlers: sees the final response

    def __init__(self, limit: int | None) -> None:
        self.limit, self.received = limit, 0

    def http_response(self, request: Any, response: Any) -> Any:
        length = response.headers.get("Content-Length")
        if self.limit is not None and length is not None and length.isdigit() \
                and int(length) > self.limit:
            response.close()
            raise _TooLarge(f"the server announced {int(length):,} bytes (Content-Length) for a file "
                            f"registered at {self.limit:,}")
        # read1: what has arrived (at most amt), so the bytes received are counted as they come
        read = getattr(response, "read1", response.read)

        def counted(amt: int | None = None) -> bytes:
            amt = 1 << 16 if amt is None or amt < 0 else amt
            if self.limit is not None:   # never read far past the registered size
                amt = min(amt, self.limit + 1 - self.received)
            block = read(amt)
            self.received += len(block)
            if self.limit is not None and self.received > self.limit:
                raise _TooLarge(f"the server sent more than the registered {self.limit:,} bytes")
            return block

        response.read = counted
        return response

    https_response = http_response


@contextlib.contextmanager
def _network_limits(timeout: float, limit: int | None) -> Iterator[_Capped]:
    """While ``keras.utils.get_file`` downloads: connect and read time out after ``timeout``
    seconds (a server that accepts and then stalls), and no more than ``limit`` bytes are read.
    get_file opens URLs through urllib's global opener and the default socket timeout, so both
    are set here and restored after."""
    capped = _Capped(limit)
    before_timeout = socket.getdefaulttimeout()
    before_opener = urllib.request._opener   # no public getter; restored below
    socket.setdefaulttimeout(timeout)
    urllib.request.install_opener(urllib.request.build_opener(capped))
    try:
        yield capped
    finally:
        socket.setdefaulttimeout(before_timeout)
        urllib.request.install_opener(before_opener)


def _env_number(name: str, default: float) -> Any:
    text = os.environ.get(name)
    if not text:
        return default
    try:
        return float(text)
    except ValueError:
        return text   # refused by _check_timeout, naming the value


def _check_timeout(timeout: Any) -> float:
    number = timeout if isinstance(timeout, (int, float)) and not isinstance(timeout, bool) else -1
    if not (math.isfinite(number) and number > 0):
        raise ValueError(f"load: timeout must be a positive number of seconds, found {timeout!r}")
    return float(number)


def _fetch(f: RemoteFile, dest: Path, corpus: Corpus | None = None, repair: bool = False,
           timeout: float = DEFAULT_TIMEOUT) -> bool:
    """Make ``dest`` hold ``f``'s verified bytes; True when it was downloaded now."""
    import keras

    if corpus is not None and _check_placed(corpus, f, dest, repair):
        return False
    dest.parent.mkdir(parents=True, exist_ok=True)
    part = dest.with_name(f".{dest.name}.{os.getpid()}.part")
    capped = None
    try:
        with _network_limits(timeout, f.size) as capped:
            got = keras.utils.get_file(fname=part.name, origin=f.url, file_hash=f.sha256,
                                       hash_algorithm="sha256", cache_dir=str(dest.parent),
                                       cache_subdir=str(dest.parent), force_download=True)
    except BaseException as e:
        found = sha256_file(part) if part.is_file() else None
        found_size = part.stat().st_size if part.is_file() else None
        received = capped.received if capped is not None else (found_size or 0)
        reason = _network_reason(e, timeout)
        with contextlib.suppress(OSError):
            part.unlink()
        if isinstance(e, (KeyboardInterrupt, SystemExit)):
            raise
        if found is not None and f.sha256 is not None and found != f.sha256:
            raise ChecksumError(
                f"{f.path}: sha256 mismatch for the download from {f.url}: expected {f.sha256}"
                f"{f' ({f.size} bytes)' if f.size is not None else ''}, found {found} "
                f"({found_size} bytes). The file was not kept in the cache ({dest.parent}); the "
                "source may have changed or the download was corrupted.", path=f.path,
                expected=f.sha256, found=found) from None
        raise DownloadError(f"{f.path}: download from {f.url} failed after {received:,} bytes"
                            f"{f' of {f.size:,}' if f.size is not None else ''}: {reason}. Nothing "
                            "partial was kept; call load() again to retry (files already complete "
                            "are kept)."
                            + (_by_hand(corpus, _corpus_folder(dest, f)) if corpus is not None
                               else "")) from e
    os.replace(got, dest)
    return True


def _corpus_folder(dest: Path, f: RemoteFile) -> Path:
    for _ in PurePosixPath(f.path).parts:
        dest = dest.parent
    return dest


def _by_hand(corpus: Corpus, root: Path) -> str:
    """Where and what to place by hand when downloads cannot be made (offline)."""
    missing = [f.path for f in corpus.files if not (root / f.path).is_file()]
    shown = ", ".join(missing[:8]) + (f", ... ({len(missing) - 8} more: motionzoo datasets verify "
                                      f"{corpus.name} lists them all)" if len(missing) > 8 else "")
    return (f" Offline? Place the {len(missing)} missing file(s) of {len(corpus.files)} by hand in "
            f"{root}: {shown}; each is checked against its pinned sha256 and nothing already there "
            f"is downloaded again")


def _destination(folder: Path, f: RemoteFile) -> Path:
    """Where ``f`` goes in the corpus folder; a registry path that leaves it is refused."""
    rel = PurePosixPath(str(f.path).replace("\\", "/"))
    if not str(f.path) or rel.is_absolute() or ".." in rel.parts or Path(f.path).is_absolute():
        raise DatasetError(f"registry entry {f.url}: path {f.path!r} would be written outside the "
                           f"corpus folder {folder}; expected a relative path inside it")
    return folder / rel


def _extract_or_set_aside(dest: Path, f: RemoteFile) -> None:
    """Extract an archive; an unverified download that is no archive (an HTML error page saved
    as .zip, say) is moved aside, so the next load downloads it again instead of failing on it."""
    try:
        _extract(dest, _extract_dir(dest))
    except DatasetError as error:
        if f.sha256 is not None:
            raise   # the pinned bytes themselves: nothing to retry
        aside = _aside(dest, sha256_file(dest))
        os.replace(dest, aside)
        raise DatasetError(f"{error}. It was downloaded without a pinned checksum and is no archive "
                           f"(an HTML error page?), so it was moved aside to {aside.name}; call "
                           f"load() again to download it again, or place the real archive at "
                           f"{dest} by hand") from None


def _safe_members(names: list[str], archive: Path) -> None:
    for n in names:
        p = PurePosixPath(n.replace("\\", "/"))
        if p.is_absolute() or ".." in p.parts:
            raise DatasetError(f"{archive}: member {n!r} would be written outside the extraction "
                               "folder; expected relative paths only")


def _extract(archive: Path, out: Path) -> None:
    """Extract ``archive`` into ``out`` through a temporary folder renamed when complete."""
    tmp = out.with_name(f".{out.name}.{os.getpid()}.extracting")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        if zipfile.is_zipfile(archive):
            with zipfile.ZipFile(archive) as z:
                _safe_members(z.namelist(), archive)
                z.extractall(tmp)
        elif tarfile.is_tarfile(archive):
            with tarfile.open(archive) as t:
                _safe_members(t.getnames(), archive)
                if hasattr(tarfile, "data_filter"):
                    t.extractall(tmp, filter="data")
                else:  # pragma: no cover - Python without extraction filters
                    t.extractall(tmp)
        else:
            with open(archive, "rb") as fh:
                head = fh.read(8)
            raise DatasetError(f"{archive}: expected a zip or tar archive; found neither "
                               f"(first bytes {head!r})")
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _check_licence(corpus: Corpus, accept_licence: bool) -> None:
    if not corpus.requires_acceptance or accept_licence or corpus.name in accepted_licences():
        return
    raise LicenceNotAcceptedError(
        f"dataset {corpus.name!r} is licensed {corpus.licence} ({corpus.licence_url}), which "
        f"restricts its use (e.g. non-commercial only). Read the licence, then accept it with "
        f"motionzoo.datasets.load({corpus.name!r}, accept_licence=True), or list the name in the "
        f"environment variable {ENV_ACCEPT} (e.g. {ENV_ACCEPT}={corpus.name}). "
        f"Credit: {corpus.citation}")


def load(name: str, *, cache_dir: str | os.PathLike | None = None, accept_licence: bool = False,
         allow_unverified: bool = False, verbose: bool | str = "auto", repair: bool = False,
         timeout: float | None = None) -> Path:
    """Download (once) and return the local directory of a registered corpus's BVH files.

    Args:
        name: a name from :func:`motionzoo.datasets.list_datasets` (e.g. ``"bandai_namco_1"``).
        cache_dir: the cache root; default ``$MOTIONZOO_DATA``, else ``~/.keras/datasets``.
            The corpus goes into ``<cache_dir>/<name>/``.
        accept_licence: accept a licence that restricts use (the Bandai-Namco corpora and
            LAFAN1 are non-commercial). ``$MOTIONZOO_ACCEPT_LICENCES`` listing the name does
            the same.
        allow_unverified: load a corpus that has no pinned checksums (``verified=False`` in the
            registry); it warns, giving the sha256 of what was downloaded.
        verbose: ``"auto"``, 1 or True: what is downloaded and a progress bar (one line when
            stdout is not a terminal); 2: what and one line; 0 or False: silent.
        timeout: seconds a download may wait to connect or for its next bytes before it fails
            with DownloadError (default ``$MOTIONZOO_DOWNLOAD_TIMEOUT``, else 30).
        repair: move a file in the folder whose sha256 is not the pinned one aside
            (``<file>.bad-<sha256 prefix>``) and download it again. Default: raise
            ChecksumError and keep the file as it is.

    Files already in the folder (downloaded before, or placed there by hand when offline) are
    checked against their pinned sha256 and not downloaded again.

    Returns:
        The corpus's directory; BVH files lie in it or in folders below (``rglob("*.bvh")``),
        ready for :class:`motionzoo.MotionSequence` or :func:`motionzoo.split`.

    Raises:
        UnknownDatasetError: the name is not registered (close names are suggested).
        LicenceNotAcceptedError: the licence must be accepted first (the message says how).
        UnverifiedDatasetError: no pinned checksums and ``allow_unverified`` is False.
        ChecksumError: a download's sha256 differs from the pinned one (nothing is kept), or a
            file in the folder fails its check (kept, unless ``repair``).
        DownloadError: a download failed or was cut short (nothing partial is kept); offline,
            the message names the folder and the files to place there by hand.

    Example:
        >>> import motionzoo
        >>> path = motionzoo.datasets.load("bandai_namco_1", accept_licence=True)  # doctest: +SKIP
        >>> train, val, test = motionzoo.split(path, val=0.1, test=0.1, window=60)  # doctest: +SKIP
    """
    corpus = get_corpus(name)
    timeout = _check_timeout(timeout if timeout is not None
                             else _env_number(ENV_TIMEOUT, DEFAULT_TIMEOUT))
    _check_licence(corpus, accept_licence)
    if not corpus.verified and not allow_unverified:
        raise UnverifiedDatasetError(
            f"dataset {corpus.name!r} has no pinned checksums, so a download cannot be verified: "
            f"{corpus.note} Pass allow_unverified=True to load it anyway.")
    target = dataset_path(corpus.name, cache_dir)
    if _is_complete(target, corpus):
        _warn_unverified(corpus, target)
        return target
    level = resolve_verbose(verbose, what="load: verbose")   # "auto": as 1
    show = level > 0
    target.mkdir(parents=True, exist_ok=True)
    many = len(corpus.files) > 1
    bar = None
    if show:
        size = corpus.size
        print(f"motionzoo: {corpus.name} ({corpus.licence}) into {target}: {len(corpus.files)} "
              f"file(s){f', {size / 2**20:,.1f} MiB' if size else ''}; already complete files are kept.")
        if many:
            from keras.utils import Progbar

            bar = Progbar(len(corpus.files), verbose=level, unit_name="file")
    found: dict[str, str] = {}
    with _keras_output(level == 1 and not many):   # get_file's own bar: on a terminal only
        for n, f in enumerate(corpus.files):
            dest = _destination(target, f)
            fresh = _fetch(f, dest, corpus, repair, timeout)
            if f.sha256 is None:
                found[f.path] = sha256_file(dest)
            if f.extract and (fresh or not _extract_dir(dest).is_dir()):
                _extract_or_set_aside(dest, f)
            if bar is not None:
                bar.update(n + 1)
    from motionzoo._io import atomic_open

    with atomic_open(target / MARKER, "w", encoding="utf-8") as fh:
        json.dump({"name": corpus.name, "fingerprint": _fingerprint(corpus), "verified": corpus.verified,
                   "unverified_sha256": found}, fh, indent=1)
    _warn_unverified(corpus, target)
    return target


@dataclass
class Verification:
    """What :func:`verify` found in a corpus's folder.

    Attributes:
        name: the corpus.
        folder: its folder (:func:`dataset_path`).
        ok: registry paths whose file is there with the pinned sha256 (or, unverified corpora,
            is there).
        missing: registry paths with no file.
        bad: ``(path, expected sha256, found sha256)`` of files that fail the check.
        moved: ``(path, where it was moved)`` with ``repair=True``.
    """

    name: str
    folder: Path
    ok: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    bad: list[tuple[str, str, str]] = field(default_factory=list)
    moved: list[tuple[str, Path]] = field(default_factory=list)

    @property
    def complete(self) -> bool:
        """True when every file is there and passes its check."""
        return not self.missing and not self.bad


def verify(name: str, *, cache_dir: str | os.PathLike | None = None, repair: bool = False) -> Verification:
    """Check the files in a corpus's folder against the registry, downloading nothing.

    Args:
        name: a registered corpus.
        cache_dir: the cache root (default as :func:`load`'s).
        repair: move files that fail their check aside (``<file>.bad-<sha256 prefix>``), so
            that :func:`load` downloads them again. Default: report them and touch nothing.

    Returns:
        A :class:`Verification`.

    Example:
        >>> report = verify("bandai_namco_1")                       # doctest: +SKIP
        >>> report.complete, len(report.missing), report.bad[:1]    # doctest: +SKIP
        (False, 174, [])
    """
    corpus = get_corpus(name)
    folder = dataset_path(corpus.name, cache_dir)
    report = Verification(corpus.name, folder)
    for f in corpus.files:
        dest = _destination(folder, f)
        if not dest.is_file():
            report.missing.append(f.path)
            continue
        found = sha256_file(dest) if f.sha256 is not None else None
        if found is None or found == f.sha256:
            report.ok.append(f.path)
            continue
        report.bad.append((f.path, str(f.sha256), found))
        if repair:
            aside = _aside(dest, found)
            os.replace(dest, aside)
            report.moved.append((f.path, aside))
    return report


def _warn_unverified(corpus: Corpus, target: Path) -> None:
    if corpus.verified:
        return
    try:
        found = json.loads((target / MARKER).read_text(encoding="utf-8")).get("unverified_sha256", {})
    except (OSError, ValueError):
        found = {}
    warnings.warn(f"dataset {corpus.name!r} is unverified and was loaded without a checksum check "
                  f"({corpus.note}) Its files' sha256 as downloaded: "
                  + (", ".join(f"{p} {h}" for p, h in found.items()) or "unknown"), stacklevel=3)
