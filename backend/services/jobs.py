"""Jobs, models, evaluations and grids: create, queue, cancel, group results.

Keyword-only functions that know nothing about HTTP; the API and the workers (a training job
queues its evaluations, the sweep re-queues orphans) both call them. A job is queued by
committing its row first and then sending the Celery message (the worker re-reads the row),
so ``dispatch`` is called after the commit."""

from __future__ import annotations

import itertools
import logging
import uuid
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from pydantic import ValidationError
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.domain_errors import Conflict, Invalid, NotFound
from backend.models import (
    TERMINAL_JOB_STATUSES,
    DatasetSnapshot,
    Evaluation,
    Grid,
    Job,
    JobKind,
    JobStatus,
    TrainedModel,
    utcnow,
)
from backend.queue import EVALUATE, TRAIN, JobMessage, Sender, send
from backend.schemas.jobs import RECORDED_SIMULATORS, EvalSpec, TrainJobConfig
from backend.services import recorded_evaluations
from backseat.presets import PRESETS

log = logging.getLogger(__name__)

TASK_FOR_KIND = {JobKind.train: TRAIN, JobKind.evaluate: EVALUATE}
QUEUE_FOR_KIND = {kind: task.queue for kind, task in TASK_FOR_KIND.items()}
DEFAULT_MAX_ATTEMPTS = 3


# -- configs -------------------------------------------------------------------------------
def apply_preset(config: TrainJobConfig, preset: str | None) -> TrainJobConfig:
    """Fill the fields the request left out from a named preset."""
    if not preset:
        return config
    p = PRESETS[preset]
    values = {k: v for k, v in {**p.train, **p.data}.items() if k not in config.model_fields_set}
    return type(config).model_validate({**config.model_dump(), **values})


def apply_eval_preset(spec: EvalSpec, preset: str | None) -> EvalSpec:
    """Fill the evaluation fields the request left out from a named preset."""
    if not preset:
        return spec
    values = {k: v for k, v in PRESETS[preset].evaluate.items() if k not in spec.model_fields_set}
    return spec.model_copy(update=values)


def check_snapshot(db: Session, snapshot_id: int, *, field: str = "config.snapshot_id") -> DatasetSnapshot:
    """The snapshot exists and is ready. Who may use it is the caller's check
    (:func:`backend.services.access.require_snapshot_for`), which answers the same 404."""
    snap = db.get(DatasetSnapshot, snapshot_id)
    if snap is None:
        msg = f"dataset snapshot {snapshot_id} not found"
        raise NotFound(msg, field=field)
    if snap.status != "ready":
        msg = f"dataset snapshot {snapshot_id} is {snap.status}, not ready"
        raise Invalid(field, msg)
    return snap


# -- creating and queueing -----------------------------------------------------------------
def create_train_job(
    db: Session,
    *,
    config: TrainJobConfig,
    evaluate: Sequence[EvalSpec] = (),
    name: str = "",
    user_id: int | None = None,
    grid: Grid | None = None,
    max_attempts: int = DEFAULT_MAX_ATTEMPTS,
) -> Job:
    snap = check_snapshot(db, config.snapshot_id)
    if grid is not None and grid.project_id != snap.project_id:  # cannot happen: one base snapshot
        raise ValueError(f"grid {grid.id} and snapshot {snap.id} are in different projects")
    evaluate = recorded_evaluations.expand(db, list(evaluate), snap)
    for k, spec in enumerate(evaluate):  # refused now, not when the model is done
        if spec.simulator in RECORDED_SIMULATORS:
            recorded_evaluations.resolve(
                db,
                spec=spec,
                project_id=snap.project_id,
                own_snapshot_id=snap.id,
                max_frames=config.max_frames,
                field=f"evaluate.{k}",
            )
    # the core's config, resolved once (lr: the rate the job will use, not "the default")
    doc = {**config.model_dump(), **config.train_config().settings_dict()}
    doc["evaluate"] = [s.model_dump() for s in evaluate]
    job = Job(
        kind=JobKind.train,
        status=JobStatus.queued,
        name=name or default_train_name(config),
        config=doc,
        project_id=snap.project_id,
        snapshot_id=config.snapshot_id,
        grid_id=grid.id if grid is not None else None,
        queue=QUEUE_FOR_KIND[JobKind.train],
        celery_task_id=str(uuid.uuid4()),
        max_attempts=max_attempts,
        created_by_id=user_id,
        message="queued",
    )
    db.add(job)
    db.flush()
    return job


def config_lr(config: TrainJobConfig) -> float:
    """The job's learning rate: its own, or its network's default."""
    return config.train_config().learning_rate


