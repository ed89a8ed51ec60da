"""Drive importers: turn an uploaded file or folder in one of the supported formats into
a core-format drive directory (:mod:`backseat.drive`) in a scratch folder, plus any labels
it carries. Nothing here touches the database or storage; :mod:`backend.services.drives`
moves a finished import into place atomically.

Formats (``format`` option):

- ``backseat``: the core's own directory (drive.json, telemetry.csv, frames/).
- ``udacity``: ``driving_log.csv`` (no header, 7 columns center,left,right,steering,
  throttle,brake,speed; steering normalized to [-1, 1], positive = right) with ``IMG/``.
  Timestamps come from the image names (``center_YYYY_MM_DD_HH_MM_SS_mmm.jpg``), else from
  ``fps``.
- ``authors``: the paper authors' 15-column variant; telemetry-only (their images were never
  published), the correction column imports as an annotator's labels.
- ``donkey``: Donkeycar tub v2 (``manifest.json`` + ``catalog_*.catalog`` + ``images/``),
  skipping ``deleted_indexes``; ``user/angle`` in [-1, 1].
- ``video``: a video file plus a CSV of per-frame telemetry with a header containing
  ``theta`` or ``steering`` and optionally ``t``, ``speed``, ``x``, ``y``, ``yaw``.

Options (:class:`ImportOptions`): each format honours some and refuses the rest
(:data:`REFUSED_OPTIONS`, :func:`check_options`); an option is never dropped silently. ``fps``
is honoured only by a source without timestamps, so a source that has them refuses it once
it has been read. Refusals are :class:`OptionRefused` naming the form field.

Progress: ``progress(stage, done, total)`` is called through :class:`Ticker`, at the start
of each long stage, every few percent or ~0.25 s, and at its end.

Every error is an :class:`ImportFailed` naming the file, row and field.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import shutil
import stat
import tarfile
import time
import zipfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any, Literal

import numpy as np

from backseat.drive import FORMAT as DRIVE_FORMAT
from backseat.drive import TELEMETRY_FIELDS, Drive, DriveFormatError

FORMATS = ("backseat", "udacity", "authors", "donkey", "video")
Format = Literal["backseat", "udacity", "authors", "donkey", "video"]
Units = Literal["normalized", "degrees", "radians"]

MAX_ARCHIVE_MEMBERS = 500_000
MAX_UNCOMPRESSED_BYTES = 20 * 1024**3
MAX_IMAGE_BYTES = 20 * 1024**2

Progress = Callable[[str, int, int], None]
"""progress(stage, done, total)"""


class ImportFailed(ValueError):
    """A drive cannot be imported. ``file``/``row``/``field`` locate the problem."""

    def __init__(
        self, message: str, *, file: str = "", row: int | None = None, field: str = "", status: int = 422
    ) -> None:
        self.file, self.row, self.field, self.status = file, row, field, status
        where = ", ".join(
            p
            for p in (file, f"row {row}" if row is not None else "", f"field {field!r}" if field else "")
            if p
        )
        self.location = ":".join(str(p) for p in (file, row, field) if p not in ("", None))
        super().__init__(f"{where}: {message}" if where else message)


class OptionRefused(ImportFailed):
    """An import option the format cannot honour; ``refused`` is [(form field, why)]."""

    def __init__(self, refused: list[tuple[str, str]]) -> None:
        self.refused = [(f"body.{name}", why) for name, why in refused]
        super().__init__("; ".join(f"{name}: {why}" for name, why in self.refused))
        self.location = self.refused[0][0]


@dataclass
class ImportOptions:
    format: Format = "backseat"
    name: str = ""
    theta_max_deg: float = 50.0
    steering_units: Units | None = None
    """None: the format's documented default (normalized for every supported format)."""
    steering_sign: Literal[1, -1] = 1
    """-1 when the source's positive steering means left."""
    fps: float = 0.0
    """Frame rate when the source has no timestamps (0: the format's default)."""
    annotator: str = ""
    """Name of the annotator imported labels belong to (authors format)."""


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


def _noop(stage: str, done: int, total: int) -> None:
    return None


# ---------------------------------------------------------------- options

OPTION_NAMES = ("theta_max_deg", "steering_units", "steering_sign", "fps", "annotator")

