"""``authors``: the paper authors' 15-column variant of ``driving_log.csv``
(:mod:`backseat.authors_csv`). Telemetry only (their images were never published); the
correction column imports as an annotator's labels. A second file of the same drive adds
another annotator's pass (:func:`labels_for`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from backseat.authors_csv import AuthorsCsvError, AuthorsDrive, read_authors_csv
from backseat.feedback import DEFAULT_THETA_MAX_DEG
from backseat.formats.base import DriveFormat, Imported, Source
from backseat.formats.errors import ImportFailed
from backseat.formats.options import ImportOptions
from backseat.formats.progress import Progress
from backseat.formats.telemetry import refuse_if, write_drive


def _read(path: Path, name: str, theta_max_deg: float = DEFAULT_THETA_MAX_DEG) -> AuthorsDrive:
    try:
        return read_authors_csv(path, theta_max_deg=theta_max_deg)
    except AuthorsCsvError as e:
        raise ImportFailed(str(e).replace(str(path), name)) from None


def read(src: Source, out: Path, opts: ImportOptions, progress: Progress) -> Imported:
    # also reached as format=udacity with a 15-column file: refuse what the authors' CSV cannot use
    refuse_if(opts, **FORMAT.refuses)
    if src.path.is_file():
        path = src.check(src.path)
    else:
        csvs = src.files((".csv",))
        if not csvs:
            raise ImportFailed("no .csv file in the upload", file="*.csv")
        path = csvs[0]
    name = src.rel(path)
    progress("telemetry", 0, 0)  # one call: no count until it returns
    ad = _read(path, name, opts.theta_max)
    if len(ad) == 0:
        raise ImportFailed("no rows", file=name)
    keep = np.concatenate([[True], np.diff(ad.t) > 0])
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
        theta_max_deg=opts.theta_max,
        meta=meta,
    )
    progress("telemetry", len(drive), len(drive))
    ann = opts.annotator or f"authors-{path.stem}"
    labels = {ann: ad.correction_deg[keep].astype(np.float64) * opts.steering_sign}
    return Imported(out, drive, "authors", labels, meta)


def labels_for(drive_t0: float, drive_t: np.ndarray, path: Path, *, sign: int = 1) -> np.ndarray:
    """A second authors' file of the same drive, matched frame by frame by image timestamp."""
    ad = _read(path, path.name)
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


FORMAT = DriveFormat(
    name="authors",
    label="Authors' 15-column CSV (telemetry + correction)",
    description="The authors' 15-column CSV: telemetry-only; its correction column becomes an "
    "annotator's labels.",
    accept=(".csv", ".zip"),
    read=read,
    refuses={
        "steering_units": "the authors' CSV records its own units (steering normalized to [-1, 1], "
        "corrections in degrees); leave it empty",
        "fps": "the authors' CSV times every row by its image name's timestamp; leave it empty",
        "resize_frames": "the authors' CSV has no images to resize; leave it off",
    },
    notes={"telemetry_only": "Always: the authors' images were never published."},
)