def default_train_name(config: TrainJobConfig) -> str:
    bc = " threshold" if config.threshold else ""
    return f"{config.loss}{bc} α={config.alpha:g} lr={config_lr(config):g} seed={config.seed}"


def create_eval_job(
    db: Session,
    *,
    model: TrainedModel,
    spec: EvalSpec,
    user_id: int | None = None,
    parent_id: int | None = None,
    grid_id: int | None = None,
    max_attempts: int = DEFAULT_MAX_ATTEMPTS,
) -> tuple[Job, Evaluation]:
    if spec.simulator == "auto":  # callers expand it; a lone one falls back to the data's first fit
        snap = db.get(DatasetSnapshot, model.snapshot_id) if model.snapshot_id is not None else None
        fits = recorded_evaluations.expand(db, [spec], snap) if snap is not None else []
        spec = fits[0] if fits else spec.model_copy(update={"simulator": "lanefollow"})
    config: dict[str, Any] = {"model_id": model.id, **spec.model_dump()}
    track: str = spec.track
    if spec.simulator in RECORDED_SIMULATORS:
        config.update(recorded_evaluations.resolve_for_model(db, model=model, spec=spec))
        track = config["track"]
    job = Job(
        kind=JobKind.evaluate,
        status=JobStatus.queued,
        name=f"evaluate model {model.id} on {spec.simulator}/{track}",
        config=config,
        project_id=model.project_id,
        snapshot_id=None,
        grid_id=grid_id,
        parent_id=parent_id,
        queue=QUEUE_FOR_KIND[JobKind.evaluate],
        celery_task_id=str(uuid.uuid4()),
        max_attempts=max_attempts,
        created_by_id=user_id,
        message="queued",
    )
    db.add(job)
    db.flush()
    ev = Evaluation(
        project_id=model.project_id,
        model_id=model.id,
        job_id=job.id,
        simulator=spec.simulator,
        track=track,
        trials=spec.trials,
        seed=spec.seed,
        max_seconds=spec.max_seconds,
    )
    db.add(ev)
    db.flush()
    job.config = {**job.config, "evaluation_id": ev.id}
    return job, ev


def dispatch(sender: Sender, jobs: Iterable[Job]) -> None:
    """Send the Celery message of each (committed) queued job. Tasks take only the job id."""
    for job in jobs:
        task = TASK_FOR_KIND[JobKind(job.kind)]
        send(sender, task, JobMessage(job_id=job.id), task_id=job.celery_task_id)


def requeue(db: Session, job: Job, *, message: str) -> Job:
    """Back to queued with a fresh Celery task id (the caller dispatches after commit)."""
    job.status = JobStatus.queued
    job.celery_task_id = str(uuid.uuid4())
    job.message = message[:500]
    job.heartbeat_at = None
    job.dispatched_at = utcnow()
    return job


# -- cancel --------------------------------------------------------------------------------
def cancel_job(db: Session, job: Job, *, sender: Any = None) -> Job:
    """A queued job is cancelled at once; a running one gets the flag its task checks between
    steps (through its heartbeat) and ends as cancelled within a heartbeat."""
    if job.status in TERMINAL_JOB_STATUSES:
        raise Conflict(f"job {job.id} is already {job.status.value}")
    job.cancel_requested = True
    if job.status == JobStatus.queued:
        job.status = JobStatus.cancelled
        job.finished_at = utcnow()
        job.message = "cancelled before it started"
        if sender is not None and job.celery_task_id:
            try:  # a courtesy: the task also sees the row is cancelled and exits
                sender.control.revoke(job.celery_task_id)
            except Exception:  # noqa: BLE001 (the broker may be down; the row is what counts)
                log.warning("revoke of %s failed", job.celery_task_id, exc_info=True)
    else:
        job.message = "cancel requested"
    return job


# -- grids ---------------------------------------------------------------------------------
GRID_AXES = ("loss", "alpha", "lr", "threshold", "seed")


def grid_configs(
    base: TrainJobConfig, axes: dict[str, list[Any]], preset: str | None = None
) -> list[TrainJobConfig]:
    """Every combination of the (non-empty) axes over ``base``; Invalid names ``axes.<axis>``."""
    base = apply_preset(base, preset)
    axes = {a: axes[a] for a in GRID_AXES if axes.get(a)}
    names = list(axes)
    out = []
    for combo in itertools.product(*(axes[n] for n in names)):
        try:
            out.append(
                TrainJobConfig.model_validate({**base.model_dump(), **dict(zip(names, combo, strict=True))})
            )
        except ValidationError as exc:  # an axis value the config refuses, e.g. alpha 2
            problems = [(f"axes.{'.'.join(str(p) for p in e['loc'])}", e["msg"]) for e in exc.errors()]
            raise Invalid(*problems[0], more=problems[1:]) from None
    return out