REFUSED_OPTIONS: dict[str, dict[str, str]] = {
    "backseat": {
        "theta_max_deg": "the core format records theta_max_deg in drive.json; leave it empty",
        "steering_units": "the core format records its own units (theta normalized to [-1, 1] by "
        "drive.json's theta_max_deg); leave it empty",
        "steering_sign": "the core format records its own sign convention (positive = steer right); "
        "leave it at 1",
        "fps": "the core format records every frame's timestamp in telemetry.csv; leave it empty",
        "annotator": "a core drive's labels are named by their files (labels/<annotator>.csv); "
        "leave it empty",
    },
    "udacity": {},
    "authors": {
        "steering_units": "the authors' CSV records its own units (steering normalized to [-1, 1], "
        "corrections in degrees); leave it empty",
        "fps": "the authors' CSV times every row by its image name's timestamp; leave it empty",
    },
    "donkey": {"annotator": "a Donkeycar tub carries no labels; leave it empty"},
    "video": {"annotator": "a video and its telemetry CSV carry no labels; leave it empty"},
}
"""format -> {option: why it is refused}. Not listed: honoured (``fps`` only by a source
without timestamps, ``annotator`` by udacity only for the authors' 15-column variant)."""


def options_given(opts: ImportOptions, *, theta_max_deg_given: bool = False) -> list[str]:
    """The options whose value asks for something: not empty, not the neutral sign 1 or fps 0.
    ``theta_max_deg`` always has a value, so only the caller knows whether it was given."""
    given = {
        "theta_max_deg": theta_max_deg_given,
        "steering_units": opts.steering_units is not None,
        "steering_sign": opts.steering_sign != 1,
        "fps": opts.fps != 0,
        "annotator": bool(opts.annotator),
    }
    return [k for k in OPTION_NAMES if given[k]]


def check_options(opts: ImportOptions, *, theta_max_deg_given: bool = False) -> None:
    """Refuse (OptionRefused, 422) the given options that ``opts.format`` cannot honour."""
    refused = REFUSED_OPTIONS.get(opts.format, {})
    bad = [
        (k, refused[k]) for k in options_given(opts, theta_max_deg_given=theta_max_deg_given) if k in refused
    ]
    if bad:
        raise OptionRefused(bad)


def _refuse_if(opts: ImportOptions, **why: str) -> None:
    """Refuse those of the options named in ``why`` that were given (found out while reading)."""
    given = options_given(opts)
    bad = [(k, w) for k, w in why.items() if k in given]
    if bad:
        raise OptionRefused(bad)


# ---------------------------------------------------------------- progress

PROGRESS_INTERVAL_S = 0.25


