"""Check and download datasets: checksums, resumable downloads (HTTP Range), atomic unpacking.

A download goes to ``<to>/.anima-downloads/<repo>-<commit>.tar.gz.part``; an interrupted one resumes from
where it stopped. Archives unpack into a hidden staging folder next to the dataset's folder; every file is
checked against the manifest's sha256, and only then is the folder renamed into place, so a failed fetch
never leaves a half-written dataset behind.
"""

from __future__ import annotations

import hashlib
import shutil
import tarfile
import tempfile
import urllib.error
import urllib.request
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from anima.datasets.manifest import CURATED, sha256_of
from anima.datasets.registry import Dataset, Entry

GITHUB_ARCHIVES = "https://codeload.github.com"
CHUNK = 1 << 16
TIMEOUT_S = 60.0


class DownloadError(RuntimeError):
    """A download or unpacking failed; the message says what to do next."""


@dataclass
class Status:
    """How much of a dataset is at a folder."""

    folder: Path
    expected: int  # files with a public source (what a fetch delivers)
    present: int
    bad: list[str]  # present but with the wrong size or checksum
    curated_missing: list[str]  # curator-only files (PROVENANCE.md, ...) that are absent

    @property
    def complete(self) -> bool:
        return self.present == self.expected and not self.bad

    def summary(self) -> str:
        if not self.folder.is_dir():
            return "absent"
        text = f"{self.present}/{self.expected} files"
        if self.bad:
            text += f", {len(self.bad)} with wrong checksums (first: {self.bad[0]})"
        elif self.complete:
            text += ", checksums ok"
        return ("complete: " if self.complete else "incomplete: ") + text


def check(dataset: Dataset, folder: Path, checksums: bool = True) -> Status:
    """Compare ``folder`` with the manifest (sizes always, sha256 when ``checksums``)."""
    expected = [e for e in dataset.entries if e.source or (dataset.registration and e.path not in CURATED)]
    present, bad = 0, []
    for entry in expected:
        path = folder / entry.path
        if not path.is_file():
            continue
        if path.stat().st_size != entry.size or (checksums and sha256_of(path) != entry.sha256):
            bad.append(entry.path)
        else:
            present += 1
    curated = [e.path for e in dataset.entries if e not in expected and not (folder / e.path).is_file()]
    return Status(folder, len(expected), present, bad, curated)


def fetch(dataset: Dataset, to: Path, base_url: str = GITHUB_ARCHIVES,
          progress: Callable[[str, int, int], None] | None = None) -> Path:
    """Download ``dataset`` into ``to / dataset.folder`` and return that folder.

    ``progress(label, done_bytes, total_bytes)`` is called while downloading. Raises DownloadError when
    the terms need a registration, the folder is already there but incomplete, a download stops (run again
    to resume), or a file does not match its checksum (the bad archive is deleted)."""
    if dataset.registration:
        raise DownloadError(f"{dataset.name} needs a registration; steps:\n" + "\n".join(
            f"  {i}. {step}" for i, step in enumerate(dataset.registration, 1)))
    target = to.joinpath(*dataset.folder)
    if target.exists():
        status = check(dataset, target)
        if status.complete:
            return target
        raise DownloadError(f"{target} exists but is {status.summary()}: move it away, then fetch again")
    wanted = [e for e in dataset.entries if e.source]
    if not wanted:
        raise DownloadError(f"{dataset.name} has no public source to fetch from")
    downloads = to / ".anima-downloads"
    downloads.mkdir(parents=True, exist_ok=True)
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.partial-", dir=target.parent))
    try:
        for source in sorted({e.source for e in wanted}):
            archive = _download(source, downloads, base_url, progress)
            try:
                _unpack(archive, [e for e in wanted if e.source == source], staging)
            except DownloadError:
                archive.unlink(missing_ok=True)  # corrupt: the next fetch downloads it again
                raise
        staging.rename(target)
    finally:
        if staging.exists():
            shutil.rmtree(staging)
    for source in {e.source for e in wanted}:
        _archive_path(source, downloads).unlink(missing_ok=True)
    return target


