"""``backseat``: the core's own drive folder (drive.json, telemetry.csv, frames/, and the
simulator's per-annotator labels/<annotator>.csv), uploaded as a zip or tar."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np

from backseat.drive import Drive, DriveFormatError
from backseat.formats.base import DriveFormat, Imported, Source
from backseat.formats.errors import ImportFailed
from backseat.formats.images import FrameWriter
from backseat.formats.options import ImportOptions
from backseat.formats.progress import Progress, Ticker
from backseat.formats.telemetry import number
from backseat.formats.text import csv_dicts, read_text


def read(src: Source, out: Path, opts: ImportOptions, progress: Progress) -> Imported:
    doc_path = src.find("drive.json")
    if doc_path is None:
        raise ImportFailed("drive.json not found (a core drive folder)", file="drive.json")
    root = doc_path.parent
    prefix = src.rel(root)
    prefix = "" if prefix in ("", ".") else prefix + "/"
    tel_path = src.file(root, "telemetry.csv", file=f"{prefix}telemetry.csv")
    for p, name in ((doc_path, "drive.json"), (tel_path, "telemetry.csv")):
        if p.is_file():
            read_text(p, file=prefix + name)  # UTF-8 and not binary, before the core reader opens it
    try:
        drive = Drive.load(root, frames=False)
    except DriveFormatError as e:
        raise ImportFailed(str(e).replace(str(root) + "/", prefix)) from None
    except (UnicodeError, csv.Error) as e:
        raise ImportFailed(f"not a valid CSV: {e}", file=prefix + "telemetry.csv") from None
    except (ValueError, RecursionError):  # json: nested too deep, or an integer over 4300 digits
        raise ImportFailed("not JSON this reader can use", file=prefix + "drive.json") from None
    doc = json.loads(read_text(doc_path, file=prefix + "drive.json"))
    has_frames = bool(doc.get("frames"))
    writer = FrameWriter(out / "frames")
    if has_frames:
        n = len(drive)
        frames_dir = src.file(root, "frames", file=f"{prefix}frames/")
        present = src.glob(frames_dir, "*.jpg") if src.is_dir(frames_dir) else []
        if len(present) != n:
            raise ImportFailed(
                f"{len(present)} images in frames/ but telemetry.csv has {n} rows",
                file=f"{prefix}frames/",
                field="frames",
            )
        tick = Ticker(progress, "frames", n)
        for i in range(n):
            name = f"{i:06d}.jpg"
            where = f"{prefix}frames/{name}"
            path = src.file(frames_dir, name, file=where, row=i + 2, field="image")
            writer.add_file(i, path, name=name, file=where, row=i + 2, field="image")
            tick(i + 1)
    shutil.copy(tel_path, out / "telemetry.csv")
    meta = dict(drive.meta)
    if opts.name:
        meta["name"] = opts.name
    if writer.resized:
        meta["resized_frames"] = writer.resized
    doc["meta"] = meta
    (out / "drive.json").write_text(json.dumps(doc, indent=2))
    labels: dict[str, np.ndarray] = {}
    lab_dir = root / "labels"
    if src.is_dir(lab_dir):
        for p in src.glob(lab_dir, "*.csv"):
            where = f"{prefix}labels/{p.name}"
            labels[p.stem] = _frame_labels(src.check(p), len(drive), file=where)
    return Imported(out, drive, "backseat", labels, meta)


def _frame_labels(path: Path, n: int, *, file: str) -> np.ndarray:
    """The simulator's per-annotator labels: header frame,t,correction_deg."""
    out = np.full(n, np.nan)
    header, rows = csv_dicts(read_text(path, file=file), file=file)
    if not {"frame", "correction_deg"} <= set(header):
        raise ImportFailed("header must contain frame and correction_deg", file=file, row=1)
    for row_no, row in rows:
        v = number(row.get("frame"), file=file, row=row_no, name="frame")
        if not (0 <= v < n) or v != int(v):
            raise ImportFailed(
                f"frame {v:g} is not an integer in [0, {n})", file=file, row=row_no, field="frame"
            )
        out[int(v)] = number(row.get("correction_deg"), file=file, row=row_no, name="correction_deg")
    return out


FORMAT = DriveFormat(
    name="backseat",
    label="Backseat core drive (folder as .zip)",
    description="A zip of a drive folder: drive.json, telemetry.csv and frames/000000.jpg…",
    accept=(".zip", ".tar", ".tgz", ".gz"),
    read=read,
    folder_only=True,
    refuses={
        "theta_max_deg": "the core format records theta_max_deg in drive.json; leave it empty",
        "steering_units": "the core format records its own units (theta normalized to [-1, 1] by "
        "drive.json's theta_max_deg); leave it empty",
        "steering_sign": "the core format records its own sign convention (positive = steer right); "
        "leave it at 1",
        "fps": "the core format records every frame's timestamp in telemetry.csv; leave it empty",
        "annotator": "a core drive's labels are named by their files (labels/<annotator>.csv); "
        "leave it empty",
        "telemetry_only": "drive.json's frames flag says whether the drive has images; leave it off",
    },
)