class Ticker:
    """Reports one stage's progress: at the start, then whenever ``every`` more items are
    done (2% of the total, at least 50) or ``interval`` seconds have passed, and at the end."""

    def __init__(
        self,
        progress: Progress,
        stage: str,
        total: int,
        *,
        interval: float = PROGRESS_INTERVAL_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.progress, self.stage, self.total = progress, stage, total
        self.every = max(50, total // 50)
        self.interval, self.clock = interval, clock
        self.last_done = 0
        self.last_t = clock()
        progress(stage, 0, total)

    def __call__(self, done: int) -> None:
        if done <= self.last_done:
            return
        now = self.clock()
        if done >= self.total or done - self.last_done >= self.every or now - self.last_t >= self.interval:
            self.last_done, self.last_t = done, now
            self.progress(self.stage, done, self.total)

    def finish(self) -> None:
        """The final report, if the last item's was not made yet."""
        if self.last_done < self.total:
            self.last_done = self.total
            self.progress(self.stage, self.total, self.total)


# ---------------------------------------------------------------- archives


def safe_extract(
    archive: Path, dest: Path, *, max_bytes: int = MAX_UNCOMPRESSED_BYTES, progress: Progress | None = None
) -> Path:
    """Unpack a zip or tar into ``dest``, refusing members that escape it (zip slip), links,
    too many members and too many bytes. Returns the folder holding the content (the single
    top-level folder if there is one). Reports stage ``unpack`` in members."""
    report = progress or _noop
    dest.mkdir(parents=True, exist_ok=True)
    root = dest.resolve()
    name = archive.name

    def check(member: str, size: int, total: int, count: int) -> None:
        p = PurePosixPath(member.replace("\\", "/"))
        if p.is_absolute() or ".." in p.parts or (root / p).resolve() != (root / p).resolve():
            raise ImportFailed(f"member path escapes the archive folder: {member!r}", file=name, status=400)
        if not (root / p).resolve().is_relative_to(root):
            raise ImportFailed(f"member path escapes the archive folder: {member!r}", file=name, status=400)
        if count > MAX_ARCHIVE_MEMBERS:
            raise ImportFailed(f"more than {MAX_ARCHIVE_MEMBERS} members", file=name, status=413)
        if total > max_bytes:
            raise ImportFailed(f"unpacks to more than {max_bytes} bytes", file=name, status=413)

    if zipfile.is_zipfile(archive):
        with zipfile.ZipFile(archive) as zf:
            total = 0
            infos = zf.infolist()
            for count, info in enumerate(infos, 1):
                if stat.S_ISLNK(info.external_attr >> 16):  # a Unix symlink stored in the zip
                    raise ImportFailed(f"links are not allowed: {info.filename!r}", file=name, status=400)
                total += info.file_size
                check(info.filename, info.file_size, total, count)
            tick = Ticker(report, "unpack", len(infos))
            for done, info in enumerate(infos, 1):
                tick(done - 1)
                target = root / info.filename.replace("\\", "/")
                if info.is_dir():
                    target.mkdir(parents=True, exist_ok=True)
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                with zf.open(info) as src, open(target, "wb") as out:
                    shutil.copyfileobj(src, out, 1 << 20)
            tick.finish()
    elif tarfile.is_tarfile(archive):
        with tarfile.open(archive) as tf:
            total = 0
            members = tf.getmembers()
            for count, m in enumerate(members, 1):
                if m.issym() or m.islnk() or m.isdev():
                    raise ImportFailed(
                        f"links and devices are not allowed: {m.name!r}", file=name, status=400
                    )
                total += m.size
                check(m.name, m.size, total, count)
            tick = Ticker(report, "unpack", len(members))

            def counted() -> Iterator[tarfile.TarInfo]:
                for done, m in enumerate(members):
                    tick(done)
                    yield m

            tf.extractall(root, members=counted(), filter="data")
            tick.finish()
    else:
        raise ImportFailed("not a zip or tar archive", file=name, status=400)
    entries = [p for p in root.iterdir() if not p.name.startswith(("__MACOSX", "."))]
    if len(entries) == 1 and entries[0].is_dir():
        return entries[0]
    return root


def is_archive(path: Path) -> bool:
    return zipfile.is_zipfile(path) or tarfile.is_tarfile(path)


# ---------------------------------------------------------------- helpers


def steering_to_normalized(
    values: np.ndarray, opts: ImportOptions, *, file: str, rows: list[int]
) -> np.ndarray:
    units = opts.steering_units or "normalized"
    v = np.asarray(values, dtype=np.float64) * opts.steering_sign
    if units == "degrees":
        v = v / opts.theta_max_deg
    elif units == "radians":
        v = np.degrees(v) / opts.theta_max_deg
    bad = ~np.isfinite(v) | (np.abs(v) > 1.0 + 1e-6)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raw = float(values[i])
        hint = (
            f"expected [-1, 1] ({units}); use steering_units=degrees if the column is in degrees"
            if units == "normalized"
            else f"more than theta_max_deg={opts.theta_max_deg} ({units})"
        )
        raise ImportFailed(f"steering {raw!r} is not valid: {hint}", file=file, row=rows[i], field="steering")
    return np.clip(v, -1.0, 1.0)


def _float(raw: object, *, file: str, row: int, name: str) -> float:
    """A finite number from a CSV cell or a JSON value (not a bool, list or missing cell)."""
    if raw is None:
        raise ImportFailed("missing", file=file, row=row, field=name)
    if isinstance(raw, bool) or not isinstance(raw, str | int | float):
        raise ImportFailed(f"{raw!r} is not a number", file=file, row=row, field=name)
    try:
        v = float(raw)
    except (ValueError, OverflowError):
        raise ImportFailed(f"{raw!r} is not a number", file=file, row=row, field=name) from None
    if not math.isfinite(v):
        raise ImportFailed(f"{raw!r} is not finite", file=file, row=row, field=name)
    return v


def _is_int(v: object) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def check_times(t: np.ndarray, *, file: str, rows: list[int], name: str = "t") -> None:
    if len(t) > 1:
        d = np.diff(t)
        if not np.all(d > 0):
            i = int(np.flatnonzero(d <= 0)[0]) + 1
            raise ImportFailed(
                f"timestamp {t[i]:.3f} is not after the previous row's {t[i - 1]:.3f}",
                file=file,
                row=rows[i],
                field=name,
            )


def copy_image(src: Path, dst: Path, *, file: str, row: int, field_name: str = "image") -> None:
    """Validate an image (exists, not empty, decodes) and store it as JPEG."""
    import cv2

    if not src.is_file():
        raise ImportFailed(f"image {src.name!r} is missing", file=file, row=row, field=field_name)
    size = src.stat().st_size
    if size == 0:
        raise ImportFailed(f"image {src.name!r} is empty (0 bytes)", file=file, row=row, field=field_name)
    if size > MAX_IMAGE_BYTES:
        raise ImportFailed(f"image {src.name!r} is larger than {MAX_IMAGE_BYTES} bytes", file=file, row=row)
    data = src.read_bytes()
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise ImportFailed(
            f"image {src.name!r} is corrupt (cannot be decoded)", file=file, row=row, field=field_name
        )
    if data[:3] == b"\xff\xd8\xff":
        dst.write_bytes(data)
    else:
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 92])
        dst.write_bytes(buf.tobytes())


