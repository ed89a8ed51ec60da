"""``donkey``: a Donkeycar tub v2 (``manifest.json`` + ``catalog_*.catalog`` JSON lines +
``images/``), skipping ``deleted_indexes``; ``user/angle`` in [-1, 1].

A tub recorded with a pilot: a record whose ``user/mode`` is ``local_angle`` or ``local``
was steered by the model, its θ is ``pilot/angle``; a ``user`` record of such a tub is an
intervention (the person took over), kept in ``meta["interventions"]``
(:mod:`backseat.interventions`). A record with pilot fields must have the user fields too. Each record's
``cam/image_array`` names a file in the tub's ``images/`` folder, confined to the upload;
every one must be there unless ``telemetry_only``.

Times: ``_timestamp_ms`` of each record (Donkeycar's ``Tub.write_record`` stamps it with
the wall clock in whole milliseconds). A loop that runs fast writes several records in
one millisecond; such a record (one whose stamp is not after the previous record's time)
is *re-timed*: it gets the previous record's time plus one interval at the tub's median
rate (the median of its positive intervals; Donkeycar's default 20 Hz loop when it has
none), or at ``fps`` when given. ``meta["retimed"]`` says how many were, and
``meta["retime_fps"]`` at which rate. A stamp *before* the previous one (a clock set back,
catalogs out of order) is refused. A tub without stamps is timed from the record index at
``fps`` (default 20).

Bounds: a catalog line is at most :data:`MAX_CATALOG_LINE` bytes (a record is a few
hundred) and a manifest line at most :data:`MAX_MANIFEST_LINE`, read one line at a time."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from backseat import interventions
from backseat.formats.base import DriveFormat, Imported, Source
from backseat.formats.errors import ImportFailed
from backseat.formats.images import FrameWriter
from backseat.formats.options import ImportOptions
from backseat.formats.progress import Progress, Ticker
from backseat.formats.telemetry import is_int, number, steering_to_normalized, write_drive
from backseat.formats.text import read_lines
from backseat.formats.udacity import missing_images

IMAGE = "cam/image_array"
DEFAULT_FPS = 20.0
"""Donkeycar's default vehicle loop rate (``DRIVE_LOOP_HZ``)."""
PILOT_MODES = ("local_angle", "local", "pilot")
"""``user/mode`` values of a record the pilot steered (Donkeycar's ``local_angle``: the
model steers, the person throttles; ``local``: the model does both)."""
MODES = ("user", *PILOT_MODES)
PILOT_FIELDS = ("pilot/angle", "pilot/throttle")
MAX_CATALOG_LINE = 1024**2
"""Bytes in one catalog line (one record: a few hundred bytes)."""
MAX_MANIFEST_LINE = 16 * 1024**2
"""Bytes in one manifest line (its catalog line lists deleted_indexes: ~5 MB for 500,000)."""


def _json_lines(path: Path, *, file: str, max_line: int, what: str) -> list[tuple[int, Any]]:
    out = []
    for lineno, ln in read_lines(path, file=file, max_line=max_line, what=what):
        if not ln.strip():
            continue
        try:
            out.append((lineno, json.loads(ln)))
        except (ValueError, RecursionError):  # also an integer of more than 4300 digits
            raise ImportFailed("not a JSON line", file=file, row=lineno) from None
    return out


def _steering(rec: dict[str, Any], engaged: list[bool], *, file: str, row: int) -> float:
    """The record's steering as the car steered (``pilot/angle`` when ``user/mode`` says the
    pilot did); appends to ``engaged`` whether the pilot drove it."""
    pilot = [k for k in PILOT_FIELDS if k in rec]
    if "user/angle" not in rec:
        why = (
            f"missing: the record has {pilot[0]} but no user fields (Donkeycar writes both)"
            if pilot
            else "missing"
        )
        raise ImportFailed(why, file=file, row=row, field="user/angle")
    user = number(rec["user/angle"], file=file, row=row, name="user/angle")
    mode = rec.get("user/mode")
    if mode is None:
        if pilot:
            raise ImportFailed(
                f"missing: the record has {pilot[0]}, so it must say who drove (user, local_angle or local)",
                file=file,
                row=row,
                field="user/mode",
            )
        engaged.append(False)
        return user
    if not isinstance(mode, str) or mode not in MODES:
        raise ImportFailed(
            f"{mode!r:.40} is not one of {', '.join(MODES)}", file=file, row=row, field="user/mode"
        )
    if mode == "user":
        engaged.append(False)
        return user
    if "pilot/angle" not in rec:
        raise ImportFailed(
            f"missing: user/mode is {mode!r} (the pilot steered)", file=file, row=row, field="pilot/angle"
        )
    engaged.append(True)
    return number(rec["pilot/angle"], file=file, row=row, name="pilot/angle")


