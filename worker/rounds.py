"""The ``backseat.round`` task: moves a round (:mod:`backend.services.round_chain`) along.

A round waits for its model's training job and that job's evaluation; then this task drives
the model on training-split tracks (``trials`` drives, each to its failure or its share of
``max_minutes``), saves the drives as the round's rollouts, and has them labeled by the
synthetic backseat driver or shares them among the chosen annotators; the round is then done
(people's labels arrive afterwards, through the labeling page).

It is sent when an evaluation finishes (worker/tasks.py) and by every worker's sweep for each
running round (so a lost message or a failed training job is noticed within a sweep). Any
number of messages is harmless: a lease on the row lets one worker at a time advance it, and
each step is idempotent (a rollout is saved once per (round, drive) key, a drive labeled or
assigned once).
"""

from __future__ import annotations

import contextlib
import logging
import tempfile
from datetime import timedelta
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import Engine, select

from backend.core.config import get_settings
from backend.db import read_session, write_session
from backend.domain_errors import Conflict
from backend.models import (
    TERMINAL_JOB_STATUSES,
    Drive,
    DriveAlongTask,
    Job,
    JobStatus,
    Project,
    Round,
    TrainedModel,
    utcnow,
)
from backend.queue import ROUND, RoundMessage, Sender
from backend.queue import send as send_message
from backend.services import drive_along_tasks
from backend.services.assignments import bulk_assign
from backend.services.car_rounds import DRIVEN_BY
from backend.services.round_chain import finish, model_result
from backend.services.synthetic import label_drive
from backend.storage import Storage
from backseat.drive import Drive as CoreDrive
from worker.celery_app import app
from worker.rollouts import Policy, ingest_rollout, record_rollout, saved_rollouts

log = logging.getLogger(__name__)

LEASE_S = 900.0
"""How long one worker may hold a round while it drives and labels (minutes of rollouts take
seconds to record); a worker that died holding it lets the next sweep's message take over."""


def rollout_seed(number: int, trial: int) -> int:
    """Seed of round ``number``'s ``trial``-th rollout: other rounds drive other tracks."""
    return 1_000_003 * number + trial


def send(sender: Sender, round_id: int) -> None:
    send_message(sender, ROUND, RoundMessage(round_id=round_id))


def notify_for_evaluation(sender: Sender, job_id: int) -> None:
    """After an evaluation job: the round waiting on it (if any) moves on now."""
    with read_session() as db:
        job = db.get(Job, job_id)
        parent = job.parent_id if job is not None else None
        row = (
            db.scalar(select(Round.id).where(Round.train_job_id == parent, Round.status == JobStatus.running))
            if parent is not None
            else None
        )
    if row is not None:
        send(sender, row)


def poke_running(sender: Sender, *, engine: Engine | None = None) -> list[int]:
    """The sweep's part: a message for every running round nobody holds."""
    now = utcnow()
    with read_session(engine) as db:
        ids = [
            r.id
            for r in db.scalars(select(Round).where(Round.status == JobStatus.running))
            if r.lease_until is None or r.lease_until < now
        ]
    for rid in ids:
        send(sender, rid)
    return ids


