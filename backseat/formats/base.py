"""What a drive format declares (:class:`DriveFormat`), what its reader is given
(:class:`Source`) and what it returns (:class:`Imported`)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from backseat.drive import Drive
from backseat.formats import paths
from backseat.formats.options import ImportOptions
from backseat.formats.progress import Progress


@dataclass
class Imported:
    """A validated drive in core format at ``path`` plus labels it carried."""

    path: Path
    drive: Drive
    """Telemetry (frames not loaded)."""
    source_format: str
    labels: dict[str, np.ndarray] = field(default_factory=dict)
    """annotator name -> (N,) corrections in degrees, NaN where unlabeled."""
    meta: dict[str, Any] = field(default_factory=dict)


@dataclass
class Source:
    """What was uploaded: ``path`` (a folder, or a single file) inside ``root``, the
    upload's own tree. Every file a reader opens comes through :meth:`file`,
    :meth:`files`, :meth:`find` or :meth:`glob`, so it resolves inside ``root`` (and an
    archive's source, :class:`backend.importers.archive.ArchiveSource`, unpacks only the
    members a reader asks for)."""

    path: Path
    root: Path
    name: str = ""
    """The upload's name (an archive's or folder's), for a drive named after nothing better."""

    @classmethod
    def of(cls, path: Path, *, name: str = "") -> Source:
        root = path if path.is_dir() else path.parent
        return cls(path=path, root=root.resolve(), name=name or path.stem)

    def default_name(self, folder: Path, fallback: str) -> str:
        """A drive's name when none is given: ``folder``'s, unless it is the upload's
        scratch root (then the upload's own name)."""
        if folder.resolve() != self.root and folder.name:
            return folder.name
        return self.name or fallback

    def rel(self, p: Path) -> str:
        """``p`` as named inside the upload (never a server path)."""
        try:
            return p.relative_to(self.root).as_posix()
        except ValueError:
            try:
                return p.resolve().relative_to(self.root).as_posix()
            except (ValueError, OSError, RuntimeError):
                return p.name

    def file(self, base: Path, name: str, *, file: str, row: int | None = None, field: str = "") -> Path:
        """The file a record names, ``name`` relative to ``base``, confined to the upload."""
        return paths.resolve(self.root, base, name, file=file, row=row, field=field)

    def check(self, p: Path) -> Path:
        """``p`` (found by listing the upload) resolved inside it, links followed."""
        return paths.inside(self.root, p, name=self.rel(p), file=self.rel(p))

    def files(self, suffixes: tuple[str, ...] = ()) -> list[Path]:
        """Every regular file of the upload (the single file when ``path`` is one); only
        those whose name ends in one of ``suffixes`` (lower case) when given."""
        if self.path.is_file():
            found = [self.path]
        else:
            found = [p for p in sorted(self.path.rglob("*")) if p.is_file()]
        return [self.check(p) for p in found if not suffixes or p.suffix.lower() in suffixes]

    def glob(self, folder: Path, pattern: str) -> list[Path]:
        """The files directly in ``folder`` (of the upload) matching ``pattern``, sorted;
        not opened yet: pass each to :meth:`check` or :meth:`file` before reading it."""
        return [p for p in sorted(folder.glob(pattern)) if p.is_file() or p.is_symlink()]

    def is_dir(self, p: Path) -> bool:
        return p.is_dir()

    def finish(self) -> None:
        """Called once the reader is done, before the drive is accepted (an archive
        refuses one whose members are mostly unused)."""

    def close(self) -> None:
        """Called when the import is over, read or failed."""

    def find(self, name: str) -> Path | None:
        """The upload's file called ``name``: at the top, else the first found below."""
        if self.path.is_file():
            return self.check(self.path) if self.path.name == name else None
        direct = self.path / name
        if direct.is_file():
            return self.check(direct)
        hits = sorted(p for p in self.path.rglob(name) if p.is_file())
        return self.check(hits[0]) if hits else None


Reader = Callable[[Source, Path, ImportOptions, Progress], Imported]
"""read(source, out folder, options, progress) -> the drive written to ``out``."""


@dataclass(frozen=True)
class DriveFormat:
    """One import format, declared once: the server lists it (GET /api/drive-formats),
    the upload form, the REST route and the CLI read it."""

    name: str
    label: str
    """One line for a menu."""
    description: str
    """What to upload."""
    accept: tuple[str, ...]
    """File patterns an upload of this format has (extensions or MIME types)."""
    read: Reader
    multiple: bool = False
    """The form offers several files (a video and its CSV). Any upload may be several parts
    named with their relative paths (``IMG/x.jpg``); a browser's file picker sends bare names."""
    folder_only: bool = False
    """The drive is a folder: a single file must be an archive of it."""
    refuses: Mapping[str, str] = field(default_factory=dict)
    """option -> why the format cannot honour it; every other option is honoured."""
    notes: Mapping[str, str] = field(default_factory=dict)
    """honoured option -> when it applies (e.g. fps only without timestamps)."""

    def honours(self, option: str) -> bool:
        return option not in self.refuses
