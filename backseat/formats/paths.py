"""The one resolver for every path an upload names (CSV image columns, tub records, video
and CSV files found in a folder, archive members): it resolves inside the upload's own
tree, following links, or the import fails. The refusal is the same whether or not the
outside path exists, so an answer never tells anything about the server's files."""

from __future__ import annotations

import re
from pathlib import Path, PurePosixPath

from backseat.formats.errors import ImportFailed

_DRIVE_LETTER = re.compile(r"^[A-Za-z]:")
MAX_NAME = 255
"""Bytes in one path component (what file systems allow)."""
MAX_PATH = 4096


def outside(name: str, *, file: str, row: int | None = None, field: str = "") -> ImportFailed:
    return ImportFailed(
        f"{name!r} is not a path inside the upload (paths are relative to it and stay in it)",
        file=file,
        row=row,
        field=field,
    )


def relative_parts(name: str, *, file: str, row: int | None = None, field: str = "") -> PurePosixPath:
    """``name`` as a relative POSIX path (backslashes are separators), refusing absolute
    paths, drive letters, NUL bytes and empty names."""
    if not name or "\0" in name:
        raise outside(name, file=file, row=row, field=field)
    p = PurePosixPath(name.replace("\\", "/"))
    if p.is_absolute() or _DRIVE_LETTER.match(name) or not p.parts:
        raise outside(name, file=file, row=row, field=field)
    if len(name) > MAX_PATH or any(
        len(part.encode("utf-8", "surrogateescape")) > MAX_NAME for part in p.parts
    ):
        raise ImportFailed(f"{name[:80]!r}... is too long for a file name", file=file, row=row, field=field)
    return p


def inside(root: Path, path: Path, *, name: str, file: str, row: int | None = None, field: str = "") -> Path:
    """``path`` resolved (links followed); refused unless it is ``root`` or below it."""
    try:
        real = path.resolve()
    except (OSError, RuntimeError):  # a link loop
        raise outside(name, file=file, row=row, field=field) from None
    if not real.is_relative_to(root.resolve()):
        raise outside(name, file=file, row=row, field=field)
    return real


def resolve(root: Path, base: Path, name: str, *, file: str, row: int | None = None, field: str = "") -> Path:
    """The file a record names: ``name`` relative to ``base`` (a folder of the upload),
    resolved inside ``root`` or an :class:`ImportFailed` naming the record and field."""
    rel = relative_parts(name, file=file, row=row, field=field)
    return inside(root, base / rel, name=name, file=file, row=row, field=field)