def _take(round_id: int, engine: Engine | None) -> dict[str, Any] | None:
    """The lease and what the next step needs, or None when there is nothing to do now."""
    with write_session(engine) as db:
        row = db.get(Round, round_id, with_for_update=True)
        now = utcnow()
        if row is None or row.status in TERMINAL_JOB_STATUSES:
            return None
        if row.lease_until is not None and row.lease_until > now:
            return None
        live = (row.spec or {}).get("labeler") == "live"
        if row.step == drive_along_tasks.STEP and not _open_intervener_tasks(db, row):
            drive_along_tasks.settle(db, row)  # people's tasks: their saves settle it
            return None
        if row.step == "train":
            job = db.get(Job, row.train_job_id) if row.train_job_id is not None else None
            result = model_result(db, row.train_job_id)
            if job is None or result is None:
                finish(row, JobStatus.failed, "its training job was deleted")
                return None
            if job.status in (JobStatus.failed, JobStatus.cancelled):
                finish(row, JobStatus.failed, f"training job {job.id} {job.status.value}: {job.error or ''}")
                return None
            ev_job = db.scalar(select(Job).where(Job.parent_id == job.id).order_by(Job.id))
            if ev_job is None or ev_job.status not in TERMINAL_JOB_STATUSES:
                return None
            if ev_job.status != JobStatus.succeeded:
                finish(row, JobStatus.failed, f"evaluation job {ev_job.id} {ev_job.status.value}")
                return None
            lasted = (result.time_lasted_s or {}).get("mean")
            if live:  # no rollouts of its own: drive-along tasks, in people's queues or the intervener's
                assert result.model_id is not None
                track = job.config["evaluate"][0]["track"]
                row.step = drive_along_tasks.STEP
                drive_along_tasks.create_tasks(db, row, model_id=result.model_id, track=track)
                drive_along_tasks.settle(db, row)
                row.message = f"model {result.model_id} lasted {lasted or 0:.1f} s; {row.message}"
                if not _open_intervener_tasks(db, row):
                    row.updated_at = now
                    return None
            else:
                row.step = "rollouts"
                row.message = (
                    f"model {result.model_id} lasted {lasted or 0:.1f} s; driving it on training tracks"
                )
        row.lease_until = now + timedelta(seconds=LEASE_S)
        row.updated_at = now
        model = db.scalar(select(TrainedModel).where(TrainedModel.job_id == row.train_job_id))
        train_job = db.get(Job, row.train_job_id) if row.train_job_id is not None else None
        assert model is not None and train_job is not None
        evaluation = train_job.config["evaluate"][0]  # an EvalSpec, dumped whole by start_round
        return {
            "id": row.id,
            "number": row.number,
            "project_id": row.project_id,
            "step": row.step,
            "spec": dict(row.spec),
            "drive_ids": list(row.drive_ids or []),
            "model_id": model.id,
            "model_name": model.name,
            "artifact": model.artifact_key,
            # rollouts drive the family of tracks the model is evaluated on, from the training split
            "track": evaluation["track"],
            "max_seconds": evaluation.get("max_seconds") or 60.0,
        }


def advance(
    round_id: int,
    *,
    policy: Policy | None = None,
    storage: Storage | None = None,
    engine: Engine | None = None,
) -> str:
    """Do what the round waits for, if it can be done now; returns its step afterwards."""
    todo = _take(round_id, engine)
    if todo is None:
        with read_session(engine) as db:
            row = db.get(Round, round_id)
            return row.step if row is not None else "gone"
    storage = storage or Storage.from_settings(get_settings())
    try:
        if todo["step"] == drive_along_tasks.STEP:
            drive_intervener_tasks(todo, policy=policy, storage=storage, engine=engine)
            with write_session(engine) as db:
                row = db.get(Round, round_id)
                assert row is not None
                drive_along_tasks.settle(db, row)
                row.lease_until = None
        if todo["step"] == "rollouts":
            todo["drive_ids"] = save_round_rollouts(todo, policy=policy, storage=storage, engine=engine)
            with write_session(engine) as db:
                row = db.get(Round, round_id)
                assert row is not None
                row.drive_ids, row.step, row.updated_at = todo["drive_ids"], "labeling", utcnow()
            todo["step"] = "labeling"
        if todo["step"] == "labeling":
            with write_session(engine) as db:
                row = db.get(Round, round_id)
                assert row is not None
                finish(row, JobStatus.succeeded, label_rollouts(db, todo))
    except Exception as exc:  # noqa: BLE001 (the round says what failed; its drives so far stay)
        log.exception("round %s failed in step %s", round_id, todo["step"])
        with write_session(engine) as db:
            row = db.get(Round, round_id)
            if row is not None:
                finish(row, JobStatus.failed, f"{todo['step']} failed: {type(exc).__name__}: {exc}")
    with read_session(engine) as db:
        row = db.get(Round, round_id)
        return row.step if row is not None else "gone"


