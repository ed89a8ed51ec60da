"""Streaming export of (drive, frame, timestamp, θ, c per annotator, aggregated c, f,
split) as CSV, JSONL, Parquet or WebDataset tar shards with the images.

Live labels go through :func:`backend.services.feedback.stream`: a first pass freezes the
normalizers, the second computes and sends one drive at a time, as column blocks of at most
BLOCK_ROWS rows formatted in bulk (pyarrow for CSV and Parquet), so memory stays flat
whatever the dataset's size: one drive's arrays are held at once."""

from __future__ import annotations

import csv
import io
import json
import tarfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from sqlalchemy import Engine, select
from sqlalchemy.orm import Session

from backend.db import session_factory
from backend.models import Correction, DatasetSnapshot, Drive, User
from backend.services import feedback as feedback_service
from backend.services.labels import as_dict
from backend.storage import Storage
from backseat.datasets import split_indices

ExportFormat = Literal["csv", "jsonl", "parquet", "webdataset"]


BLOCK_ROWS = 20_000
"""Rows formatted and sent at a time (a long drive goes in several blocks)."""


@dataclass
class Block:
    """Consecutive exported rows as columns: numpy arrays of one length, c per annotator in
    degrees with NaN where that annotator did not label the frame."""

    drive_id: int
    drive: str
    frame: np.ndarray
    t: np.ndarray
    theta: np.ndarray
    c: dict[str, np.ndarray]
    c_agg: np.ndarray
    f: np.ndarray
    split: np.ndarray
    flipped: np.ndarray

    def __len__(self) -> int:
        return len(self.frame)

    def columns(self, annotators: list[str]) -> dict[str, np.ndarray]:
        """Every export column, rounded as exported (columns() gives the order)."""
        nan = np.full(len(self), np.nan)
        return {
            "drive_id": np.full(len(self), self.drive_id, dtype=np.int64),
            "drive": np.full(len(self), self.drive, dtype=object),
            "frame": self.frame.astype(np.int64),
            "t": np.round(self.t, 6),
            "theta": np.round(self.theta, 6),
            **{f"c_{a}": np.round(self.c.get(a, nan), 4) for a in annotators},
            "c_agg": np.round(self.c_agg, 4),
            "f": np.round(self.f, 6),
            "split": self.split,
            "flipped": self.flipped.astype(np.int8),
        }


def _drive_blocks(
    drive: Drive,
    frames: np.ndarray,
    t: np.ndarray,
    theta: np.ndarray,
    c: dict[str, np.ndarray],
    c_agg: np.ndarray,
    f: np.ndarray,
    split_cfg: dict[str, Any],
    split_filter: str | None,
    flip: bool,
) -> Iterator[Block]:
    """One drive's labeled frames (frames[k] has theta[k], c_agg[k], f[k]; t and c are per
    drive frame) as blocks: the split by drive blocks as training makes it, the split
    filter, and with ``flip`` each row followed by its mirror (θ, c negated, f kept)."""
    if not len(frames):
        return
    _tr, va = split_indices(
        np.zeros(len(frames), dtype=np.int64),
        val_frac=float(split_cfg.get("val_frac", 0.15)),
        how=split_cfg.get("how", "blocks"),
        seed=int(split_cfg.get("seed", 0)) + drive.id,
    )
    split = np.full(len(frames), "train", dtype=object)
    split[va] = "val"
    keep = slice(None) if not split_filter else split == split_filter
    frames, theta, c_agg, f, split = frames[keep], theta[keep], c_agg[keep], f[keep], split[keep]
    cols = {a: arr[frames] for a, arr in c.items()}
    t_rows = t[frames]

    def twice(a: np.ndarray, mirrored: np.ndarray) -> np.ndarray:
        return np.stack([a, mirrored], axis=1).reshape(-1) if flip else a

    flipped = twice(np.zeros(len(frames), dtype=np.int8), np.ones(len(frames), dtype=np.int8))
    full = Block(
        drive.id,
        drive.name,
        twice(frames, frames),
        twice(t_rows, t_rows),
        twice(theta, -theta),
        {a: twice(v, -v) for a, v in cols.items()},
        twice(c_agg, -c_agg),
        twice(f, f),
        twice(split, split),
        flipped,
    )
    for start in range(0, len(full), BLOCK_ROWS):
        part = slice(start, start + BLOCK_ROWS)
        yield Block(
            full.drive_id,
            full.drive,
            full.frame[part],
            full.t[part],
            full.theta[part],
            {a: v[part] for a, v in full.c.items()},
            full.c_agg[part],
            full.f[part],
            full.split[part],
            full.flipped[part],
        )