def write_drive(
    out: Path,
    *,
    theta: np.ndarray,
    t: np.ndarray,
    speed: np.ndarray | None = None,
    pose: np.ndarray | None = None,
    frames: bool,
    theta_max_deg: float,
    meta: dict[str, Any],
) -> Drive:
    """telemetry.csv + drive.json in core format (frames already written to out/frames)."""
    n = len(theta)
    try:
        drive = Drive(
            theta=theta,
            t=t,
            speed=np.zeros(n) if speed is None else speed,
            pose=np.zeros((n, 3)) if pose is None else pose,
            theta_max_deg=theta_max_deg,
            meta=meta,
        )
    except DriveFormatError as e:
        raise ImportFailed(str(e), file="telemetry") from None
    (out / "frames").mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(TELEMETRY_FIELDS)
    for i in range(n):
        x, y, yaw = (float(v) for v in drive.pose[i])
        w.writerow(
            [
                f"{drive.t[i]:.6f}",
                f"{drive.theta[i]:.6f}",
                f"{drive.speed[i]:.4f}",
                f"{x:.4f}",
                f"{y:.4f}",
                f"{yaw:.6f}",
            ]
        )
    (out / "telemetry.csv").write_text(buf.getvalue())
    doc = {
        "format": DRIVE_FORMAT,
        "theta_max_deg": theta_max_deg,
        "fps": drive.fps,
        "frames": frames,
        "meta": meta,
    }
    (out / "drive.json").write_text(json.dumps(doc, indent=2))
    return drive


def find_file(root: Path, name: str) -> Path | None:
    direct = root / name
    if direct.is_file():
        return direct
    hits = sorted(root.rglob(name))
    return hits[0] if hits else None


# ---------------------------------------------------------------- formats


def import_backseat(src: Path, out: Path, opts: ImportOptions, progress: Progress) -> Imported:
    root = (
        src if (src / "drive.json").is_file() else (find_file(src, "drive.json") or src / "drive.json").parent
    )
    try:
        drive = Drive.load(root, frames=False)
    except DriveFormatError as e:
        raise ImportFailed(str(e).replace(str(root) + "/", "")) from None
    doc = json.loads((root / "drive.json").read_text())
    has_frames = bool(doc.get("frames"))
    (out / "frames").mkdir(parents=True, exist_ok=True)
    if has_frames:
        n = len(drive)
        present = sorted((root / "frames").glob("*.jpg")) if (root / "frames").is_dir() else []
        if len(present) != n:
            raise ImportFailed(
                f"{len(present)} images in frames/ but telemetry.csv has {n} rows",
                file="frames/",
                field="frames",
            )
        tick = Ticker(progress, "frames", n)
        for i in range(n):
            name = f"{i:06d}.jpg"
            copy_image(root / "frames" / name, out / "frames" / name, file=f"frames/{name}", row=i + 2)
            tick(i + 1)
    shutil.copy(root / "telemetry.csv", out / "telemetry.csv")
    meta = dict(drive.meta)
    if opts.name:
        meta["name"] = opts.name
    doc["meta"] = meta
    (out / "drive.json").write_text(json.dumps(doc, indent=2))
    labels: dict[str, np.ndarray] = {}
    lab_dir = root / "labels"
    if lab_dir.is_dir():  # the simulator's per-annotator labels (frame,t,correction_deg)
        for p in sorted(lab_dir.glob("*.csv")):
            labels[p.stem] = _read_frame_labels(p, len(drive), file=f"labels/{p.name}")
    return Imported(out, drive, "backseat", labels, meta)