def retime(ms: np.ndarray, fps: float = 0.0) -> tuple[np.ndarray, int, float]:
    """Seconds from the first record, from stamps in milliseconds that never go back:
    each record whose stamp is not after the previous record's time gets that time plus
    one interval at ``fps``, or at the median rate of the stamps' positive intervals
    (:data:`DEFAULT_FPS` when there are none). Returns (seconds, how many re-timed, rate)."""
    d = np.diff(ms)
    pos = d[d > 0]
    rate = float(fps) if fps else (1000.0 / float(np.median(pos)) if len(pos) else DEFAULT_FPS)
    step = 1000.0 / rate
    out = ms.astype(np.float64)
    n = 0
    for k in range(1, len(out)):
        if not out[k] > out[k - 1]:
            out[k] = out[k - 1] + step
            n += 1
    return (out - out[0]) / 1000.0, n, rate


def read(src: Source, out: Path, opts: ImportOptions, progress: Progress) -> Imported:
    manifest = src.find("manifest.json")
    if manifest is None:
        raise ImportFailed("manifest.json not found (a Donkeycar tub v2)", file="manifest.json")
    tub = manifest.parent
    mname = src.rel(manifest)
    docs = [
        d for _, d in _json_lines(manifest, file=mname, max_line=MAX_MANIFEST_LINE, what="a tub manifest")
    ]
    info = next((d for d in docs if isinstance(d, dict) and "paths" in d), None)
    if info is None:
        raise ImportFailed("no line with 'paths' (catalog list)", file=mname, field="paths")
    paths, deleted_raw = info["paths"], info.get("deleted_indexes", [])
    if not isinstance(paths, list) or not all(isinstance(p, str) and p for p in paths):
        raise ImportFailed("must be a list of catalog file names", file=mname, field="paths")
    if not isinstance(deleted_raw, list) or not all(is_int(i) for i in deleted_raw):
        raise ImportFailed("must be a list of integers", file=mname, field="deleted_indexes")
    deleted = {int(i) for i in deleted_raw}
    recs: list[tuple[str, int, dict[str, Any]]] = []
    for k, cat in enumerate(paths):
        cpath = src.file(tub, cat, file=mname, row=None, field=f"paths[{k}]")
        if not cpath.is_file():
            raise ImportFailed(
                f"catalog {cat!r} listed in manifest.json is missing", file=mname, field=f"paths[{k}]"
            )
        cname = src.rel(cpath)
        for lineno, rec in _json_lines(
            cpath, file=cname, max_line=MAX_CATALOG_LINE, what="one Donkeycar record"
        ):
            if not isinstance(rec, dict):
                raise ImportFailed("a record must be a JSON object", file=cname, row=lineno)
            index = rec.get("_index", -1)
            if not is_int(index):
                raise ImportFailed(f"{index!r:.80} is not an integer", file=cname, row=lineno, field="_index")
            if int(index) in deleted:
                continue
            recs.append((cname, lineno, rec))
    if not recs:
        raise ImportFailed("no records left after deleted_indexes", file=mname)
    steer, t, speed, linenos, names = [], [], [], [], []
    engaged: list[bool] = []
    tick = Ticker(progress, "telemetry", len(recs))
    for k, (cat, lineno, rec) in enumerate(recs):
        tick(k)
        steer.append(_steering(rec, engaged, file=cat, row=lineno))
        if not opts.telemetry_only:
            if IMAGE not in rec:
                raise ImportFailed("missing", file=cat, row=lineno, field=IMAGE)
            if not isinstance(rec[IMAGE], str) or not rec[IMAGE]:
                raise ImportFailed("must be an image file name", file=cat, row=lineno, field=IMAGE)
            names.append(rec[IMAGE])
        ts = rec.get("_timestamp_ms")
        t.append(None if ts is None else number(ts, file=cat, row=lineno, name="_timestamp_ms"))
        sp = rec.get("car/speed")
        speed.append(0.0 if sp is None else number(sp, file=cat, row=lineno, name="car/speed"))
        linenos.append(lineno)
    tick.finish()
    theta = steering_to_normalized(np.asarray(steer), opts, file=recs[0][0], rows=linenos)
    retimed: dict[str, Any] = {}
    if all(v is not None for v in t):
        ms = np.asarray(t, dtype=np.float64)
        back = np.flatnonzero(np.diff(ms) < 0)
        if len(back):
            cat, lineno, _ = recs[int(back[0]) + 1]
            raise ImportFailed(
                f"timestamp {ms[back[0] + 1]:.0f} ms is before the previous record's "
                f"({ms[back[0]]:.0f} ms): the clock went back or the catalogs are out of order",
                file=cat,
                row=lineno,
                field="_timestamp_ms",
            )
        tarr, n_retimed, rate = retime(ms, opts.fps)
        retimed = {"retimed": n_retimed}
        if n_retimed:
            retimed["retime_fps"] = round(rate, 3)
    else:
        tarr = np.arange(len(recs)) / (opts.fps or DEFAULT_FPS)
    writer = FrameWriter(out / "frames")
    if not opts.telemetry_only:
        images = tub / "images"
        found = _confined_images(src, images, recs, names)
        tick = Ticker(progress, "frames", len(recs))
        for i, ((cat, lineno, _), name, path) in enumerate(zip(recs, names, found, strict=True)):
            writer.add_file(i, path, name=name, file=cat, row=lineno, field=IMAGE)
            tick(i + 1)
    meta: dict[str, Any] = {
        "name": opts.name or src.default_name(tub, "donkey"),
        "source": "donkey",
        "skipped": len(deleted),
        **retimed,
    }
    if writer.resized:
        meta["resized_frames"] = writer.resized
    took_over = interventions.from_engaged(np.asarray(engaged))
    if took_over is not None:
        meta[interventions.KEY] = took_over
    drive = write_drive(
        out,
        theta=theta,
        t=tarr,
        speed=np.asarray(speed),
        frames=not opts.telemetry_only,
        theta_max_deg=opts.theta_max,
        meta=meta,
    )
    return Imported(out, drive, "donkey", {}, meta)


