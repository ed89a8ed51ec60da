"""Streaming export of (drive, frame, timestamp, θ, c per annotator, aggregated c, f,
split) as CSV, JSONL, Parquet or WebDataset tar shards with the images; or, with
``rows="annotators"``, one row per annotator's label of a frame with its labeling pass and
that pass's review status, next to the frame's aggregated c and f.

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

from backend.db import fetch_tuples, session_factory
from backend.models import Correction, DatasetSnapshot, Drive, LabelingPass, User
from backend.services import feedback as feedback_service
from backend.services.labels import LabelFilter, _filter_clauses, as_dict
from backend.storage import Storage
from backseat.datasets import split_indices

ExportFormat = Literal["csv", "jsonl", "parquet", "webdataset"]
RowsKind = Literal["aggregated", "annotators"]
"""``aggregated``: a row per frame with a c column per annotator; ``annotators``: a row per
annotator's label of a frame, with its pass id and review status."""

ANNOTATOR_COLUMNS = [
    "drive_id",
    "drive",
    "frame",
    "t",
    "theta",
    "annotator",
    "pass_id",
    "review_status",
    "c",
    "c_agg",
    "f",
    "split",
    "flipped",
]
"""The columns of per-annotator rows: review_status is empty (null) for a pass not reviewed."""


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


@dataclass
class DriveLabels:
    """One drive's current labels, one per (annotator, frame), sorted by frame."""

    frame: np.ndarray
    annotator: np.ndarray
    pass_id: np.ndarray
    review_status: np.ndarray
    c: np.ndarray


def drive_labels(db: Session, drive_id: int, labels: LabelFilter | None = None) -> DriveLabels:
    """The drive's current labels (``labels``: only those passes), with each label's pass and
    its review status; where an annotator has current labels of one frame in two passes the
    newest counts, as in the aggregation."""
    rows = fetch_tuples(
        db,
        select(Correction.frame_index, Correction.user_id, Correction.pass_id, Correction.c_deg)
        .where(Correction.drive_id == drive_id, Correction.current.is_(True), *_filter_clauses(labels))
        .order_by(Correction.id),
    )
    latest: dict[tuple[int, int], tuple[int, float]] = {}
    for frame, user_id, pass_id, c in rows:
        latest[(int(frame), int(user_id))] = (int(pass_id), float(c))
    pass_ids = sorted({p for p, _c in latest.values()})
    status = as_dict(
        db.execute(
            select(LabelingPass.id, LabelingPass.review_status).where(LabelingPass.id.in_(pass_ids or [-1]))
        ).all()
    )
    user_ids = sorted({u for _f, u in latest})
    names = as_dict(db.execute(select(User.id, User.username).where(User.id.in_(user_ids or [-1]))).all())
    keys = sorted(latest, key=lambda k: (k[0], names.get(k[1], ""), k[1]))
    return DriveLabels(
        frame=np.array([f for f, _u in keys], dtype=np.int64),
        annotator=np.array([names.get(u, str(u)) for _f, u in keys], dtype=object),
        pass_id=np.array([latest[k][0] for k in keys], dtype=np.int64),
        review_status=np.array([status.get(latest[k][0]) for k in keys], dtype=object),
        c=np.array([latest[k][1] for k in keys], dtype=np.float64),
    )


def annotator_columns(block: Block, labels: DriveLabels) -> dict[str, np.ndarray]:
    """The block's frames as per-annotator rows: each row of the block repeated once per
    annotator who labeled its frame (a flipped row's c negated), in ANNOTATOR_COLUMNS."""
    starts = np.searchsorted(labels.frame, block.frame, side="left")
    counts = np.searchsorted(labels.frame, block.frame, side="right") - starts
    row = np.repeat(np.arange(len(block)), counts)
    offset = np.arange(len(row)) - np.repeat(np.cumsum(counts) - counts, counts)
    entry = starts[row] + offset
    agg = block.columns([])
    sign = np.where(block.flipped[row] == 1, -1.0, 1.0)
    return {
        "drive_id": agg["drive_id"][row],
        "drive": agg["drive"][row],
        "frame": agg["frame"][row],
        "t": agg["t"][row],
        "theta": agg["theta"][row],
        "annotator": labels.annotator[entry],
        "pass_id": labels.pass_id[entry],
        "review_status": labels.review_status[entry],
        "c": np.round(sign * labels.c[entry], 4),
        "c_agg": agg["c_agg"][row],
        "f": agg["f"][row],
        "split": agg["split"][row],
        "flipped": agg["flipped"][row],
    }


