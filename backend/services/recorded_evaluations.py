"""Which evaluations fit a model's data, and the checks of an evaluation on recorded drives.

A snapshot of drives recorded in the built-in simulator gets the simulator's evaluation (a
model that saw that camera can drive it); drives from anywhere else (a car, a dash cam) get
offline and replay, which run the model on those drives themselves; a mix gets all three.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.domain_errors import DomainError, Invalid, NotFound
from backend.models import DatasetSnapshot, Drive, Job, TrainedModel
from backend.schemas.jobs import RECORDED_SIMULATORS, EvalSpec

BUILT_IN_SIMULATOR = "backseat/LaneFollow-v0"
"""``meta["simulator"]`` of drives recorded in the built-in simulator."""


@dataclass(frozen=True)
class DataSources:
    simulated: int
    """Drives recorded in the built-in simulator."""
    other: int
    """Drives from anywhere else."""
    with_camera: int | None
    """Drives whose camera geometry is known (``meta["camera"]``): replay can run on them.
    None: unknown (a snapshot with no drive rows; the worker reads its files)."""


def _invalid(field: str, msg: str, status: int = 422) -> DomainError:
    return NotFound(msg, field=field) if status == 404 else Invalid(field, msg)


def data_sources(db: Session, snap: DatasetSnapshot) -> DataSources:
    ids = [int(i) for i in (snap.params or {}).get("drive_ids", [])]
    metas = list(db.scalars(select(Drive.meta).where(Drive.id.in_(ids)))) if ids else []
    if not metas:  # a snapshot written outside the service (no drive rows): as before, simulated
        return DataSources(simulated=1, other=0, with_camera=None)
    sim = sum(1 for m in metas if (m or {}).get("simulator") == BUILT_IN_SIMULATOR)
    cams = sum(1 for m in metas if isinstance((m or {}).get("camera"), dict))
    return DataSources(simulated=sim, other=len(metas) - sim, with_camera=cams)


def expand(db: Session, specs: list[EvalSpec], snap: DatasetSnapshot) -> list[EvalSpec]:
    """``auto`` specs replaced by the evaluations that fit ``snap``'s drives."""
    out: list[EvalSpec] = []
    for spec in specs:
        if spec.simulator != "auto":
            out.append(spec)
            continue
        src = data_sources(db, snap)
        kinds = (["lanefollow"] if src.simulated else []) + (["offline"] if src.other else [])
        if src.other and src.with_camera:
            kinds.append("replay")
        out.extend(spec.model_copy(update={"simulator": k}) for k in kinds)
    return out


def resolve(
    db: Session,
    *,
    spec: EvalSpec,
    project_id: int,
    own_snapshot_id: int | None,
    max_frames: int | None = None,
    field: str = "",
) -> dict[str, Any]:
    """For an offline or replay spec of a model trained on ``own_snapshot_id`` (capped at
    ``max_frames``): the snapshot it runs on, checked, and what the evaluation row and the
    worker need (``track``, ``snapshot_id``, ``split``, ``max_frames``). ``field``: where the
    spec is among the caller's arguments (``evaluate.0``; empty: the spec is the argument)."""
    field = f"{field}." if field else ""
    assert spec.simulator in RECORDED_SIMULATORS
    sid = spec.snapshot_id or own_snapshot_id
    if sid is None:
        raise _invalid(f"{field}snapshot_id", "the model has no training snapshot: name one")
    snap = db.get(DatasetSnapshot, sid)
    if snap is None or snap.project_id != project_id:
        raise _invalid(f"{field}snapshot_id", f"dataset snapshot {sid} not found in the model's project", 404)
    if snap.status != "ready":
        raise _invalid(f"{field}snapshot_id", f"dataset snapshot {sid} is {snap.status}, not ready")
    if spec.split == "validation" and sid != own_snapshot_id:
        raise _invalid(
            f"{field}split",
            f"'validation' is the part of the model's own snapshot ({own_snapshot_id}) it held out; "
            f"on snapshot {sid} use 'all'",
        )
    if spec.simulator == "replay" and data_sources(db, snap).with_camera == 0:
        raise _invalid(
            f"{field}simulator",
            f"replay needs drives whose camera (height, pitch, field of view) is known; "
            f"no drive of snapshot {sid} has one: set the project's camera before importing",
        )
    own = db.get(DatasetSnapshot, own_snapshot_id) if own_snapshot_id is not None else None
    return {
        "track": f"snapshot-{sid}-{spec.split}",
        "snapshot_id": sid,
        "split": spec.split,
        "max_frames": max_frames if spec.split == "validation" else None,
        "camera_warnings": camera_warnings(db, trained_on=own, evaluated=snap),
    }


def _drives(db: Session, snap: DatasetSnapshot | None) -> list[tuple[int, str, dict[str, Any]]]:
    ids = [int(i) for i in ((snap.params or {}).get("drive_ids", []) if snap is not None else [])]
    if not ids:
        return []
    rows = db.execute(select(Drive.id, Drive.name, Drive.meta).where(Drive.id.in_(ids)).order_by(Drive.id))
    return [(i, name, meta or {}) for i, name, meta in rows]


def camera_warnings(
    db: Session, *, trained_on: DatasetSnapshot | None, evaluated: DatasetSnapshot
) -> dict[str, str]:
    """Drive id (as a JSON key) -> a warning, for each drive of ``evaluated`` recorded with a
    camera none of the model's training drives (``trained_on``) had
    (:func:`backseat.cameras.camera_mismatch`). The evaluation still runs (how a model does
    on a new camera is worth knowing); its result states the warning beside that drive's
    figures and in its message. Empty when the cameras agree or are not known."""
    from backseat.cameras import camera_mismatch

    trained = [meta.get("camera") for _, _, meta in _drives(db, trained_on)]
    out: dict[str, str] = {}
    for drive_id, name, meta in _drives(db, evaluated):
        why = camera_mismatch(trained, meta.get("camera"))
        if why is not None:
            out[str(drive_id)] = f"drive {name!r} was {why}"
    return out


def resolve_for_model(db: Session, *, model: TrainedModel, spec: EvalSpec) -> dict[str, Any]:
    job = db.get(Job, model.job_id) if model.job_id is not None else None
    return resolve(
        db,
        spec=spec,
        project_id=model.project_id,
        own_snapshot_id=model.snapshot_id,
        max_frames=(job.config or {}).get("max_frames") if job is not None else None,
    )