def _read_frame_labels(path: Path, n: int, *, file: str) -> np.ndarray:
    out = np.full(n, np.nan)
    with open(path, newline="", encoding="utf-8-sig") as fh:
        reader = csv.DictReader(fh)
        if not reader.fieldnames or not {"frame", "correction_deg"} <= set(reader.fieldnames):
            raise ImportFailed("header must contain frame and correction_deg", file=file, row=1)
        for row_no, row in enumerate(reader, start=2):
            i = int(_float(row["frame"], file=file, row=row_no, name="frame"))
            if not 0 <= i < n:
                raise ImportFailed(f"frame {i} is not in [0, {n})", file=file, row=row_no, field="frame")
            out[i] = _float(row["correction_deg"], file=file, row=row_no, name="correction_deg")
    return out


_STAMP = re.compile(r"(\d{4})_(\d{2})_(\d{2})_(\d{2})_(\d{2})_(\d{2})_(\d{3})")


def _stamp_seconds(name: str) -> float | None:
    from backseat.authors_csv import _parse_stamp

    return _parse_stamp(name)


def _basename(raw: str) -> str:
    return raw.strip().replace("\\", "/").rsplit("/", 1)[-1]


def import_udacity(src: Path, out: Path, opts: ImportOptions, progress: Progress) -> Imported:
    log = src if src.is_file() else find_file(src, "driving_log.csv")
    if log is None:
        raise ImportFailed("driving_log.csv not found in the upload", file="driving_log.csv")
    fname = log.name
    with open(log, newline="", encoding="utf-8-sig") as fh:
        rows = [(i, r) for i, r in enumerate(csv.reader(fh), start=1) if any(c.strip() for c in r)]
    if not rows:
        raise ImportFailed("no rows", file=fname)
    if rows[0][1] and rows[0][1][0].strip().lower() == "center":
        rows = rows[1:]  # tolerate the header some recorders write
    ncol = len(rows[0][1])
    if ncol not in (7, 15):
        raise ImportFailed(
            f"{ncol} columns; expected 7 (Udacity) or 15 (authors)", file=fname, row=rows[0][0]
        )
    if ncol == 15 and opts.format == "udacity":
        return import_authors(log, out, opts, progress)
    _refuse_if(
        opts,
        annotator="a 7-column driving_log.csv carries no labels (the authors' 15-column variant does); "
        "leave it empty",
    )
    img_dir = log.parent / "IMG"
    steer, speed, t, linenos, names = [], [], [], [], []
    tick = Ticker(progress, "telemetry", len(rows))
    for k, (lineno, r) in enumerate(rows):
        tick(k)
        if len(r) != 7:
            raise ImportFailed(f"{len(r)} columns, expected 7", file=fname, row=lineno)
        steer.append(_float(r[3], file=fname, row=lineno, name="steering"))
        speed.append(_float(r[6], file=fname, row=lineno, name="speed"))
        names.append(_basename(r[0]))
        linenos.append(lineno)
        t.append(_stamp_seconds(names[-1]))
    tick.finish()
    theta = steering_to_normalized(np.asarray(steer), opts, file=fname, rows=linenos)
    if all(v is not None for v in t):
        _refuse_if(
            opts,
            fps="every image name carries its timestamp (center_YYYY_MM_DD_HH_MM_SS_mmm.jpg); leave it empty",
        )
        ts = np.asarray(t, dtype=np.float64)
        check_times(ts, file=fname, rows=linenos, name="center")
        ts = ts - ts[0]
    else:
        fps = opts.fps or 10.0
        ts = np.arange(len(rows)) / fps
    has_images = img_dir.is_dir()
    (out / "frames").mkdir(parents=True, exist_ok=True)
    if has_images:
        tick = Ticker(progress, "frames", len(names))
        for i, (lineno, name) in enumerate(zip(linenos, names, strict=True)):
            copy_image(
                img_dir / name,
                out / "frames" / f"{i:06d}.jpg",
                file=f"IMG/{name}",
                row=lineno,
                field_name="center",
            )
            tick(i + 1)
    meta = {"name": opts.name or log.parent.name or "udacity", "source": "udacity"}
    drive = write_drive(
        out,
        theta=theta,
        t=ts,
        speed=np.asarray(speed),
        frames=has_images,
        theta_max_deg=opts.theta_max_deg,
        meta=meta,
    )
    return Imported(out, drive, "udacity", {}, meta)


