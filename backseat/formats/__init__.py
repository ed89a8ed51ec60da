"""Drive formats: read a recorded drive in any supported format into the core format
(:mod:`backseat.drive`), with no database or web stack, so a notebook can read a Udacity
or Donkeycar drive as the server does::

    from backseat.formats import ImportOptions, read_drive
    imp = read_drive(Path("my_tub"), Path("out"), ImportOptions(format="donkey"))
    Drive.load(imp.path)

The registry (:data:`FORMATS`) is the one list of formats: each module declares its
name, file patterns, the options it refuses (and why) and its reader. The server serves
it (GET /api/drive-formats); the upload form, the REST route and the CLI read it. Adding a
format is one module here plus its entry below and its tests.

Every error is an :class:`ImportFailed` (or a subclass) naming the file, row and field;
every path a drive names resolves inside the upload (:mod:`backseat.formats.paths`).
"""

from __future__ import annotations

from pathlib import Path

from backseat.formats import authors, core_format, donkey, udacity, video
from backseat.formats.base import DriveFormat, Imported, Source
from backseat.formats.errors import ImportFailed, OptionRefused, TooLarge, UnsafeUpload
from backseat.formats.options import (
    DEFAULT_FORMAT,
    OPTION_FIELDS,
    OPTION_NAMES,
    UNITS,
    ImportOptions,
    options_given,
)
from backseat.formats.progress import Progress, Ticker, no_progress

FORMATS: dict[str, DriveFormat] = {
    f.name: f for f in (core_format.FORMAT, udacity.FORMAT, authors.FORMAT, donkey.FORMAT, video.FORMAT)
}
FORMAT_NAMES: tuple[str, ...] = tuple(FORMATS)
assert DEFAULT_FORMAT in FORMATS

__all__ = [
    "DEFAULT_FORMAT",
    "FORMATS",
    "FORMAT_NAMES",
    "OPTION_FIELDS",
    "OPTION_NAMES",
    "UNITS",
    "DriveFormat",
    "ImportFailed",
    "ImportOptions",
    "Imported",
    "OptionRefused",
    "Progress",
    "Source",
    "Ticker",
    "TooLarge",
    "UnsafeUpload",
    "check_options",
    "options_given",
    "read_drive",
]


def check_options(opts: ImportOptions) -> None:
    """Refuse (:class:`OptionRefused`, every one at once) the given options that
    ``opts.format`` cannot honour, and a format that is not registered."""
    fmt = FORMATS.get(opts.format)
    if fmt is None:
        raise UnsafeUpload(f"format {opts.format!r} is not one of {', '.join(FORMATS)}", field="format")
    bad = [(k, fmt.refuses[k]) for k in options_given(opts) if k in fmt.refuses]
    if bad:
        raise OptionRefused(bad)


def read_drive(
    src: Path | Source, out: Path, opts: ImportOptions, progress: Progress | None = None
) -> Imported:
    """Read ``src`` (a folder, or a single file for the CSV formats) into ``out`` in core
    format. Every path it names must resolve inside ``src`` (a folder) or ``src``'s folder."""
    source = src if isinstance(src, Source) else Source.of(src)
    try:
        return _read(source, out, opts, progress)
    finally:
        source.close()


def _read(source: Source, out: Path, opts: ImportOptions, progress: Progress | None) -> Imported:
    check_options(opts)
    fmt = FORMATS[opts.format]
    if opts.theta_max_deg is not None and not (0 < opts.theta_max_deg <= 90):
        raise ImportFailed(f"theta_max_deg={opts.theta_max_deg} must be in (0, 90]", field="theta_max_deg")
    if opts.steering_sign not in (1, -1):
        raise ImportFailed(f"steering_sign={opts.steering_sign} must be 1 or -1", field="steering_sign")
    if source.path.is_file() and fmt.folder_only:
        raise UnsafeUpload(
            f"not a zip or tar archive; a {fmt.name} drive is a folder, upload it zipped",
            file=source.path.name,
        )
    out.mkdir(parents=True, exist_ok=True)
    imp = fmt.read(source, out, opts, progress or no_progress)
    if len(imp.drive) == 0:
        raise ImportFailed("the drive has no frames", file=source.path.name)
    source.finish()
    return imp
