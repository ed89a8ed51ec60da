"""``udacity``: the Udacity simulator's ``driving_log.csv`` (no header, 7 columns center,
left, right, steering, throttle, brake, speed; steering normalized to [-1, 1], positive =
right) with its ``IMG/`` folder beside it. The recorder writes the recording machine's
absolute paths, so only an image's file name counts: ``IMG/<name>`` in the upload.
Timestamps come from the image names (``center_YYYY_MM_DD_HH_MM_SS_mmm.jpg``), else from
``fps``. Every image the log names must be in the upload, unless ``telemetry_only``.
A 15-column file is the authors' variant (:mod:`backseat.formats.authors`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from backseat.authors_csv import parse_stamp
from backseat.formats import authors
from backseat.formats.base import DriveFormat, Imported, Source
from backseat.formats.errors import ImportFailed
from backseat.formats.images import FrameWriter
from backseat.formats.options import ImportOptions
from backseat.formats.progress import Progress, Ticker
from backseat.formats.telemetry import check_times, number, refuse_if, steering_to_normalized, write_drive
from backseat.formats.text import csv_rows, read_text

MISSING_SHOWN = 5
"""Missing images named in the error."""


def basename(raw: str) -> str:
    return raw.strip().replace("\\", "/").rsplit("/", 1)[-1]


def missing_images(
    src: Source, base: Path, names: list[str], rows: list[int], *, file: str, field: str, where: str
) -> list[Path]:
    """The images ``names`` (relative to ``base``), confined to the upload; every one must
    be there, or the import fails with how many are not and the first few names."""
    paths = [src.file(base, n, file=file, row=r, field=field) for n, r in zip(names, rows, strict=True)]
    gone = [(n, r) for p, n, r in zip(paths, names, rows, strict=True) if not p.is_file()]
    if gone:
        shown = ", ".join(f"{where}{n}" for n, _ in gone[:MISSING_SHOWN])
        more = f" and {len(gone) - MISSING_SHOWN} more" if len(gone) > MISSING_SHOWN else ""
        raise ImportFailed(
            f"{len(gone)} of the {len(names)} images it names are not in the upload: {shown}{more}. "
            f"Upload the images with it, or import the telemetry alone (telemetry_only)",
            file=file,
            row=gone[0][1],
            field=field,
        )
    return paths


def read(src: Source, out: Path, opts: ImportOptions, progress: Progress) -> Imported:
    log = src.check(src.path) if src.path.is_file() else src.find("driving_log.csv")
    if log is None:
        raise ImportFailed("driving_log.csv not found in the upload", file="driving_log.csv")
    fname = log.name
    rows = [(i, r) for i, r in csv_rows(read_text(log, file=fname), file=fname) if any(c.strip() for c in r)]
    if not rows:
        raise ImportFailed("no rows", file=fname)
    if rows[0][1] and rows[0][1][0].strip().lower() == "center":
        rows = rows[1:]  # tolerate the header some recorders write
        if not rows:
            raise ImportFailed("no rows after the header", file=fname)
    ncol = len(rows[0][1])
    if ncol not in (7, 15):
        raise ImportFailed(
            f"{ncol} columns; expected 7 (Udacity) or 15 (authors)", file=fname, row=rows[0][0]
        )
    if ncol == 15:
        return authors.read(src, out, opts, progress)
    refuse_if(
        opts,
        annotator="a 7-column driving_log.csv carries no labels (the authors' 15-column variant does); "
        "leave it empty",
    )
    steer, speed, t, linenos, names = [], [], [], [], []
    tick = Ticker(progress, "telemetry", len(rows))
    for k, (lineno, r) in enumerate(rows):
        tick(k)
        if len(r) != 7:
            raise ImportFailed(f"{len(r)} columns, expected 7", file=fname, row=lineno)
        steer.append(number(r[3], file=fname, row=lineno, name="steering"))
        speed.append(number(r[6], file=fname, row=lineno, name="speed"))
        names.append(basename(r[0]))
        linenos.append(lineno)
        t.append(parse_stamp(names[-1]))
    tick.finish()
    theta = steering_to_normalized(np.asarray(steer), opts, file=fname, rows=linenos)
    if all(v is not None for v in t):
        refuse_if(
            opts,
            fps="every image name carries its timestamp (center_YYYY_MM_DD_HH_MM_SS_mmm.jpg); leave it empty",
        )
        ts = np.asarray(t, dtype=np.float64)
        check_times(ts, file=fname, rows=linenos, name="center")
        ts = ts - ts[0]
    else:
        ts = np.arange(len(rows)) / (opts.fps or 10.0)
    writer = FrameWriter(out / "frames")
    has_images = not opts.telemetry_only
    if has_images:
        img_dir = log.parent / "IMG"
        paths = missing_images(src, img_dir, names, linenos, file=fname, field="center", where="IMG/")
        tick = Ticker(progress, "frames", len(names))
        for i, (lineno, name, path) in enumerate(zip(linenos, names, paths, strict=True)):
            writer.add_file(i, path, name=name, file=f"IMG/{name}", row=lineno, field="center")
            tick(i + 1)
    meta: dict[str, Any] = {"name": opts.name or src.default_name(log.parent, "udacity"), "source": "udacity"}
    if writer.resized:
        meta["resized_frames"] = writer.resized
    drive = write_drive(
        out,
        theta=theta,
        t=ts,
        speed=np.asarray(speed),
        frames=has_images,
        theta_max_deg=opts.theta_max,
        meta=meta,
    )
    return Imported(out, drive, "udacity", {}, meta)


FORMAT = DriveFormat(
    name="udacity",
    label="Udacity driving_log.csv + IMG/ (.zip)",
    description="driving_log.csv (7 columns, no header) with its IMG/ folder, zipped; steering in [-1, 1] "
    "by default. Every image the log names must be there, unless you import telemetry only. (Over the "
    "API, the CSV and the IMG/… files may also be sent as parts named with their paths.)",
    accept=(".zip", ".tar", ".tgz", ".gz", ".csv"),
    read=read,
    notes={
        "fps": "Only for image names without timestamps (center_YYYY_MM_DD_HH_MM_SS_mmm.jpg).",
        "annotator": "Only for the authors' 15-column variant.",
    },
)