def import_authors(src: Path, out: Path, opts: ImportOptions, progress: Progress) -> Imported:
    from backseat.authors_csv import AuthorsCsvError, read_authors_csv

    # also reached as format=udacity with a 15-column file: refuse what the authors' CSV cannot use
    _refuse_if(opts, **REFUSED_OPTIONS["authors"])
    path = src if src.is_file() else next(iter(sorted(src.rglob("*.csv"))), None)
    if path is None:
        raise ImportFailed("no .csv file in the upload", file="*.csv")
    progress("telemetry", 0, 0)  # one call: no count until it returns
    try:
        ad = read_authors_csv(path, theta_max_deg=opts.theta_max_deg)
    except AuthorsCsvError as e:
        raise ImportFailed(str(e).replace(str(path), path.name)) from None
    if len(ad) == 0:
        raise ImportFailed("no rows", file=path.name)
    keep = np.concatenate([[True], np.diff(ad.t) > 0])
    if np.any(np.diff(ad.t) < 0):
        i = int(np.flatnonzero(np.diff(ad.t) < 0)[0]) + 1
        raise ImportFailed("image timestamp goes backwards", file=path.name, row=i + 1, field="center")
    theta = ad.theta[keep].astype(np.float64) * opts.steering_sign
    pose = np.stack([ad.position[:, 0], ad.position[:, 2], ad.yaw], axis=1)[keep]
    meta = {
        "name": opts.name or path.stem,
        "source": "authors_csv",
        "timestamp0": float(ad.timestamp[0]),
        "dropped_rows": [list(d) for d in ad.dropped],
        "track": "reneg-unity",
    }
    drive = write_drive(
        out,
        theta=theta,
        t=ad.t[keep],
        speed=ad.speed[keep],
        pose=pose,
        frames=False,
        theta_max_deg=opts.theta_max_deg,
        meta=meta,
    )
    progress("telemetry", len(drive), len(drive))
    ann = opts.annotator or f"authors-{path.stem}"
    labels = {ann: ad.correction_deg[keep].astype(np.float64) * opts.steering_sign}
    return Imported(out, drive, "authors", labels, meta)


def authors_labels_for(drive_t0: float, drive_t: np.ndarray, path: Path, *, sign: int = 1) -> np.ndarray:
    """A second authors' file of the same drive, matched frame by frame by image timestamp."""
    from backseat.authors_csv import AuthorsCsvError, read_authors_csv

    try:
        ad = read_authors_csv(path)
    except AuthorsCsvError as e:
        raise ImportFailed(str(e).replace(str(path), path.name)) from None
    out = np.full(len(drive_t), np.nan)
    want = np.round((np.asarray(drive_t) + drive_t0) * 1000).astype(np.int64)
    where = {int(k): i for i, k in enumerate(want)}
    matched = 0
    for k, c in zip(np.round(ad.timestamp * 1000).astype(np.int64), ad.correction_deg, strict=True):
        i = where.get(int(k))
        if i is not None and np.isnan(out[i]):
            out[i] = float(c) * sign
            matched += 1
    if matched == 0:
        raise ImportFailed(
            "no row's image timestamp matches a frame of this drive", file=path.name, field="center"
        )
    return out