def _confined_images(
    src: Source, images: Path, recs: list[tuple[str, int, dict[str, Any]]], names: list[str]
) -> list[Path]:
    """Every record's image, inside the upload and present (per catalog, so the error
    names the catalog of the first missing one)."""
    found: list[Path] = []
    by_cat: dict[str, list[int]] = {}
    for i, (cat, _, _) in enumerate(recs):
        by_cat.setdefault(cat, []).append(i)
    out: dict[int, Path] = {}
    for cat, idx in by_cat.items():
        paths = missing_images(
            src,
            images,
            [names[i] for i in idx],
            [recs[i][1] for i in idx],
            file=cat,
            field=IMAGE,
            where="images/",
        )
        out.update(zip(idx, paths, strict=True))
    found = [out[i] for i in range(len(recs))]
    return found


FORMAT = DriveFormat(
    name="donkey",
    label="Donkeycar tub v2 (.zip)",
    description="A zipped Donkeycar tub v2: manifest.json, catalogs and images/ "
    "(deleted_indexes are skipped).",
    accept=(".zip", ".tar", ".tgz", ".gz"),
    read=read,
    folder_only=True,
    refuses={"annotator": "a Donkeycar tub carries no labels; leave it empty"},
    notes={
        "fps": "The rate of records without _timestamp_ms (default 20), and of records that share "
        "a millisecond with the previous one (default: the tub's median rate)."
    },
)