def create_grid(
    db: Session,
    *,
    base: TrainJobConfig,
    axes: dict[str, list[Any]],
    evaluate: Sequence[EvalSpec],
    preset: str | None = None,
    name: str = "",
    max_jobs: int = 200,
    user_id: int | None = None,
    max_attempts: int = DEFAULT_MAX_ATTEMPTS,
) -> tuple[Grid, list[Job]]:
    """One training job per combination of ``axes`` (each of :data:`GRID_AXES` to a list of
    values; empty: not varied) over ``base``, each evaluated on ``evaluate``."""
    configs = grid_configs(base, axes, preset)
    if len(configs) > max_jobs:
        raise Invalid("axes", f"the grid has {len(configs)} jobs, more than max_jobs={max_jobs}")
    snap = check_snapshot(db, base.snapshot_id, field="base.snapshot_id")
    specs = [apply_eval_preset(s, preset) for s in evaluate]
    spec = {  # the grid as asked for, which its results are grouped by
        "name": name,
        "preset": preset,
        "base": base.model_dump(mode="json"),
        "axes": {a: list(axes.get(a) or []) for a in GRID_AXES},
        "evaluate": [s.model_dump(mode="json") for s in evaluate],
        "max_jobs": max_jobs,
    }
    grid = Grid(
        project_id=snap.project_id,
        name=name or f"grid of {len(configs)}",
        spec=spec,
        created_by_id=user_id,
    )
    db.add(grid)
    db.flush()
    jobs = [
        create_train_job(db, config=c, evaluate=specs, user_id=user_id, grid=grid, max_attempts=max_attempts)
        for c in configs
    ]
    return grid, jobs


def _stats(values: Sequence[float]) -> dict[str, float]:
    v = np.asarray(values, dtype=np.float64)
    if len(v) == 0:
        return {}
    return {
        "mean": float(v.mean()),
        "std": float(v.std()),
        "min": float(v.min()),
        "max": float(v.max()),
        "n": len(v),
    }


def grid_groups(db: Session, grid: Grid) -> list[dict[str, Any]]:
    """Results per cell of the grid: the varying axes other than seed; within a cell, each
    training run (seed) is one model, evaluated for N trials per track. Reports the spread of
    the models' mean time lasted (the paper's error bars) and over all trials pooled."""
    jobs = db.scalars(
        select(Job).where(Job.grid_id == grid.id, Job.kind == JobKind.train).order_by(Job.id)
    ).all()
    axes = [a for a in GRID_AXES if a != "seed" and len(grid.spec.get("axes", {}).get(a) or []) > 1]
    models = {
        m.job_id: m for m in db.scalars(select(TrainedModel).where(TrainedModel.grid_id == grid.id)).all()
    }
    evals: dict[int, list[Evaluation]] = {}
    if models:
        for ev in db.scalars(
            select(Evaluation).where(Evaluation.model_id.in_([m.id for m in models.values()]))
        ).all():
            evals.setdefault(ev.model_id, []).append(ev)
    groups: dict[tuple[Any, ...], dict[str, Any]] = {}
    for job in jobs:
        key = tuple(job.config.get(a) for a in axes)
        g = groups.setdefault(
            key,
            {
                "params": dict(zip(axes, key, strict=True)),
                "jobs": [],
                "models": [],
                "status": {},
                "_per_track": {},
            },
        )
        g["jobs"].append(job.id)
        g["status"][job.status.value] = g["status"].get(job.status.value, 0) + 1
        model = models.get(job.id)
        if model is None:
            continue
        g["models"].append(model.id)
        for ev in evals.get(model.id, []):
            s = (ev.summary or {}).get("time_lasted_s")
            if not s:
                continue
            per = g["_per_track"].setdefault(f"{ev.simulator}/{ev.track}", {"model_means": [], "trials": []})
            per["model_means"].append(s["mean"])
            per["trials"].extend(t.time_lasted_s for t in ev.trial_rows)
    out = []
    for g in groups.values():
        per_track = g.pop("_per_track")
        g["results"] = {
            track: {
                "time_lasted_s_over_models": _stats(v["model_means"]),
                "time_lasted_s_over_trials": _stats(v["trials"]),
            }
            for track, v in per_track.items()
        }
        out.append(g)
    return out


def count_jobs(db: Session, *filters: Any) -> int:
    return int(db.scalar(select(func.count()).select_from(Job).where(*filters)) or 0)