def import_donkey(src: Path, out: Path, opts: ImportOptions, progress: Progress) -> Imported:
    manifest = find_file(src, "manifest.json")
    if manifest is None:
        raise ImportFailed("manifest.json not found (a Donkeycar tub v2)", file="manifest.json")
    tub = manifest.parent
    lines = [ln for ln in manifest.read_text().splitlines() if ln.strip()]
    try:
        docs = [json.loads(ln) for ln in lines]
    except json.JSONDecodeError as e:
        raise ImportFailed(f"not JSON lines ({e})", file="manifest.json", row=e.lineno) from None
    info = next((d for d in docs if isinstance(d, dict) and "paths" in d), None)
    if info is None:
        raise ImportFailed("no line with 'paths' (catalog list)", file="manifest.json", field="paths")
    paths, deleted_raw = info["paths"], info.get("deleted_indexes", [])
    if not isinstance(paths, list) or not all(isinstance(p, str) and p for p in paths):
        raise ImportFailed("must be a list of catalog file names", file="manifest.json", field="paths")
    if not isinstance(deleted_raw, list) or not all(_is_int(i) for i in deleted_raw):
        raise ImportFailed("must be a list of integers", file="manifest.json", field="deleted_indexes")
    deleted = {int(i) for i in deleted_raw}
    recs: list[tuple[str, int, dict[str, Any]]] = []
    for cat in paths:
        cpath = tub / cat
        if not cpath.resolve().is_relative_to(tub.resolve()) or not cpath.is_file():
            raise ImportFailed("catalog listed in manifest.json is missing", file=cat)
        for lineno, ln in enumerate(cpath.read_text(errors="replace").splitlines(), start=1):
            if not ln.strip():
                continue
            try:
                rec = json.loads(ln)
            except json.JSONDecodeError:
                raise ImportFailed("not a JSON record", file=cat, row=lineno) from None
            if not isinstance(rec, dict):
                raise ImportFailed("a record must be a JSON object", file=cat, row=lineno)
            index = rec.get("_index", -1)
            if not _is_int(index):
                raise ImportFailed(f"{index!r} is not an integer", file=cat, row=lineno, field="_index")
            if int(index) in deleted:
                continue
            recs.append((cat, lineno, rec))
    if not recs:
        raise ImportFailed("no records left after deleted_indexes", file="manifest.json")
    steer, t, speed, linenos = [], [], [], []
    tick = Ticker(progress, "telemetry", len(recs))
    for k, (cat, lineno, rec) in enumerate(recs):
        tick(k)
        for key in ("user/angle", "cam/image_array"):
            if key not in rec:
                raise ImportFailed("missing", file=cat, row=lineno, field=key)
        if not isinstance(rec["cam/image_array"], str) or not rec["cam/image_array"]:
            raise ImportFailed("must be an image file name", file=cat, row=lineno, field="cam/image_array")
        steer.append(_float(rec["user/angle"], file=cat, row=lineno, name="user/angle"))
        ts = rec.get("_timestamp_ms")
        t.append(None if ts is None else _float(ts, file=cat, row=lineno, name="_timestamp_ms") / 1000.0)
        sp = rec.get("car/speed")
        speed.append(0.0 if sp is None else _float(sp, file=cat, row=lineno, name="car/speed"))
        linenos.append(lineno)
    tick.finish()
    theta = steering_to_normalized(np.asarray(steer), opts, file=recs[0][0], rows=linenos)
    if all(v is not None for v in t):
        _refuse_if(opts, fps="every record carries its _timestamp_ms; leave it empty")
        tarr = np.asarray(t, dtype=np.float64)
        for k in range(1, len(tarr)):
            if tarr[k] <= tarr[k - 1]:
                cat, lineno, _ = recs[k]
                raise ImportFailed(
                    "timestamp is not after the previous record's",
                    file=cat,
                    row=lineno,
                    field="_timestamp_ms",
                )
        tarr -= tarr[0]
    else:
        tarr = np.arange(len(recs)) / (opts.fps or 20.0)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    tick = Ticker(progress, "frames", len(recs))
    for i, (cat, lineno, rec) in enumerate(recs):
        copy_image(
            tub / "images" / rec["cam/image_array"],
            out / "frames" / f"{i:06d}.jpg",
            file=cat,
            row=lineno,
            field_name="cam/image_array",
        )
        tick(i + 1)
    meta = {"name": opts.name or tub.name, "source": "donkey", "skipped": len(deleted)}
    drive = write_drive(
        out,
        theta=theta,
        t=tarr,
        speed=np.asarray(speed),
        frames=True,
        theta_max_deg=opts.theta_max_deg,
        meta=meta,
    )
    return Imported(out, drive, "donkey", {}, meta)


