"""Opening an uploaded zip or tar safely: every member's path resolves inside the
destination (the same resolver the readers use), no links or devices, at most
``MAX_ARCHIVE_MEMBERS`` members and ``MAX_UNCOMPRESSED_BYTES`` bytes, and a corrupt
archive is a clear refusal.

What one upload can cost is bounded before it is paid:

- the members are *counted* before any is listed or unpacked (a zip's end record, a tar's
  headers read in one pass that keeps nothing), so refusing 500,001 members costs one
  read of the headers, not a list of half a million entries;
- :func:`open_archive` unpacks a member only when the format's reader asks for it
  (:class:`ArchiveSource`), so files the drive does not use are never written, and an
  archive whose files are mostly unused (more than ``MAX_UNUSED_PER_USED`` per used one,
  beyond ``UNUSED_ALLOWANCE``) is refused once the reader is done.

Reports stage ``unpack`` in members (while they are checked)."""

from __future__ import annotations

import bz2
import errno
import fnmatch
import gzip
import lzma
import os
import posixpath
import shutil
import stat
import tarfile
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from backseat.formats import ImportFailed, Source, TooLarge, UnsafeUpload
from backseat.formats import paths as upload_paths
from backseat.formats.progress import Progress, Ticker, no_progress

MAX_ARCHIVE_MEMBERS = 500_000
"""Seven hours of frames at 20 fps."""
MAX_UNCOMPRESSED_BYTES = 20 * 1024**3
MAX_UNUSED_PER_USED = 4
"""Files of an archive the drive does not use, per file it uses (a Udacity log names
left and right camera images it does not import: 2 per frame)."""
UNUSED_ALLOWANCE = 100
"""Unused files any archive may carry (a README, notes, a few stray files)."""


def is_archive(path: Path) -> bool:
    try:
        return zipfile.is_zipfile(path) or tarfile.is_tarfile(path)
    except OSError:
        return False


def _ignored(name: str) -> bool:
    """macOS archive droppings, never unpacked nor counted as unused."""
    parts = name.replace("\\", "/").split("/")
    return "__MACOSX" in parts or parts[-1] == ".DS_Store" or parts[-1].startswith("._")


def _too_many(n: int | str, *, file: str) -> TooLarge:
    return TooLarge(
        f"more than {MAX_ARCHIVE_MEMBERS} members ({n}, counted before unpacking); "
        f"a drive has at most {MAX_ARCHIVE_MEMBERS} files",
        file=file,
    )