def _blocks(
    db: Session,
    storage: Storage,
    *,
    drives: Sequence[Drive],
    params: dict[str, Any] | None,
    snapshot: DatasetSnapshot | None,
    split_filter: str | None,
    flip: bool,
) -> tuple[list[str], Iterator[Block]]:
    """The annotator columns and the rows, one drive at a time. The rows are read in their
    own session: a streamed response goes on after the request's session closed."""
    # a reading session of its own, also when ``db`` writes (SQLite: no BEGIN IMMEDIATE)
    bind = db.get_bind()
    assert isinstance(bind, Engine), "sessions are bound to an engine (backend.db.session_factory)"
    engine = bind.execution_options(sqlite_immediate=False)
    if snapshot is not None:
        from backseat.snapshot import load_snapshot

        local = storage.local_dir(snapshot.storage_prefix, storage_cache(storage))
        snap = load_snapshot(local)
        by_id = {int(sd.id): sd for sd in snap.drives if sd.id is not None}
        chosen = [d for d in drives if d.id in by_id]
        split_cfg = snap.split_params

        def frozen() -> Iterator[Block]:
            with session_factory(engine, write=False)() as s:
                for d in chosen:
                    sd = by_id[d.id]
                    t = feedback_service.drive_telemetry(s, d.id)[0]
                    yield from _drive_blocks(
                        d, sd.frames, t, sd.theta, {}, sd.correction_deg, sd.f, split_cfg, split_filter, flip
                    )

        return [], frozen()

    assert params is not None
    ids = [d.id for d in drives]
    user_ids = sorted(
        db.scalars(
            select(Correction.user_id)
            .where(Correction.drive_id.in_(ids or [-1]), Correction.current.is_(True))
            .distinct()
        )
    )
    names = as_dict(db.execute(select(User.id, User.username).where(User.id.in_(user_ids or [-1]))).all())
    annotators = [names[u] for u in user_ids]
    _result, per_drive = feedback_service.stream(db, drives, params)
    by_drive = {d.id: d for d in drives}
    split_cfg = {"val_frac": 0.15, "how": "blocks", "seed": 0}

    def live() -> Iterator[Block]:
        with session_factory(engine, write=False)() as s:
            for df in per_drive(s):
                d = by_drive[df.drive_id]
                c = {names[u]: arr for u, arr in df.per_annotator.items() if u in names}
                t = df.t if df.t is not None else np.zeros(d.n_frames)
                yield from _drive_blocks(
                    d, df.frames, t, df.theta, c, df.correction_deg, df.f, split_cfg, split_filter, flip
                )

    return annotators, live()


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


def _arrow(block: Block, annotators: list[str]) -> Any:
    """The block as a pyarrow table (NaN corrections become nulls: empty in CSV)."""
    import pyarrow as pa

    cols = block.columns(annotators)
    return pa.table({name: pa.array(cols[name], from_pandas=True) for name in columns(annotators)})


def _records(block: Block, annotators: list[str]) -> Iterator[dict[str, Any]]:
    """The block's rows as dicts of plain Python values (None where unlabeled)."""
    cols = block.columns(annotators)
    names = columns(annotators)
    lists = []
    for name in names:
        values = cols[name].tolist()
        if name.startswith("c_") and name != "c_agg":
            values = [None if v != v else v for v in values]  # NaN -> None
        lists.append(values)
    for row in zip(*lists, strict=True):
        yield dict(zip(names, row, strict=True))


def stream_csv(annotators: list[str], blocks: Iterator[Block]) -> Iterator[bytes]:
    """CSV formatted by pyarrow's writer a block at a time (the csv module did ~12k rows/s)."""
    import pyarrow.csv as pacsv

    head = io.StringIO()
    csv.writer(head, lineterminator="\n").writerow(columns(annotators))
    yield head.getvalue().encode()
    opts = pacsv.WriteOptions(include_header=False, quoting_style="needed")
    for block in blocks:
        out = io.BytesIO()
        pacsv.write_csv(_arrow(block, annotators), out, opts)
        yield out.getvalue()


def stream_jsonl(annotators: list[str], blocks: Iterator[Block]) -> Iterator[bytes]:
    for block in blocks:
        yield "".join(json.dumps(r) + "\n" for r in _records(block, annotators)).encode()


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


def stream_parquet(annotators: list[str], blocks: Iterator[Block]) -> Iterator[bytes]:
    """Parquet, one row group per block, each sent as soon as it is written."""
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
    for block in blocks:
        writer.write_table(_arrow(block, annotators).cast(schema))
        yield sink.drain()
    writer.close()
    yield sink.drain()


def stream_webdataset(
    storage: Storage, drives: dict[int, Drive], annotators: list[str], blocks: Iterator[Block]
) -> Iterator[bytes]:
    """One tar (a WebDataset shard): ``<drive>_<frame>[_flip].jpg`` + ``.json`` per example."""
    sink = _Sink()
    tf = tarfile.open(fileobj=sink, mode="w|")  # type: ignore[call-overload]  # noqa: SIM115 - closed below, after the last yield
    for block in blocks:
        d = drives[block.drive_id]
        if not d.has_images:
            continue
        for r in _records(block, annotators):
            _add_example(tf, storage, d, r)
            yield sink.drain()
    tf.close()
    yield sink.drain()


def _add_example(tf: tarfile.TarFile, storage: Storage, d: Drive, r: dict[str, Any]) -> None:
    """One WebDataset example: the frame's JPEG (mirrored for a flipped row) and its row."""
    import cv2

    key = f"{r['drive_id']:06d}_{r['frame']:06d}" + ("_flip" if r["flipped"] else "")
    img = storage.read_bytes(f"{d.storage_prefix}/frames/{r['frame']:06d}.jpg")
    if r["flipped"]:
        arr = cv2.imdecode(np.frombuffer(img, np.uint8), cv2.IMREAD_COLOR)
        assert arr is not None
        img = cv2.imencode(".jpg", cv2.flip(arr, 1), [cv2.IMWRITE_JPEG_QUALITY, 92])[1].tobytes()
    for ext, data in (("jpg", img), ("json", json.dumps(r).encode())):
        info = tarfile.TarInfo(f"{key}.{ext}")
        info.size = len(data)
        info.mtime = 0
        tf.addfile(info, io.BytesIO(data))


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
    annotators, rows = _blocks(
        db, storage, drives=drives, params=params, snapshot=snapshot, split_filter=split, flip=flip
    )
    if fmt == "csv":
        return stream_csv(annotators, rows)
    if fmt == "jsonl":
        return stream_jsonl(annotators, rows)
    if fmt == "parquet":
        return stream_parquet(annotators, rows)
    return stream_webdataset(storage, {d.id: d for d in drives}, annotators, rows)
