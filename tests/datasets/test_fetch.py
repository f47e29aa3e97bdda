"""The downloader end to end against a local HTTP server on 127.0.0.1 (no other host is contacted)."""

from __future__ import annotations

import hashlib
import io
import tarfile
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from anima.datasets.fetch import DownloadError, archive_url, check, fetch
from anima.datasets.registry import Dataset, Entry

SOURCE = "someone/clips@0123456789abcdef0123456789abcdef01234567"
FILES = {"data/walk.amc": b"walk frames\n" * 400, "data/sub/08.asf": b"skeleton\n" * 50, "README": b"not wanted"}


def _archive(files: dict[str, bytes]) -> bytes:
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as tar:
        for name, content in files.items():
            info = tarfile.TarInfo(f"clips-0123456789ab/{name}")
            info.size = len(content)
            tar.addfile(info, io.BytesIO(content))
    return buffer.getvalue()


def _dataset(**kw) -> Dataset:
    entries = tuple(Entry(local, len(FILES[remote]), hashlib.sha256(FILES[remote]).hexdigest(), SOURCE, remote)
                    for local, remote in (("walk.amc", "data/walk.amc"), ("skeletons/08.asf", "data/sub/08.asf")))
    facts = dict(name="clips", title="test clips", folder=("mocap", "clips"), license="free", citation="none",
                 origin="test", used_by="tests", entries=entries)
    return Dataset(**{**facts, **kw})


class Server:
    """Serves one archive at the path ``archive_url`` gives; ``cut_after`` bytes, then hangs up once."""

    def __init__(self, body: bytes):
        self.body, self.cut_after, self.ranges = body, None, []
        server = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):
                start = 0
                server.ranges.append(self.headers.get("Range"))
                if self.headers.get("Range"):
                    start = int(self.headers["Range"].removeprefix("bytes=").split("-")[0])
                if start >= len(server.body):
                    self.send_response(416)
                    self.end_headers()
                    return
                self.send_response(206 if start else 200)
                self.send_header("Content-Length", str(len(server.body) - start))
                self.end_headers()
                chunk = server.body[start:]
                if server.cut_after is not None:
                    chunk, server.cut_after = chunk[:server.cut_after], None
                self.wfile.write(chunk)

            def log_message(self, *args):
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.httpd.shutdown()
        self.httpd.server_close()


def test_archive_url_is_githubs_tarball_of_the_commit():
    assert archive_url(SOURCE) == "https://codeload.github.com/someone/clips/tar.gz/" + SOURCE.split("@")[1]


def test_fetch_unpacks_only_manifest_files_under_their_names_and_checks_them(tmp_path):
    dataset = _dataset()
    with Server(_archive(FILES)) as server:
        folder = fetch(dataset, tmp_path, base_url=server.url)
    assert folder == tmp_path / "mocap" / "clips"
    assert (folder / "walk.amc").read_bytes() == FILES["data/walk.amc"]
    assert (folder / "skeletons" / "08.asf").read_bytes() == FILES["data/sub/08.asf"]
    assert sorted(p.name for p in folder.rglob("*") if p.is_file()) == ["08.asf", "walk.amc"]
    assert check(dataset, folder).complete
    assert list((tmp_path / ".anima-downloads").iterdir()) == []  # the archive is removed after success
    assert sorted(p.name for p in (tmp_path / "mocap").iterdir()) == ["clips"]  # no staging folder left


def test_corrupt_file_fails_leaves_no_folder_and_deletes_the_archive(tmp_path):
    bad = dict(FILES, **{"data/walk.amc": b"walk frames\n" * 399 + b"walk framez\n"})
    with Server(_archive(bad)) as server, pytest.raises(DownloadError, match=r"data/walk\.amc does not match"):
        fetch(_dataset(), tmp_path, base_url=server.url)
    assert list((tmp_path / "mocap").iterdir()) == []
    assert list((tmp_path / ".anima-downloads").iterdir()) == []


def test_garbage_archive_is_a_clear_error(tmp_path):
    with Server(b"<html>rate limited</html>") as server, pytest.raises(DownloadError, match="not a readable"):
        fetch(_dataset(), tmp_path, base_url=server.url)
    assert list((tmp_path / "mocap").iterdir()) == []


def test_interrupted_download_resumes_with_a_range_request(tmp_path):
    body = _archive(FILES)
    with Server(body) as server:
        server.cut_after = len(body) // 3
        with pytest.raises(DownloadError, match="again to resume"):
            fetch(_dataset(), tmp_path, base_url=server.url)
        assert not (tmp_path / "mocap" / "clips").exists()
        (part,) = (tmp_path / ".anima-downloads").iterdir()
        assert part.name.endswith(".part") and part.stat().st_size == len(body) // 3
        folder = fetch(_dataset(), tmp_path, base_url=server.url)
    assert server.ranges == [None, f"bytes={len(body) // 3}-"]
    assert check(_dataset(), folder).complete


def test_check_reports_missing_and_wrong_files(tmp_path):
    dataset = _dataset()
    folder = tmp_path / "clips"
    folder.mkdir()
    (folder / "walk.amc").write_bytes(FILES["data/walk.amc"])
    status = check(dataset, folder)
    assert (status.present, status.expected, status.complete) == (1, 2, False)
    (folder / "skeletons").mkdir()
    (folder / "skeletons" / "08.asf").write_bytes(FILES["data/sub/08.asf"].replace(b"s", b"S"))  # same size
    status = check(dataset, folder)
    assert status.bad == ["skeletons/08.asf"] and "wrong checksums" in status.summary()
    assert check(dataset, folder, checksums=False).complete  # sizes alone cannot see it


def test_existing_incomplete_folder_is_never_overwritten(tmp_path):
    folder = tmp_path / "mocap" / "clips"
    folder.mkdir(parents=True)
    (folder / "walk.amc").write_bytes(b"mine")
    with pytest.raises(DownloadError, match="move it away"):
        fetch(_dataset(), tmp_path, base_url="http://127.0.0.1:9")
    assert (folder / "walk.amc").read_bytes() == b"mine"


def test_registration_dataset_prints_steps_instead_of_downloading(tmp_path):
    dataset = _dataset(registration=("Register at the site.", "Put the files in place."))
    with pytest.raises(DownloadError, match=r"1\. Register at the site\.\n  2\. Put"):
        fetch(dataset, tmp_path, base_url="http://127.0.0.1:9")
    assert list(tmp_path.iterdir()) == []