def archive_url(source: str, base_url: str = GITHUB_ARCHIVES) -> str:
    repo, commit = source.split("@")
    return f"{base_url}/{repo}/tar.gz/{commit}"


def _archive_path(source: str, downloads: Path) -> Path:
    repo, commit = source.split("@")
    return downloads / f"{repo.replace('/', '-')}-{commit[:12]}.tar.gz"


def _download(source: str, downloads: Path, base_url: str,
              progress: Callable[[str, int, int], None] | None) -> Path:
    """The archive of ``source``, downloaded (or resumed) into ``downloads``."""
    final = _archive_path(source, downloads)
    if final.is_file():
        return final
    part = final.with_name(final.name + ".part")
    have = part.stat().st_size if part.is_file() else 0
    url = archive_url(source, base_url)
    request = urllib.request.Request(url, headers={"Range": f"bytes={have}-"} if have else {})
    try:
        with urllib.request.urlopen(request, timeout=TIMEOUT_S) as response:
            if have and response.status != 206:  # the server ignored the range: start over
                have = 0
            length = response.headers.get("Content-Length")
            total = have + int(length) if length is not None else -1
            done = _copy(response, part, have, total, source, progress)
    except urllib.error.HTTPError as exc:
        if exc.code == 416 and have:  # nothing left to send: the part is whole
            part.rename(final)
            return final
        raise DownloadError(f"{url}: HTTP {exc.code} {exc.reason}") from exc
    except (urllib.error.URLError, OSError) as exc:
        got = part.stat().st_size if part.is_file() else 0
        raise DownloadError(f"{url}: download stopped after {got:,} bytes ({exc}); run the same command "
                            "again to resume") from exc
    if total >= 0 and done != total:
        raise DownloadError(f"{url}: download stopped after {done:,} of {total:,} bytes; run the same command "
                            "again to resume")
    part.rename(final)
    return final


def _copy(response, part: Path, have: int, total: int, label: str,
          progress: Callable[[str, int, int], None] | None) -> int:
    done = have
    with open(part, "ab" if have else "wb") as out:
        while block := response.read(CHUNK):
            out.write(block)
            done += len(block)
            if progress is not None:
                progress(label, done, total)
    return done


def _unpack(archive: Path, entries: list[Entry], staging: Path) -> None:
    """Extract the manifest's files of one archive into ``staging``, each checked against its sha256."""
    by_source_path = {e.source_path: e for e in entries}
    found: set[str] = set()
    try:
        with tarfile.open(archive, "r:gz") as tar:
            for member in tar:
                inner = PurePosixPath(*PurePosixPath(member.name).parts[1:]).as_posix()  # drop "repo-commit/"
                entry = by_source_path.get(inner)
                if entry is None or not member.isfile():
                    continue
                _extract_checked(tar, member, entry, staging, archive)
                found.add(entry.source_path)
    except (tarfile.TarError, EOFError, OSError, zlib.error) as exc:
        raise DownloadError(f"{archive}: not a readable tar.gz archive ({exc}); deleted it, fetch again") from exc
    missing = sorted(set(by_source_path) - found)
    if missing:
        raise DownloadError(f"{archive}: {len(missing)} expected files are not in the archive (first: "
                            f"{missing[0]})")


def _extract_checked(tar: tarfile.TarFile, member: tarfile.TarInfo, entry: Entry, staging: Path,
                     archive: Path) -> None:
    destination = staging / entry.path  # the manifest's path, never the archive's: no path tricks
    destination.parent.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha256()
    source = tar.extractfile(member)
    if source is None:
        raise DownloadError(f"{archive}: {member.name} cannot be read")
    with open(destination, "wb") as out:
        while block := source.read(CHUNK):
            digest.update(block)
            out.write(block)
    if digest.hexdigest() != entry.sha256:
        raise DownloadError(f"{archive}: {entry.source_path} does not match its checksum (expected sha256 "
                            f"{entry.sha256[:12]}..., got {digest.hexdigest()[:12]}...); deleted the archive, "
                            "fetch again")
