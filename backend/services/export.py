"""Streaming export of (drive, frame, timestamp, θ, c per annotator, aggregated c, f,
split) as CSV, JSONL or WebDataset tar shards with the images. Generators yield bytes a
few hundred rows at a time, so memory stays flat whatever the dataset's size (only one
drive's arrays are held at once)."""

from __future__ import annotations

import csv
import io
import json
import tarfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.models import DatasetSnapshot, Drive, User
from backend.services import feedback as feedback_service
from backend.services.labels import as_dict
from backend.storage import Storage
from backseat.datasets import split_indices

ExportFormat = Literal["csv", "jsonl", "parquet", "webdataset"]
ROWS_PER_YIELD = 2000


@dataclass
class Row:
    drive_id: int
    drive: str
    frame: int
    t: float
    theta: float
    c: dict[str, float | None]
    c_agg: float
    f: float
    split: str
    flipped: bool


def _rows(
    db: Session,
    storage: Storage,
    *,
    drives: Sequence[Drive],
    params: dict[str, Any] | None,
    snapshot: DatasetSnapshot | None,
    split_filter: str | None,
    flip: bool,
) -> tuple[list[str], Iterator[Row]]:
    if snapshot is not None:
        from backseat.snapshot import load_snapshot

        local = storage.local_dir(snapshot.storage_prefix, storage_cache(storage))
        snap = load_snapshot(local)
        by_id = {int(sd.id): sd for sd in snap.drives if sd.id is not None}
        drives = [d for d in drives if d.id in by_id]
        annotators: list[str] = []
        split_cfg = snap.split_params
        # read from the database now: the response streams after the request's session closed
        t_map = {d.id: feedback_service.drive_telemetry(db, d.id)[0] for d in drives}
    else:
        assert params is not None
        result = feedback_service.compute(db, drives, params)
        ids = sorted({u for df in result.drives.values() for u in df.per_annotator})
        names = as_dict(db.execute(select(User.id, User.username).where(User.id.in_(ids or [-1]))).all())
        annotators = [names[u] for u in ids]
        split_cfg = {"val_frac": 0.15, "how": "blocks", "seed": 0}

    # the split is over all exported frames, by drive blocks, as training does
    def gen() -> Iterator[Row]:
        for d in drives:
            if snapshot is not None:
                sd = by_id[d.id]
                t_all = t_map[d.id]
                frames, theta, c_agg, f = sd.frames, sd.theta, sd.correction_deg, sd.f
                per: dict[int, np.ndarray] = {}
            else:
                df = result.drives[d.id]
                t_all = df.t if df.t is not None else np.zeros(d.n_frames)
                frames, theta, c_agg, f, per = df.frames, df.theta, df.correction_deg, df.f, df.per_annotator
            if not len(frames):
                continue
            tr, va = split_indices(
                np.zeros(len(frames), dtype=np.int64),
                val_frac=float(split_cfg.get("val_frac", 0.15)),
                how=split_cfg.get("how", "blocks"),
                seed=int(split_cfg.get("seed", 0)) + d.id,
            )
            split = np.full(len(frames), "train", dtype=object)
            split[va] = "val"
            cols = [(names[u], per[u]) for u in ids if u in per] if snapshot is None else []
            for k, i in enumerate(frames):
                if split_filter and split[k] != split_filter:
                    continue
                cvals: dict[str, float | None] = {n: None for n in annotators}
                for n, arr in cols:
                    v = arr[i]
                    cvals[n] = None if np.isnan(v) else float(v)
                base = Row(
                    d.id,
                    d.name,
                    int(i),
                    float(t_all[i]),
                    float(theta[k]),
                    cvals,
                    float(c_agg[k]),
                    float(f[k]),
                    str(split[k]),
                    False,
                )
                yield base
                if flip:
                    yield Row(
                        d.id,
                        d.name,
                        int(i),
                        base.t,
                        -base.theta,
                        {n: None if v is None else -v for n, v in cvals.items()},
                        -base.c_agg,
                        base.f,
                        base.split,
                        True,
                    )

    return annotators, gen()


_CACHE: dict[str, Any] = {}


def storage_cache(storage: Storage) -> Any:
    import tempfile
    from pathlib import Path

    if "dir" not in _CACHE:
        _CACHE["dir"] = Path(tempfile.mkdtemp(prefix="backseat-export-cache-"))
    return _CACHE["dir"]


def columns(annotators: list[str]) -> list[str]:
    return [
        "drive_id",
        "drive",
        "frame",
        "t",
        "theta",
        *[f"c_{a}" for a in annotators],
        "c_agg",
        "f",
        "split",
        "flipped",
    ]


def _values(r: Row, annotators: list[str]) -> list[Any]:
    return [
        r.drive_id,
        r.drive,
        r.frame,
        round(r.t, 6),
        round(r.theta, 6),
        *[None if r.c[a] is None else round(r.c[a], 4) for a in annotators],  # type: ignore[arg-type]
        round(r.c_agg, 4),
        round(r.f, 6),
        r.split,
        int(r.flipped),
    ]