def drive_along_with_intervener(
    policy: Policy, *, preset: str, track: str, seed: int, seconds: float, spool: Path
) -> tuple[CoreDrive, np.ndarray]:
    """One drive-along of ``policy`` on ``track`` / ``seed`` for at most ``seconds``, the
    synthetic intervener's ``preset`` watching and taking over as a person would
    (:class:`backseat.sim.drive_along.DriveAlong`); returns the drive (θ the model's, meta
    ``drive_along`` and ``interventions``) and its labels in degrees. Its frames are spooled
    to ``spool`` as the JPEGs a person's drive-along streams (30 minutes would be ~2 GB raw)."""
    from backend.services.sim_drives import encode_jpeg
    from backseat.drive import LazyFrames
    from backseat.sim.intervener import INTERVENER_PRESETS
    from backseat.sim.live import LiveDrive

    intervener = INTERVENER_PRESETS[preset]
    n = 0

    def keep(frame: np.ndarray) -> None:
        nonlocal n
        (spool / f"{n:06d}.jpg").write_bytes(encode_jpeg(frame))
        n += 1

    live = LiveDrive(track=track, seed=seed, time_limit_s=seconds)
    along = intervener.drive_along(lambda obs: float(np.clip(policy(obs), -1.0, 1.0)), live, on_frame=keep)
    drive = along.to_drive(LazyFrames(spool, n), meta={"intervener": intervener.describe()})
    return drive, along.labels()


def _save_drive_along(
    drive: CoreDrive,
    todo: dict[str, Any],
    *,
    task_id: int,
    preset: str,
    key: str,
    storage: Storage,
    engine: Engine | None,
) -> int:
    """The intervener's drive-along as a drive of the round, tagged as a person's is."""
    drive.meta.update(
        recorded_by=drive_along_tasks.intervener_username(preset),
        **{DRIVEN_BY: {"model_id": todo["model_id"], "round": todo["number"]}},
    )
    provenance = {
        "source": "drive-along",
        "model_id": todo["model_id"],
        "model": todo["model_name"],
        "round_id": todo["id"],
        "task_id": task_id,
        "intervener": preset,
        "split": "train",
        "round": todo["number"],
    }
    return ingest_rollout(
        drive,
        project_id=todo["project_id"],
        key=key,
        round_=todo["number"],
        provenance=provenance,
        name=f"round {todo['number']} drive-along: {preset} intervener (model {todo['model_id']})",
        storage=storage,
        engine=engine,
    )


def _open_intervener_tasks(db: Any, row: Round) -> list[DriveAlongTask]:
    return [
        t
        for t in drive_along_tasks.round_tasks(db, row.id)
        if t.intervener is not None and t.completed_at is None
    ]


