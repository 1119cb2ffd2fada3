"""motionzoo.datasets.load: public corpora through keras.utils.get_file, served from 127.0.0.1.

Fixture archives and files are built in tmp_path and served by a local http.server thread; the
registry is swapped for fixture corpora (the real registry is checked against the shared files).
"""
from __future__ import annotations

import hashlib
import http.server
import io
import tarfile
import threading
import zipfile
from pathlib import Path

import numpy as np
import pytest

import motionzoo
from motionzoo.data import corpora, download, sources
from motionzoo.data.corpora import Corpus, RemoteFile
from motionzoo.data.manifests import MANIFESTS, build, read_manifest
from motionzoo.data.sources import load_source
from motionzoo.datasets import (
    ChecksumError,
    DownloadError,
    LicenceNotAcceptedError,
    UnknownDatasetError,
    UnverifiedDatasetError,
    get_corpus,
    list_datasets,
    load,
)


# ------------------------------------------------------------------ fixtures
class _Handler(http.server.BaseHTTPRequestHandler):
    files: dict[str, bytes] = {}
    truncate: dict[str, int] = {}  # path -> how many more requests to cut short
    hits: list[str] = []

    def do_GET(self) -> None:  # noqa: N802
        type(self).hits.append(self.path)
        body = self.files.get(self.path)
        if body is None:
            self.send_error(404)
            return
        self.send_response(200)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        if self.truncate.get(self.path, 0) > 0:
            self.truncate[self.path] -= 1
            self.wfile.write(body[: len(body) // 2])  # then the connection closes mid-body
            return
        self.wfile.write(body)

    def log_message(self, *args) -> None:
        pass


@pytest.fixture
def server():
    _Handler.files, _Handler.truncate, _Handler.hits = {}, {}, []
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield _Handler, f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()
    httpd.server_close()


@pytest.fixture(scope="module")
def tiny_bvh(tmp_path_factory) -> dict[str, bytes]:
    paths = motionzoo.datasets.make_synthetic(tmp_path_factory.mktemp("bvh"), n_files=2, n_frames=12, fps=30)
    return {p.name: p.read_bytes() for p in paths}


def _sha(b: bytes) -> str:
    return hashlib.sha256(b).hexdigest()


def _zip(files: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for name, data in files.items():
            z.writestr(f"corpus/{name}", data)
    return buf.getvalue()


def _targz(files: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as t:
        for name, data in files.items():
            info = tarfile.TarInfo(f"corpus/{name}")
            info.size = len(data)
            t.addfile(info, io.BytesIO(data))
    return buf.getvalue()


def _corpus(name: str, files: tuple[RemoteFile, ...], *, verified: bool = True,
            accept: bool = False) -> Corpus:
    return Corpus(name=name, description="fixture", licence="CC BY-NC 4.0" if accept else "CC0",
                  licence_url="https://example.org/licence", citation="fixture", homepage="",
                  files=files, verified=verified, note="fixture note.", requires_acceptance=accept)


@pytest.fixture
def use_registry(monkeypatch):
    def install(*entries: Corpus) -> None:
        monkeypatch.setattr(corpora, "registry", lambda: {c.name: c for c in entries})
    monkeypatch.delenv("MOTIONZOO_ACCEPT_LICENCES", raising=False)
    return install


def _files_under(path: Path) -> list[Path]:
    return [p for p in path.rglob("*") if p.is_file()] if path.exists() else []


# ------------------------------------------------------------- happy paths
@pytest.mark.parametrize("kind", ["zip", "tar.gz"])
def test_archive_download_extract_and_checksum(server, use_registry, tiny_bvh, tmp_path, kind):
    handler, base = server
    blob = _zip(tiny_bvh) if kind == "zip" else _targz(tiny_bvh)
    handler.files[f"/c.{kind}"] = blob
    remote = RemoteFile(f"{base}/c.{kind}", f"c.{kind}", _sha(blob), len(blob), True)
    use_registry(_corpus("fixture", (remote,)))

    path = load("fixture", cache_dir=tmp_path, verbose=False)
    assert path == tmp_path / "fixture"
    got = {p.name: p.read_bytes() for p in sorted(path.rglob("*.bvh"))}
    assert got == tiny_bvh
    assert not [p for p in path.rglob("*") if ".part" in p.name or ".extracting" in p.name]
    store = load_source(path, window=4, cache_dir=False)  # the directory feeds the data pipeline
    assert len(store.arrays) == 2

    n = len(handler.hits)
    assert load("fixture", cache_dir=tmp_path, verbose=False) == path  # complete: no new request
    assert len(handler.hits) == n


def test_per_file_corpus_and_env_cache_dir(server, use_registry, tiny_bvh, tmp_path, monkeypatch):
    handler, base = server
    files = []
    for name, data in tiny_bvh.items():
        handler.files[f"/raw/{name}"] = data
        files.append(RemoteFile(f"{base}/raw/{name}", name, _sha(data), len(data)))
    use_registry(_corpus("perfile", tuple(files)))
    monkeypatch.setenv("MOTIONZOO_DATA", str(tmp_path / "env"))
    path = load("perfile", verbose=False)
    assert path == tmp_path / "env" / "perfile"
    assert {p.name: p.read_bytes() for p in path.glob("*.bvh")} == tiny_bvh

    # a file lost from the cache is fetched again, the others are kept
    victim = sorted(path.glob("*.bvh"))[0]
    victim.unlink()
    handler.hits.clear()
    load("perfile", verbose=False)
    assert handler.hits == [f"/raw/{victim.name}"] and victim.read_bytes() == tiny_bvh[victim.name]


# ------------------------------------------------------------------ failures
def test_checksum_mismatch_names_file_and_hashes_and_keeps_nothing(server, use_registry, tiny_bvh, tmp_path):
    handler, base = server
    blob = _zip(tiny_bvh)
    handler.files["/c.zip"] = blob
    wrong = "0" * 64
    use_registry(_corpus("bad", (RemoteFile(f"{base}/c.zip", "c.zip", wrong, len(blob), True),)))
    with pytest.raises(ChecksumError) as err:
        load("bad", cache_dir=tmp_path, verbose=False)
    msg = str(err.value)
    assert "c.zip" in msg and wrong in msg and _sha(blob) in msg and f"{base}/c.zip" in msg
    assert _files_under(tmp_path / "bad") == []


def _offline_corpus(name: str, files: dict[str, bytes]) -> Corpus:
    # a closed port on this machine: every download fails as it does offline
    return _corpus(name, tuple(RemoteFile(f"http://127.0.0.1:9/{n}", n, _sha(b), len(b))
                               for n, b in files.items()))


def test_offline_error_names_the_folder_and_the_files_to_place(use_registry, tiny_bvh, tmp_path):
    use_registry(_offline_corpus("off", tiny_bvh))
    names = sorted(tiny_bvh)
    folder = tmp_path / "off"
    with pytest.raises(DownloadError) as err:
        load("off", cache_dir=tmp_path, verbose=False)
    msg = str(err.value)
    assert f"Offline? Place the 2 missing file(s) of 2 by hand in {folder}: {names[0]}, {names[1]}; " in msg
    assert "checked against its pinned sha256" in msg
    # placed by hand, they load with no download, and the corpus is then complete
    folder.mkdir(exist_ok=True)
    for name, data in tiny_bvh.items():
        (folder / name).write_bytes(data)
    assert load("off", cache_dir=tmp_path, verbose=False) == folder
    assert (folder / download.MARKER).is_file()
    assert motionzoo.datasets.dataset_path("off", tmp_path) == folder
    assert motionzoo.datasets.verify("off", cache_dir=tmp_path).complete


def test_a_placed_file_failing_its_checksum_is_kept_and_reported(server, use_registry, tiny_bvh, tmp_path):
    handler, base = server
    files = []
    for name, data in tiny_bvh.items():
        handler.files[f"/raw/{name}"] = data
        files.append(RemoteFile(f"{base}/raw/{name}", name, _sha(data), len(data)))
    use_registry(_corpus("placed", tuple(files)))
    folder = tmp_path / "placed"
    folder.mkdir()
    name = sorted(tiny_bvh)[0]
    wrong = tiny_bvh[name].replace(b"MOTION", b"MOTION\n", 1)
    (folder / name).write_bytes(wrong)
    with pytest.raises(ChecksumError) as err:
        load("placed", cache_dir=tmp_path, verbose=False)
    e = err.value
    assert e.path == folder / name and e.expected == _sha(tiny_bvh[name]) and e.found == _sha(wrong)
    msg = str(e)
    assert msg.startswith(f"{folder / name}: sha256 {_sha(wrong)} ({len(wrong)} bytes) is not the pinned "
                          f"{_sha(tiny_bvh[name])} ({len(tiny_bvh[name])} bytes) of placed's {name}")
    assert "The file was kept" in msg and "repair=True" in msg and "--repair" in msg
    assert (folder / name).read_bytes() == wrong and handler.hits == []   # kept, nothing fetched
    # verify reports it and touches nothing; with repair it moves it aside
    report = motionzoo.datasets.verify("placed", cache_dir=tmp_path)
    assert report.bad == [(name, _sha(tiny_bvh[name]), _sha(wrong))]
    assert report.missing == [sorted(tiny_bvh)[1]]
    assert not report.complete and (folder / name).read_bytes() == wrong
    report = motionzoo.datasets.verify("placed", cache_dir=tmp_path, repair=True)
    aside = folder / f"{name}.bad-{_sha(wrong)[:12]}"
    assert report.moved == [(name, aside)] and aside.read_bytes() == wrong and not (folder / name).exists()
    assert {p.name: p.read_bytes() for p in load("placed", cache_dir=tmp_path, verbose=False).glob("*.bvh")} \
        == tiny_bvh
    assert aside.read_bytes() == wrong       # never deleted
    # load(repair=True) moves a failing file aside and fetches the pinned one in one call
    other = wrong + b"\n"
    (folder / name).write_bytes(other)
    (folder / download.MARKER).unlink()
    path = load("placed", cache_dir=tmp_path, verbose=False, repair=True)
    assert (path / name).read_bytes() == tiny_bvh[name]
    assert (folder / f"{name}.bad-{_sha(other)[:12]}").read_bytes() == other


def test_datasets_command_lists_shows_the_folder_and_verifies(use_registry, tiny_bvh, tmp_path, capsys):
    from motionzoo.cli import main

    use_registry(_offline_corpus("off", tiny_bvh))
    folder = tmp_path / "off"
    assert main(["datasets", "path", "off", "--cache-dir", str(tmp_path)]) == 0
    assert capsys.readouterr().out.strip() == str(folder)
    assert main(["datasets", "list", "--cache-dir", str(tmp_path)]) == 0
    mib = sum(map(len, tiny_bvh.values())) / 2**20
    assert capsys.readouterr().out.startswith(f"off              2 file(s), {mib:.1f} MiB, sha256-pinned; "
                                              f"not loaded (folder {folder}); licence CC0")
    names = sorted(tiny_bvh)
    folder.mkdir()
    (folder / names[0]).write_bytes(b"not the file")
    assert main(["datasets", "verify", "off", "--cache-dir", str(tmp_path)]) == 1
    out, err = capsys.readouterr()
    assert out.splitlines() == [f"off: 0 of 2 file(s) in {folder} pass their check",
                                f"  {names[0]}: sha256 {_sha(b'not the file')}, "
                                f"expected {_sha(tiny_bvh[names[0]])}",
                                f"  missing: {names[1]}"]
    assert err.startswith(f"motionzoo datasets: error: off in {folder}: 1 file(s) missing ({names[1]}); "
                          f"1 failing the checksum, kept (--repair moves them aside)")
    assert (folder / names[0]).read_bytes() == b"not the file"
    assert main(["datasets", "verify", "off", "--repair", "--cache-dir", str(tmp_path)]) == 1
    assert "moved aside to" in capsys.readouterr().out and not (folder / names[0]).exists()
    for name, data in tiny_bvh.items():
        (folder / name).write_bytes(data)
    assert main(["datasets", "verify", "off", "--cache-dir", str(tmp_path)]) == 0
    assert capsys.readouterr().out.strip() == f"off: 2 of 2 file(s) in {folder} pass their check"
    assert main(["datasets", "verify", "--cache-dir", str(tmp_path)]) == 1
    assert "needs a dataset NAME" in capsys.readouterr().err


def test_interrupted_download_then_retry(server, use_registry, tiny_bvh, tmp_path):
    handler, base = server
    blob = _targz(tiny_bvh)
    handler.files["/c.tar.gz"] = blob
    handler.truncate["/c.tar.gz"] = 1  # the server closes the connection halfway, once
    use_registry(_corpus("cut", (RemoteFile(f"{base}/c.tar.gz", "c.tar.gz", _sha(blob), len(blob), True),)))
    with pytest.raises(DownloadError) as err:
        load("cut", cache_dir=tmp_path, verbose=False)
    assert "c.tar.gz" in str(err.value) and "retry" in str(err.value)
    assert _files_under(tmp_path / "cut") == []
    path = load("cut", cache_dir=tmp_path, verbose=False)
    assert sorted(p.name for p in path.rglob("*.bvh")) == sorted(tiny_bvh)


def test_http_error_is_a_download_error(server, use_registry, tmp_path):
    _, base = server
    use_registry(_corpus("gone", (RemoteFile(f"{base}/missing.zip", "missing.zip", "0" * 64, 1, True),)))
    with pytest.raises(DownloadError, match="404"):
        load("gone", cache_dir=tmp_path, verbose=False)


def test_licence_refusal_and_acceptance(server, use_registry, tiny_bvh, tmp_path, monkeypatch):
    handler, base = server
    name, data = next(iter(tiny_bvh.items()))
    handler.files[f"/{name}"] = data
    use_registry(_corpus("nc", (RemoteFile(f"{base}/{name}", name, _sha(data), len(data)),), accept=True))
    with pytest.raises(LicenceNotAcceptedError) as err:
        load("nc", cache_dir=tmp_path, verbose=False)
    msg = str(err.value)
    assert "CC BY-NC 4.0" in msg and "accept_licence=True" in msg and "MOTIONZOO_ACCEPT_LICENCES=nc" in msg
    assert handler.hits == [] and _files_under(tmp_path / "nc") == []
    assert (load("nc", cache_dir=tmp_path, accept_licence=True, verbose=False) / name).is_file()
    monkeypatch.setenv("MOTIONZOO_ACCEPT_LICENCES", "other, nc")
    assert load("nc", cache_dir=tmp_path, verbose=False).is_dir()


def test_unverified_needs_opt_in_and_warns(server, use_registry, tiny_bvh, tmp_path):
    handler, base = server
    blob = _zip(tiny_bvh)
    handler.files["/u.zip"] = blob
    use_registry(_corpus("unv", (RemoteFile(f"{base}/u.zip", "u.zip", None, None, True),), verified=False))
    with pytest.raises(UnverifiedDatasetError, match="allow_unverified=True"):
        load("unv", cache_dir=tmp_path, verbose=False)
    assert handler.hits == []
    with pytest.warns(UserWarning, match=_sha(blob)):
        path = load("unv", cache_dir=tmp_path, allow_unverified=True, verbose=False)
    assert len(list(path.rglob("*.bvh"))) == 2
    with pytest.warns(UserWarning, match="unverified"):  # warns on every load, cached or not
        load("unv", cache_dir=tmp_path, allow_unverified=True, verbose=False)


def test_unknown_name_suggests_close_names():
    with pytest.raises(UnknownDatasetError, match="bandai_namco_1"):
        load("bandai-namco1")
    with pytest.raises(UnknownDatasetError, match="lafan1"):
        get_corpus("lafan")


# ------------------------------------------------------------- real registry
def test_registry_entries_are_complete():
    names = list_datasets()
    assert names == ["100style", "bandai_namco_1", "bandai_namco_2", "cmu", "lafan1"]
    for c in corpora.registry().values():
        assert c.description and c.licence and c.licence_url.startswith("http") and c.citation and c.note
        if c.verified:
            assert all(f.sha256 and len(f.sha256) == 64 and f.size for f in c.files), c.name
        else:
            assert c.note.startswith("UNVERIFIED"), c.name
        assert all(f.url.startswith("https://") for f in c.files)
    for name in ("bandai_namco_1", "bandai_namco_2", "lafan1"):
        assert get_corpus(name).requires_acceptance
    assert all(corpora.BANDAI_COMMIT in f.url for f in get_corpus("bandai_namco_2").files)


def test_bandai_namco_1_checksums_match_shared_files(bvh_dir):
    folder = bvh_dir / "bandai_namco_dataset1"
    if not folder.is_dir():
        pytest.skip(f"{folder} not found")
    entry = get_corpus("bandai_namco_1")
    on_disk = {p.name: p for p in folder.glob("*.bvh")}
    missing = [f.path for f in entry.files if f.path not in on_disk]
    assert not missing, f"manifest files absent from {folder}: {missing[:5]}"
    bad = [(f.path, f.sha256, download.sha256_file(on_disk[f.path])) for f in entry.files
           if download.sha256_file(on_disk[f.path]) != f.sha256 or on_disk[f.path].stat().st_size != f.size]
    assert not bad, f"checksum or size mismatch (file, expected, found): {bad[:3]}"
    assert all(f.url.startswith("https://raw.githubusercontent.com/BandaiNamcoResearchInc/"
                                "Bandai-Namco-Research-Motiondataset/74ead3ba1a") for f in entry.files)


def test_packaged_manifests_are_generated_from_the_shared_ones(bvh_dir, tmp_path):
    src = bvh_dir.parent / "manifests"
    if not src.is_dir():
        pytest.skip(f"{src} not found")
    build(src, tmp_path)
    for stem in MANIFESTS:
        assert (tmp_path / f"{stem}.json").read_text() == (Path(download.__file__).parent / "manifests"
                                                           / f"{stem}.json").read_text(), stem
        assert read_manifest(stem)["commit"] == corpora.BANDAI_COMMIT


# -------------------------------------------------------------- parallel read
def test_workers_give_identical_arrays(bvh_dir, tmp_path):
    folder = bvh_dir / "bandai_namco_dataset1"
    files = sorted(folder.glob("*.bvh"))[:4]
    if len(files) < 2:
        pytest.skip(f"fewer than 2 BVH files in {folder}")
    serial = load_source(files, window=1, cache_dir=False)
    parallel = load_source(files, window=1, cache_dir=False, workers=2)
    assert parallel.names == serial.names and parallel.joint_names == serial.joint_names
    assert all(a.dtype == b.dtype and np.array_equal(a, b) for a, b in zip(serial.arrays, parallel.arrays))
    # the position cache is still written and read with workers
    cached = load_source(files, window=1, cache_dir=tmp_path, workers=2)
    assert len(list(tmp_path.glob("positions-*.npz"))) == len(files)
    again = load_source(files, window=1, cache_dir=tmp_path, workers=2)
    assert all(np.array_equal(a, b) for a, b in zip(serial.arrays, cached.arrays))
    assert all(np.array_equal(a, b) for a, b in zip(serial.arrays, again.arrays))
    # every file exactly once, whether this process or the pool read it
    many = sorted(folder.glob("*.bvh"))[:10]
    assert sorted(n for n, _ in sources._parallel_reads(many, 3)) == list(range(len(many)))
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        load_source(files, window=1, workers=0)


def test_parallel_chunks_balance_bytes_and_errors_name_the_file(tmp_path, bvh_dir):
    # largest first onto the lightest chunk: 9 | 8 | 7+1 -> loads 9, 8, 8
    assert sources._balanced_chunks([1, 9, 8, 7], 3) == [[1], [2], [3, 0]]
    assert sources._balanced_chunks([5, 5], 4) == [[0], [1]]  # never an empty chunk
    good = sorted((bvh_dir / "bandai_namco_dataset1").glob("*.bvh"))[:2]
    small = tmp_path / "small_broken.bvh"  # the smallest: parsed by the forked process
    small.write_text(good[0].read_text()[:20_000].replace("MOTION", "MOTON"))
    chunks = sources._balanced_chunks([p.stat().st_size for p in [*good, small]], 2)
    assert 2 in chunks[1]
    with pytest.raises(motionzoo.bvh.BVHError, match="small_broken.bvh"):
        load_source([*good, small], window=1, cache_dir=False, workers=2)


def test_read_workers_in_sequence_and_split(bvh_dir):
    files = sorted((bvh_dir / "bandai_namco_dataset1").glob("*.bvh"))[:3]
    if len(files) < 3:
        pytest.skip("needs 3 Bandai-Namco files")
    a = motionzoo.MotionSequence(files, window=10, step=5, cache_dir=False, shuffle=False)
    b = motionzoo.MotionSequence(files, window=10, step=5, cache_dir=False, shuffle=False, read_workers=2)
    assert np.array_equal(a[0][0], b[0][0]) and np.array_equal(a[0][1], b[0][1])
    train, _, _ = motionzoo.split(files, val=0.2, test=0, window=10, step=5, cache_dir=False,
                                  read_workers=2, seed=0)
    ref, _, _ = motionzoo.split(files, val=0.2, test=0, window=10, step=5, cache_dir=False, seed=0)
    assert np.array_equal(train[0][0], ref[0][0])


# ------------------------------------------------------- hostile servers and registries (issue 21 #4, #17)
@pytest.fixture
def stalling_server():
    """Accepts connections on 127.0.0.1, sends a header and 10 bytes, then stalls (never closes)."""
    import socket

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(4)
    stop = threading.Event()
    held = []

    def serve() -> None:
        sock.settimeout(0.1)
        while not stop.is_set():
            try:
                conn, _ = sock.accept()
            except OSError:
                continue
            held.append(conn)
            conn.recv(4096)
            conn.sendall(b"HTTP/1.0 200 OK\r\nContent-Length: 1000\r\n\r\n" + b"x" * 10)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{sock.getsockname()[1]}"
    stop.set()
    thread.join(2)
    for conn in held:
        conn.close()
    sock.close()


def test_a_stalling_server_times_out_naming_the_url_and_the_bytes(stalling_server, use_registry, tmp_path):
    import time

    url = f"{stalling_server}/a.bvh"
    use_registry(_corpus("stall", (RemoteFile(url, "a.bvh", "0" * 64, 1000),)))
    began = time.monotonic()
    with pytest.raises(DownloadError) as info:
        load("stall", cache_dir=tmp_path, timeout=0.5, verbose=0)
    assert time.monotonic() - began < 10
    message = str(info.value)
    assert f"download from {url} failed after 10 bytes of 1,000: no data for 0.5 s" in message
    assert "MOTIONZOO_DOWNLOAD_TIMEOUT" in message
    assert not [p for p in _files_under(tmp_path) if p.name.endswith(".part")]


def test_the_timeout_comes_from_the_environment_and_is_checked(stalling_server, use_registry, tmp_path,
                                                               monkeypatch):
    use_registry(_corpus("stall", (RemoteFile(f"{stalling_server}/a.bvh", "a.bvh", "0" * 64, 1000),)))
    monkeypatch.setenv("MOTIONZOO_DOWNLOAD_TIMEOUT", "0.3")
    with pytest.raises(DownloadError, match="no data for 0.3 s"):
        load("stall", cache_dir=tmp_path, verbose=0)
    monkeypatch.setenv("MOTIONZOO_DOWNLOAD_TIMEOUT", "soon")
    with pytest.raises(ValueError, match="timeout must be a positive number of seconds, found 'soon'"):
        load("stall", cache_dir=tmp_path, verbose=0)


@pytest.mark.parametrize("announce", [True, False], ids=["content_length", "streamed"])
def test_a_response_larger_than_registered_is_stopped_at_the_registered_size(server, use_registry, tmp_path,
                                                                             announce, monkeypatch):
    handler, base = server
    big = b"y" * 3_000_000
    handler.files["/big.bvh"] = big
    if not announce:   # no Content-Length: the body is read until the size is passed
        monkeypatch.setattr(handler, "send_header", lambda self, k, v: None if k == "Content-Length"
                            else http.server.BaseHTTPRequestHandler.send_header(self, k, v))
    use_registry(_corpus("big", (RemoteFile(f"{base}/big.bvh", "big.bvh", _sha(big[:1000]), 1000),)))
    with pytest.raises(DownloadError) as info:
        load("big", cache_dir=tmp_path, verbose=0)
    message = str(info.value)
    if announce:
        assert "the server announced 3,000,000 bytes (Content-Length) for a file registered at 1,000" \
            in message
    else:
        assert "the server sent more than the registered 1,000 bytes" in message
        assert "failed after 1,001 bytes of 1,000" in message
    assert not _files_under(tmp_path / "big")


@pytest.mark.parametrize("path", ["../../outside.bvh", "/tmp/outside.bvh", "sub/../../x.bvh"])
def test_a_registry_path_that_leaves_the_cache_is_refused(server, use_registry, tmp_path, path):
    handler, base = server
    handler.files["/o.bvh"] = b"data"
    use_registry(_corpus("escape", (RemoteFile(f"{base}/o.bvh", path, _sha(b"data"), 4),)))
    with pytest.raises(motionzoo.datasets.DatasetError, match=r"would be written outside the corpus folder"):
        load("escape", cache_dir=tmp_path / "cache", verbose=0)
    assert not (tmp_path / "outside.bvh").exists() and not handler.hits
    assert not _files_under(tmp_path / "cache")


def test_an_unverified_archive_that_is_html_is_set_aside_and_fetched_again(server, use_registry, tmp_path,
                                                                           tiny_bvh):
    handler, base = server
    handler.files["/c.zip"] = b"<html><body>rate limited</body></html>"
    use_registry(_corpus("html", (RemoteFile(f"{base}/c.zip", "c.zip", None, None, True),), verified=False))
    with pytest.raises(motionzoo.datasets.DatasetError) as info:
        load("html", cache_dir=tmp_path, allow_unverified=True, verbose=0)
    message = str(info.value)
    assert "expected a zip or tar archive" in message and "moved aside to c.zip.bad-" in message
    assert not (tmp_path / "html" / "c.zip").exists()
    handler.files["/c.zip"] = _zip(tiny_bvh)       # the server recovers: the retry downloads again
    with pytest.warns(UserWarning):
        path = load("html", cache_dir=tmp_path, allow_unverified=True, verbose=0)
    assert len(list(path.rglob("*.bvh"))) == 2