def stream_csv(annotators: list[str], rows: Iterator[Row]) -> Iterator[bytes]:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns(annotators))
    for n, r in enumerate(rows, 1):
        w.writerow(["" if v is None else v for v in _values(r, annotators)])
        if n % ROWS_PER_YIELD == 0:
            yield buf.getvalue().encode()
            buf.seek(0)
            buf.truncate()
    yield buf.getvalue().encode()


def stream_jsonl(annotators: list[str], rows: Iterator[Row]) -> Iterator[bytes]:
    cols = columns(annotators)
    parts: list[str] = []
    for r in rows:
        parts.append(json.dumps(dict(zip(cols, _values(r, annotators), strict=True))))
        if len(parts) >= ROWS_PER_YIELD:
            yield ("\n".join(parts) + "\n").encode()
            parts = []
    if parts:
        yield ("\n".join(parts) + "\n").encode()


class _Sink:
    """A write-only file that hands out what was written so far (for streaming writers)."""

    def __init__(self) -> None:
        self.parts: list[bytes] = []
        self.pos = 0
        self.closed = False

    def write(self, b: bytes) -> int:
        self.parts.append(bytes(b))
        self.pos += len(b)
        return len(b)

    def tell(self) -> int:
        return self.pos

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self.closed = True

    def drain(self) -> bytes:
        out = b"".join(self.parts)
        self.parts = []
        return out


def stream_parquet(annotators: list[str], rows: Iterator[Row]) -> Iterator[bytes]:
    """Parquet, one row group per ROWS_PER_YIELD rows, each sent as soon as it is written."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = columns(annotators)
    types = {
        "drive_id": pa.int64(),
        "drive": pa.string(),
        "frame": pa.int64(),
        "split": pa.string(),
        "flipped": pa.int8(),
    }
    schema = pa.schema([(c, types.get(c, pa.float64())) for c in cols])
    sink = _Sink()
    writer = pq.ParquetWriter(sink, schema)

    def flush(batch: list[list[Any]]) -> bytes:
        writer.write_table(pa.table({c: [r[i] for r in batch] for i, c in enumerate(cols)}, schema=schema))
        return sink.drain()

    batch: list[list[Any]] = []
    for r in rows:
        batch.append(_values(r, annotators))
        if len(batch) >= ROWS_PER_YIELD:
            yield flush(batch)
            batch = []
    if batch:
        yield flush(batch)
    writer.close()
    yield sink.drain()


def stream_webdataset(
    storage: Storage, drives: dict[int, Drive], annotators: list[str], rows: Iterator[Row]
) -> Iterator[bytes]:
    """One tar (a WebDataset shard): ``<drive>_<frame>[_flip].jpg`` + ``.json`` per example."""
    import cv2

    sink = _Sink()
    tf = tarfile.open(fileobj=sink, mode="w|")  # type: ignore[call-overload]  # noqa: SIM115 - closed below, after the last yield
    cols = columns(annotators)
    for r in rows:
        d = drives[r.drive_id]
        if not d.has_images:
            continue
        key = f"{r.drive_id:06d}_{r.frame:06d}" + ("_flip" if r.flipped else "")
        img = storage.read_bytes(f"{d.storage_prefix}/frames/{r.frame:06d}.jpg")
        if r.flipped:
            arr = cv2.imdecode(np.frombuffer(img, np.uint8), cv2.IMREAD_COLOR)
            assert arr is not None
            img = cv2.imencode(".jpg", cv2.flip(arr, 1), [cv2.IMWRITE_JPEG_QUALITY, 92])[1].tobytes()
        meta = json.dumps(dict(zip(cols, _values(r, annotators), strict=True))).encode()
        for ext, data in (("jpg", img), ("json", meta)):
            info = tarfile.TarInfo(f"{key}.{ext}")
            info.size = len(data)
            info.mtime = 0
            tf.addfile(info, io.BytesIO(data))
        yield sink.drain()
    tf.close()
    yield sink.drain()


def export(
    db: Session,
    storage: Storage,
    *,
    fmt: ExportFormat,
    drives: Sequence[Drive],
    params: dict[str, Any] | None,
    snapshot: DatasetSnapshot | None,
    split: str | None,
    flip: bool,
) -> Iterator[bytes]:
    annotators, rows = _rows(
        db, storage, drives=drives, params=params, snapshot=snapshot, split_filter=split, flip=flip
    )
    if fmt == "csv":
        return stream_csv(annotators, rows)
    if fmt == "jsonl":
        return stream_jsonl(annotators, rows)
    if fmt == "parquet":
        return stream_parquet(annotators, rows)
    return stream_webdataset(storage, {d.id: d for d in drives}, annotators, rows)