def drive_intervener_tasks(
    todo: dict[str, Any], *, policy: Policy | None, storage: Storage, engine: Engine | None
) -> list[int]:
    """Drive the live round's open tasks of the synthetic intervener, each saved like a
    person's drive-along: a drive of the round tagged with its model and recorded by the
    intervener's account, labeled by it (one completed pass), counted toward its task. One
    attempt per task: the same seed and a deterministic policy would end an attempt that ends
    early the same way again. Idempotent: a drive saved by an earlier delivery (its key) is
    not saved again, only labeled if it is not yet. Returns the drives."""
    with read_session(engine) as db:
        row = db.get(Round, todo["id"])
        assert row is not None
        plan = [
            (t.id, str(t.intervener), t.track, t.seed, drive_along_tasks.remaining_s(t))
            for t in _open_intervener_tasks(db, row)
        ]
        saved = saved_rollouts(db, todo["project_id"])
    if plan and policy is None:
        from backseat.policy import load_policy
        from worker.training import cache_dir

        policy = load_policy(storage.local_dir(todo["artifact"], cache_dir()))
    ids: list[int] = []
    for task_id, preset, track, seed, seconds in plan:
        assert policy is not None
        key = f"drive-along task {task_id}"
        with tempfile.TemporaryDirectory(prefix="backseat-drive-along-") as spool:
            drive, labels = drive_along_with_intervener(
                policy, preset=preset, track=track, seed=seed, seconds=seconds, spool=Path(spool)
            )
            if key not in saved:
                saved[key] = _save_drive_along(
                    drive, todo, task_id=task_id, preset=preset, key=key, storage=storage, engine=engine
                )
        with write_session(engine) as db:
            task = db.get(DriveAlongTask, task_id, with_for_update=True)
            d = db.get(Drive, saved[key])
            if task is None or d is None or task.completed_at is not None:
                continue
            drive_along_tasks.label_as_intervener(db, drive=d, preset=preset, corrections_deg=labels)
            drive_along_tasks.complete_task(db, task, d, last=True)
        ids.append(saved[key])
    return ids


def save_round_rollouts(
    todo: dict[str, Any], *, policy: Policy | None, storage: Storage, engine: Engine | None
) -> list[int]:
    spec = todo["spec"]
    trials, number = int(spec["trials"]), int(todo["number"])
    per_drive_s = min(float(spec["max_minutes"]) * 60.0 / trials, float(todo["max_seconds"]))
    with read_session(engine) as db:
        saved = saved_rollouts(db, todo["project_id"])
    if policy is None:
        from backseat.policy import load_policy
        from worker.training import cache_dir

        policy = load_policy(storage.local_dir(todo["artifact"], cache_dir()))
    ids: list[int] = []
    for trial in range(trials):
        key = f"round {todo['id']}:{trial}"
        if key in saved:
            ids.append(saved[key])
            continue
        seed = rollout_seed(number, trial)
        provenance = {
            "source": "rollout",
            "model_id": todo["model_id"],
            "model": todo["model_name"],
            "round_id": todo["id"],
            "trial": trial,
            "trial_seed": seed,
            "split": "train",
            "round": number,
        }
        drive = record_rollout(
            policy,
            track=todo["track"],
            track_seed=None,
            trial_seed=seed,
            seconds=per_drive_s,
            describe=provenance,
            split="train",
        )
        ids.append(
            ingest_rollout(
                drive,
                project_id=todo["project_id"],
                key=key,
                round_=number,
                provenance=provenance,
                # short: the model (named after the round's training job) is in the provenance
                name=f"round {number} rollout {trial + 1}/{trials} (model {todo['model_id']})",
                storage=storage,
                engine=engine,
            )
        )
    return ids


def label_rollouts(db: Any, todo: dict[str, Any]) -> str:
    """Synthetic labels, or assignments; returns the round's closing message."""
    spec, ids = todo["spec"], todo["drive_ids"]
    drives = list(db.scalars(select(Drive).where(Drive.id.in_(ids), Drive.deleted_at.is_(None))))
    seconds = sum(d.duration_s for d in drives)
    length = f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.0f} s"
    if spec["labeler"] == "synthetic":
        for d in drives:
            with contextlib.suppress(Conflict):  # labeled by an earlier delivery
                label_drive(db, drive=d)
        return f"{len(drives)} rollouts ({length}) labeled by the synthetic backseat driver"
    project = db.get(Project, todo["project_id"])
    people = spec["annotator_ids"]
    bulk_assign(db, project=project, drive_ids=[d.id for d in drives], user_ids=people, k=1)
    return f"{len(drives)} rollouts ({length}) queued for labeling by {len(people)} annotators"


@app.task(name=ROUND.name)
def advance_round(round_id: int) -> dict[str, Any]:
    """Move the round along (see the module docstring)."""
    return {"round_id": round_id, "step": advance(round_id)}