def import_video(src: Path, out: Path, opts: ImportOptions, progress: Progress) -> Imported:
    import cv2

    files = [src] if src.is_file() else sorted(p for p in src.rglob("*") if p.is_file())
    csvs = [p for p in files if p.suffix.lower() == ".csv"]
    vids = [p for p in files if p.suffix.lower() in (".mp4", ".webm", ".avi", ".mkv", ".mov", ".m4v")]
    if len(csvs) != 1 or len(vids) != 1:
        raise ImportFailed(
            f"expected one video and one telemetry .csv, got {len(vids)} videos and {len(csvs)} csv files",
            file=src.name,
        )
    tel, vid = csvs[0], vids[0]
    with open(tel, newline="", encoding="utf-8-sig") as fh:
        reader = csv.DictReader(fh)
        fields = [f.strip() for f in reader.fieldnames or []]
        col = "theta" if "theta" in fields else "steering" if "steering" in fields else None
        if col is None:
            raise ImportFailed(
                f"header needs a 'theta' or 'steering' column, got {fields}", file=tel.name, row=1
            )
        rows = list(reader)
    if not rows:
        raise ImportFailed("no telemetry rows", file=tel.name, row=2)
    if "t" in fields:
        _refuse_if(opts, fps=f"{tel.name} has a 't' column with every frame's time; leave it empty")
    lin = list(range(2, len(rows) + 2))
    steer = [_float(r[col], file=tel.name, row=k, name=col) for r, k in zip(rows, lin, strict=True)]
    theta = steering_to_normalized(np.asarray(steer), opts, file=tel.name, rows=lin)

    def column(name: str) -> np.ndarray | None:
        if name not in fields:
            return None
        return np.asarray(
            [_float(r[name], file=tel.name, row=k, name=name) for r, k in zip(rows, lin, strict=True)]
        )

    cap = cv2.VideoCapture(str(vid))
    if not cap.isOpened():
        raise ImportFailed("not a readable video", file=vid.name)
    vfps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    n = 0
    tick = Ticker(progress, "frames", len(rows))
    try:
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            if n >= len(rows):
                raise ImportFailed(
                    f"the video has more frames than {tel.name} has rows ({len(rows)})", file=vid.name, row=n
                )
            ok, buf = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, 90])
            (out / "frames" / f"{n:06d}.jpg").write_bytes(buf.tobytes())
            n += 1
            tick(n)
    finally:
        cap.release()
    if n != len(rows):
        raise ImportFailed(
            f"the video has {n} frames but {tel.name} has {len(rows)} rows", file=vid.name, field="frames"
        )
    t = column("t")
    if t is not None:
        check_times(t, file=tel.name, rows=lin)
        t = t - t[0]
    else:
        t = np.arange(n) / (opts.fps or vfps or 20.0)
    pose = None
    if all(c in fields for c in ("x", "y", "yaw")):
        pose = np.stack([column("x"), column("y"), column("yaw")], axis=1)  # type: ignore[list-item]
    meta = {"name": opts.name or vid.stem, "source": "video", "video": vid.name}
    drive = write_drive(
        out,
        theta=theta,
        t=t,
        speed=column("speed"),
        pose=pose,
        frames=True,
        theta_max_deg=opts.theta_max_deg,
        meta=meta,
    )
    return Imported(out, drive, "video", {}, meta)


IMPORTERS: dict[str, Callable[[Path, Path, ImportOptions, Progress], Imported]] = {
    "backseat": import_backseat,
    "udacity": import_udacity,
    "authors": import_authors,
    "donkey": import_donkey,
    "video": import_video,
}


def import_source(src: Path, out: Path, opts: ImportOptions, progress: Progress | None = None) -> Imported:
    """Import ``src`` (a folder, or a single file for authors/udacity CSV) into ``out``."""
    if opts.format not in IMPORTERS:
        raise ImportFailed(
            f"format {opts.format!r} is not one of {', '.join(FORMATS)}", field="format", status=400
        )
    if not (0 < opts.theta_max_deg <= 90):
        raise ImportFailed(
            f"theta_max_deg={opts.theta_max_deg} must be in (0, 90]", field="theta_max_deg", status=400
        )
    if src.is_file() and opts.format in ("backseat", "donkey"):
        raise ImportFailed(
            f"not a zip or tar archive; a {opts.format} drive is a folder, upload it zipped",
            file=src.name,
            status=400,
        )
    check_options(opts)
    out.mkdir(parents=True, exist_ok=True)
    imp = IMPORTERS[opts.format](src, out, opts, progress or _noop)
    if len(imp.drive) == 0:
        raise ImportFailed("the drive has no frames", file=src.name)
    return imp