def _annotator_tables(
    engine: Engine, blocks: Iterator[Block], labels: LabelFilter | None
) -> Iterator[dict[str, np.ndarray]]:
    """Per-annotator rows of each block, reading each drive's labels once (own session)."""
    with session_factory(engine, write=False)() as s:
        current: tuple[int, DriveLabels] | None = None
        for block in blocks:
            if current is None or current[0] != block.drive_id:
                current = (block.drive_id, drive_labels(s, block.drive_id, labels))
            yield annotator_columns(block, current[1])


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


_TYPES = {
    "drive_id": "int64",
    "frame": "int64",
    "pass_id": "int64",
    "flipped": "int8",
    "drive": "string",
    "split": "string",
    "annotator": "string",
    "review_status": "string",
}
"""Column types (every other column is a float64)."""


def _arrow(table: dict[str, np.ndarray], names: list[str]) -> Any:
    """The columns as a pyarrow table (NaN and None become nulls: empty in CSV)."""
    import pyarrow as pa

    return pa.table({name: pa.array(table[name], from_pandas=True) for name in names})


def _records(table: dict[str, np.ndarray], names: list[str]) -> Iterator[dict[str, Any]]:
    """The rows as dicts of plain Python values (None where unlabeled or not reviewed)."""
    lists = []
    for name in names:
        values = table[name].tolist()
        if name not in _TYPES:
            values = [None if v != v else v for v in values]  # NaN -> None
        lists.append(values)
    for row in zip(*lists, strict=True):
        yield dict(zip(names, row, strict=True))


def stream_csv(names: list[str], tables: Iterator[dict[str, np.ndarray]]) -> Iterator[bytes]:
    """CSV formatted by pyarrow's writer a block at a time (the csv module did ~12k rows/s)."""
    import pyarrow.csv as pacsv

    head = io.StringIO()
    csv.writer(head, lineterminator="\n").writerow(names)
    yield head.getvalue().encode()
    opts = pacsv.WriteOptions(include_header=False, quoting_style="needed")
    for table in tables:
        out = io.BytesIO()
        pacsv.write_csv(_arrow(table, names), out, opts)
        yield out.getvalue()


def stream_jsonl(names: list[str], tables: Iterator[dict[str, np.ndarray]]) -> Iterator[bytes]:
    for table in tables:
        yield "".join(json.dumps(r) + "\n" for r in _records(table, names)).encode()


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


def stream_parquet(names: list[str], tables: Iterator[dict[str, np.ndarray]]) -> Iterator[bytes]:
    """Parquet, one row group per block, each sent as soon as it is written."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = pa.schema([(c, pa.type_for_alias(_TYPES.get(c, "float64"))) for c in names])
    sink = _Sink()
    writer = pq.ParquetWriter(sink, schema)
    for table in tables:
        writer.write_table(_arrow(table, names).cast(schema))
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
        for r in _records(block.columns(annotators), columns(annotators)):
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
    rows: RowsKind = "aggregated",
) -> Iterator[bytes]:
    """The export's bytes. ``rows="annotators"`` (not for webdataset): a snapshot's rows take
    the current labels of the passes the snapshot chose, at its frames."""
    annotators, blocks = _blocks(
        db, storage, drives=drives, params=params, snapshot=snapshot, split_filter=split, flip=flip
    )
    if fmt == "webdataset":
        if rows != "aggregated":
            raise ValueError("webdataset shards hold one example per frame: aggregated rows only")
        return stream_webdataset(storage, {d.id: d for d in drives}, annotators, blocks)
    if rows == "annotators":
        names = ANNOTATOR_COLUMNS
        chosen = LabelFilter(**(snapshot.params.get("labels") or {})) if snapshot is not None else None
        bind = db.get_bind()
        assert isinstance(bind, Engine)
        tables = _annotator_tables(bind.execution_options(sqlite_immediate=False), blocks, chosen)
    else:
        names = columns(annotators)
        tables = (b.columns(annotators) for b in blocks)
    if fmt == "csv":
        return stream_csv(names, tables)
    if fmt == "jsonl":
        return stream_jsonl(names, tables)
    return stream_parquet(names, tables)
