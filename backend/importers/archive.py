"""Unpacking an uploaded zip or tar safely: every member's path resolves inside the
destination (the same resolver the readers use), no links or devices, at most
``MAX_ARCHIVE_MEMBERS`` members and ``MAX_UNCOMPRESSED_BYTES`` bytes, and a corrupt
archive is a clear refusal. Reports stage ``unpack`` in members."""

from __future__ import annotations

import errno
import shutil
import stat
import tarfile
import zipfile
import zlib
from collections.abc import Iterator
from pathlib import Path

from backseat.formats import ImportFailed, TooLarge, UnsafeUpload
from backseat.formats import paths as upload_paths
from backseat.formats.progress import Progress, Ticker, no_progress

MAX_ARCHIVE_MEMBERS = 500_000
"""Seven hours of frames at 20 fps."""
MAX_UNCOMPRESSED_BYTES = 20 * 1024**3


def is_archive(path: Path) -> bool:
    try:
        return zipfile.is_zipfile(path) or tarfile.is_tarfile(path)
    except OSError:
        return False


def _member(root: Path, member: str, *, archive: str) -> Path:
    if member in (".", "./"):
        return root  # "./": the archive's own top folder
    try:
        rel = upload_paths.relative_parts(member, file=archive)
        return upload_paths.inside(root, root / rel, name=member, file=archive)
    except ImportFailed:
        raise UnsafeUpload(f"member path escapes the archive folder: {member!r:.200}", file=archive) from None


def safe_extract(
    archive: Path, dest: Path, *, max_bytes: int | None = None, progress: Progress | None = None
) -> Path:
    """Unpack ``archive`` into ``dest``; returns the folder holding the content (the single
    top-level folder if there is one)."""
    limit = MAX_UNCOMPRESSED_BYTES if max_bytes is None else max_bytes
    report = progress or no_progress
    dest.mkdir(parents=True, exist_ok=True)
    root = dest.resolve()
    name = archive.name

    def check(count: int, total: int) -> None:
        if count > MAX_ARCHIVE_MEMBERS:
            raise TooLarge(f"more than {MAX_ARCHIVE_MEMBERS} members", file=name)
        if total > limit:
            raise TooLarge(f"unpacks to more than {limit} bytes", file=name)

    try:
        if zipfile.is_zipfile(archive):
            _unzip(archive, root, name, check, report)
        elif tarfile.is_tarfile(archive):
            _untar(archive, root, name, check, report)
        else:
            raise UnsafeUpload("not a zip or tar archive", file=name)
    except (zipfile.BadZipFile, zlib.error, tarfile.TarError, EOFError, NotImplementedError) as e:
        raise UnsafeUpload(f"the archive is corrupt or truncated ({type(e).__name__})", file=name) from None
    except RuntimeError:  # zipfile: "File ... is encrypted, password required"
        raise UnsafeUpload("the archive is encrypted", file=name) from None
    except OSError as e:
        if e.errno in (errno.ENOSPC, errno.EDQUOT):
            raise  # the server's disk: a 507, not the upload's fault
        raise UnsafeUpload(
            f"a member cannot be unpacked ({e.strerror or type(e).__name__})", file=name
        ) from None
    entries = [p for p in root.iterdir() if not p.name.startswith(("__MACOSX", "."))]
    if not entries:
        raise UnsafeUpload("the archive is empty", file=name)
    if len(entries) == 1 and entries[0].is_dir():
        return entries[0]
    return root


def _unzip(archive: Path, root: Path, name: str, check, report: Progress) -> None:
    with zipfile.ZipFile(archive) as zf:
        infos = zf.infolist()
        check(len(infos), 0)
        total = 0
        targets = []
        for info in infos:
            if stat.S_ISLNK(info.external_attr >> 16):  # a Unix symlink stored in the zip
                raise UnsafeUpload(f"links are not allowed: {info.filename!r:.200}", file=name)
            total += info.file_size
            check(0, total)
            targets.append(_member(root, info.filename, archive=name))
        tick = Ticker(report, "unpack", len(infos))
        for done, (info, target) in enumerate(zip(infos, targets, strict=True), 1):
            tick(done - 1)
            if info.is_dir():
                target.mkdir(parents=True, exist_ok=True)
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            if target.is_dir():
                raise UnsafeUpload(f"member {info.filename!r:.200} is both a file and a folder", file=name)
            with zf.open(info) as src, open(target, "wb") as out:
                shutil.copyfileobj(src, out, 1 << 20)
        tick.finish()


def _untar(archive: Path, root: Path, name: str, check, report: Progress) -> None:
    with tarfile.open(archive) as tf:
        members = tf.getmembers()
        check(len(members), 0)
        total = 0
        for m in members:
            if m.issym() or m.islnk() or m.isdev():
                raise UnsafeUpload(f"links and devices are not allowed: {m.name!r:.200}", file=name)
            total += m.size
            check(0, total)
            _member(root, m.name, archive=name)
        tick = Ticker(report, "unpack", len(members))

        def counted() -> Iterator[tarfile.TarInfo]:
            for done, m in enumerate(members):
                tick(done)
                yield m

        tf.extractall(root, members=counted(), filter="data")
        tick.finish()