def count_members(archive: Path, *, name: str) -> int | None:
    """The members of a zip (from its end record) or a plain tar (its headers, read in
    one pass that keeps nothing, stopping past the limit), before anything is listed:
    refuses more than ``MAX_ARCHIVE_MEMBERS``. None when it cannot tell (the listing that
    follows checks again)."""
    if zipfile.is_zipfile(archive):
        try:
            with open(archive, "rb") as fh:
                end = zipfile._EndRecData(fh)  # type: ignore[attr-defined]
            n = int(end[zipfile._ECD_ENTRIES_TOTAL])  # type: ignore[attr-defined]
        except (AttributeError, TypeError, IndexError, OSError):
            return None
        if n > MAX_ARCHIVE_MEMBERS:
            raise _too_many(n, file=name)
        return n
    n = 0
    with open(archive, "rb") as fh:
        while len(hdr := fh.read(512)) == 512 and hdr != b"\0" * 512:
            try:
                size = tarfile.nti(hdr[124:136])  # type: ignore[attr-defined]
            except (tarfile.HeaderError, ValueError):
                return None  # not a header this pass can read: tarfile's listing decides
            if hdr[156:157] not in (b"x", b"g", b"L", b"K"):  # pax and GNU long-name headers
                n += 1
                if n > MAX_ARCHIVE_MEMBERS:
                    raise _too_many(f"at least {n}", file=name)
            fh.seek((size + 511) // 512 * 512, os.SEEK_CUR)
    return n


_DECOMPRESSORS: tuple[tuple[bytes, Any], ...] = (
    (b"\x1f\x8b", gzip.open),
    (b"BZh", bz2.open),
    (b"\xfd7zXZ\x00", lzma.open),
)


def plain_tar(archive: Path, out: Path, *, name: str, max_bytes: int) -> Path:
    """A compressed tar decompressed to ``out`` (at most ``max_bytes`` plus headers),
    so its headers can be counted and its members read in any order; a plain file as is."""
    with open(archive, "rb") as fh:
        magic = fh.read(6)
    opener = next((o for m, o in _DECOMPRESSORS if magic.startswith(m)), None)
    if opener is None:
        return archive
    cap = max_bytes + max_bytes // 8 + (1 << 20)  # headers and padding on top of the data
    try:
        with opener(archive, "rb") as src, open(out, "wb") as dst:
            written = 0
            while chunk := src.read(1 << 20):
                written += len(chunk)
                if written > cap:
                    raise TooLarge(f"unpacks to more than {max_bytes} bytes", file=name)
                dst.write(chunk)
    except (OSError, EOFError, lzma.LZMAError, zlib.error) as e:
        if isinstance(e, OSError) and e.errno in (errno.ENOSPC, errno.EDQUOT):
            raise
        raise UnsafeUpload(f"the archive is corrupt or truncated ({type(e).__name__})", file=name) from None
    return out


def _member_key(member: str, *, archive: str) -> str:
    """The member's path inside the upload, normalized ("" for the top), without touching
    the disk; refuses one that leaves it."""
    if member in (".", "./"):
        return ""
    try:
        rel = upload_paths.relative_parts(member, file=archive)
    except ImportFailed:
        raise UnsafeUpload(f"member path escapes the archive folder: {member!r:.200}", file=archive) from None
    key = posixpath.normpath(rel.as_posix())
    if key == ".." or key.startswith("../"):
        raise UnsafeUpload(f"member path escapes the archive folder: {member!r:.200}", file=archive)
    return "" if key == "." else key


@dataclass
class ArchiveSource(Source):
    """An archive's upload: its members are listed and checked up front, and each is
    unpacked under ``root`` only when a reader asks for it."""

    archive: Path = field(default=Path())
    handle: Any = None
    """The open ZipFile or TarFile."""
    members: dict[str, Any] = field(default_factory=dict)
    """key (posix path in the upload) -> ZipInfo / TarInfo of each regular file."""
    dirs: set[str] = field(default_factory=set)
    unpacked: set[str] = field(default_factory=set)

    def _key(self, p: Path) -> str | None:
        norm = Path(os.path.normpath(p))
        try:
            return norm.relative_to(self.root).as_posix()
        except ValueError:
            return None

    def _unpack(self, p: Path) -> None:
        key = self._key(p)
        if key is None or key in self.unpacked or key not in self.members:
            return
        info = self.members[key]
        target = self.root / key
        target.parent.mkdir(parents=True, exist_ok=True)
        try:
            if isinstance(self.handle, zipfile.ZipFile):
                src = self.handle.open(info)
            else:
                src = self.handle.extractfile(info)
            with src, open(target, "wb") as out:
                shutil.copyfileobj(src, out, 1 << 20)
        except (zipfile.BadZipFile, zlib.error, tarfile.TarError, EOFError, NotImplementedError) as e:
            raise UnsafeUpload(
                f"member {key!r:.200} is corrupt or truncated ({type(e).__name__})", file=self.archive.name
            ) from None
        except RuntimeError:  # zipfile: "File ... is encrypted, password required"
            raise UnsafeUpload("the archive is encrypted", file=self.archive.name) from None
        except OSError as e:
            if e.errno in (errno.ENOSPC, errno.EDQUOT):
                raise  # the server's disk: a 507, not the upload's fault
            raise UnsafeUpload(
                f"member {key!r:.200} cannot be unpacked ({e.strerror or type(e).__name__})",
                file=self.archive.name,
            ) from None
        self.unpacked.add(key)

    def file(self, base: Path, name: str, *, file: str, row: int | None = None, field: str = "") -> Path:
        rel = upload_paths.relative_parts(name, file=file, row=row, field=field)
        self._unpack(base / rel)
        return super().file(base, name, file=file, row=row, field=field)

    def check(self, p: Path) -> Path:
        self._unpack(p)
        return super().check(p)

    def _under(self, folder: Path) -> list[str]:
        top = self._key(folder)
        if top is None:
            return []
        prefix = "" if top in ("", ".") else top + "/"
        return [k for k in self.members if k.startswith(prefix)]

    def files(self, suffixes: tuple[str, ...] = ()) -> list[Path]:
        found = sorted(self.root / k for k in self._under(self.path))
        return [self.check(p) for p in found if not suffixes or p.suffix.lower() in suffixes]

    def find(self, name: str) -> Path | None:
        direct = self.path / name
        if self._key(direct) in self.members:
            return self.check(direct)
        hits = sorted(self.root / k for k in self._under(self.path) if posixpath.basename(k) == name)
        return self.check(hits[0]) if hits else None

    def glob(self, folder: Path, pattern: str) -> list[Path]:
        top = self._key(folder)
        if top is None:
            return []
        top = "" if top == "." else top
        hits = [
            self.root / k
            for k in self.members
            if posixpath.dirname(k) == top and fnmatch.fnmatchcase(posixpath.basename(k), pattern)
        ]
        return sorted(hits)

    def is_dir(self, p: Path) -> bool:
        key = self._key(p)
        return key is not None and (key in ("", ".") or key in self.dirs)

    def finish(self) -> None:
        used = len(self.unpacked)
        unused = len(self.members) - used
        if unused > UNUSED_ALLOWANCE + MAX_UNUSED_PER_USED * used:
            raise TooLarge(
                f"{unused} of its {len(self.members)} files are not part of the drive (it uses "
                f"{used}); at most {UNUSED_ALLOWANCE} + {MAX_UNUSED_PER_USED} per used file may be "
                "unused: upload the drive's own files",
                file=self.archive.name,
            )

    def close(self) -> None:
        if self.handle is not None:
            self.handle.close()
            self.handle = None


def open_archive(
    archive: Path,
    dest: Path,
    *,
    name: str = "",
    max_bytes: int | None = None,
    progress: Progress | None = None,
) -> ArchiveSource:
    """The upload in ``archive`` as a :class:`ArchiveSource` unpacking under ``dest``:
    counted, listed and checked (paths, links, sizes) now, members unpacked on demand.
    Its ``path`` is the single top-level folder if there is one."""
    limit = MAX_UNCOMPRESSED_BYTES if max_bytes is None else max_bytes
    report = progress or no_progress
    dest.mkdir(parents=True, exist_ok=True)
    root = dest.resolve()
    aname = archive.name
    handle: Any = None
    try:
        if zipfile.is_zipfile(archive):
            count_members(archive, name=aname)
            handle = zipfile.ZipFile(archive)  # ArchiveSource.close closes it
            infos = handle.infolist()
            listed = [
                (i.filename, i, i.is_dir(), stat.S_ISLNK(i.external_attr >> 16), i.file_size) for i in infos
            ]
        elif tarfile.is_tarfile(archive):
            plain = plain_tar(archive, dest.with_name(dest.name + ".tar"), name=aname, max_bytes=limit)
            count_members(plain, name=aname)
            handle = tarfile.open(plain)  # noqa: SIM115 (ArchiveSource.close closes it)
            tinfos = handle.getmembers()
            listed = [(m.name, m, m.isdir(), m.issym() or m.islnk() or m.isdev(), m.size) for m in tinfos]
        else:
            raise UnsafeUpload("not a zip or tar archive", file=aname)
        if len(listed) > MAX_ARCHIVE_MEMBERS:
            raise _too_many(len(listed), file=aname)
        members: dict[str, Any] = {}
        dirs: set[str] = set()
        total = 0
        tick = Ticker(report, "unpack", len(listed))
        for done, (mname, info, is_dir, is_link, size) in enumerate(listed, 1):
            if is_link:
                what = "links are" if isinstance(info, zipfile.ZipInfo) else "links and devices are"
                raise UnsafeUpload(f"{what} not allowed: {mname!r:.200}", file=aname)
            total += size
            if total > limit:
                raise TooLarge(f"unpacks to more than {limit} bytes", file=aname)
            key = _member_key(mname, archive=aname)
            if _ignored(mname) or not key:
                continue
            parent = posixpath.dirname(key)
            while parent:
                dirs.add(parent)
                parent = posixpath.dirname(parent)
            if is_dir:
                dirs.add(key)
            elif isinstance(info, tarfile.TarInfo) and not info.isfile():
                raise UnsafeUpload(f"not a regular file or folder: {mname!r:.200}", file=aname)
            else:
                members[key] = info
            tick(done)
        tick.finish()
        clash = sorted(dirs & set(members))
        if clash:
            raise UnsafeUpload(f"member {clash[0]!r:.200} is both a file and a folder", file=aname)
    except (zipfile.BadZipFile, zlib.error, tarfile.TarError, EOFError, NotImplementedError) as e:
        if handle is not None:
            handle.close()
        raise UnsafeUpload(f"the archive is corrupt or truncated ({type(e).__name__})", file=aname) from None
    except BaseException:
        if handle is not None:
            handle.close()
        raise
    tops = {k.split("/", 1)[0] for k in (*members, *dirs) if not k.startswith(".")}
    if not members and not dirs:
        handle.close()
        raise UnsafeUpload("the archive is empty", file=aname)
    path = root / next(iter(tops)) if len(tops) == 1 and next(iter(tops)) in dirs else root
    return ArchiveSource(
        path=path,
        root=root,
        name=name or archive.stem,
        archive=archive,
        handle=handle,
        members=members,
        dirs=dirs,
    )


def safe_extract(
    archive: Path, dest: Path, *, max_bytes: int | None = None, progress: Progress | None = None
) -> Path:
    """Unpack every member of ``archive`` into ``dest`` (checked as :func:`open_archive`
    checks them); returns the folder holding the content (the single top-level folder if
    there is one). Imports use :func:`open_archive`, which unpacks only what the drive uses."""
    src = open_archive(archive, dest, max_bytes=max_bytes, progress=progress)
    try:
        for key in src.members:
            src.check(src.root / key)
    finally:
        src.close()
    return src.path
