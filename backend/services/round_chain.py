"""The chain of jobs a round runs (rounds: :mod:`backend.services.rounds`). Round k's drives
are rollouts of a model trained on rounds < k, sent to labeling (the paper's "Future
Research": a safety driver à la DAgger, here safely in simulation).

"Start next round" (:func:`start_round`) freezes a snapshot of the chosen earlier rounds and
queues, on it, a training job with the chosen preset (evaluated as the preset says, on
evaluation-split tracks: the leaderboard row of round k) and behavioral cloning with the same
budget, to compare on the same labeled minutes. The worker's ``backseat.round`` task
(:mod:`worker.rounds`) does the rest once the model is evaluated: drives it on training-split
tracks (never the ones it is evaluated on), saves those drives as round k, and has them
labeled by the synthetic backseat driver or assigns them to the chosen annotators.

A live round (labeler ``live``) does not roll out on its own: it queues drive-along tasks to
the chosen annotators, or one to the synthetic intervener (:mod:`backend.services.
drive_along_tasks`), and waits for their minutes; their drive-alongs, already labeled, are the
round's drives."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.domain_errors import Conflict, DomainError, Invalid
from backend.models import (
    TERMINAL_JOB_STATUSES,
    DatasetSnapshot,
    Drive,
    Evaluation,
    Job,
    JobKind,
    JobStatus,
    Project,
    Role,
    Round,
    TrainedModel,
    User,
    utcnow,
)
from backend.schemas.datasets import SplitParams
from backend.schemas.jobs import EvalSpec, TrainJobConfig
from backend.schemas.rounds import RoundCreate
from backend.services import access
from backend.services import datasets as dataset_service
from backend.services import jobs as job_service
from backend.services.labels import LabelFilter
from backend.storage import Storage
from backseat.losses import BEHAVIORAL_CLONING
from backseat.sim.live import TRACKS


def _bad(field: str, message: str) -> DomainError:
    return Invalid(field, message)


def _busy(what: str, message: str) -> DomainError:
    """409 naming the project or round (not an argument) that is in the way."""
    return Conflict(message, field=what, exact=True)


def _snapshot_name(db: Session, project: Project, number: int) -> str:
    taken = set(db.scalars(select(DatasetSnapshot.name).where(DatasetSnapshot.project_id == project.id)))
    name, n = f"round {number}", 2
    while name in taken:
        name, n = f"round {number} ({n})", n + 1
    return name


def start_round(
    db: Session,
    storage: Storage,
    *,
    project: Project,
    user: User,
    spec: RoundCreate,
    max_attempts: int = job_service.DEFAULT_MAX_ATTEMPTS,
) -> tuple[Round, list[Job]]:
    """Snapshot, round row and its training jobs (uncommitted; the caller commits and then
    dispatches the jobs and the round's first ``backseat.round`` message)."""
    active = db.scalar(
        select(Round).where(Round.project_id == project.id, Round.status.not_in(TERMINAL_JOB_STATUSES))
    )
    if active is not None:
        raise _busy("project", f"round {active.number} is still {active.step}: wait for it or cancel it")
    number = int(db.scalar(select(func.max(Round.number)).where(Round.project_id == project.id)) or 0) + 1
    rounds = sorted(set(spec.rounds)) if spec.rounds is not None else list(range(number))
    if not rounds or rounds[-1] >= number or rounds[0] < 0:
        raise _bad("rounds", f"round {number} trains on earlier rounds only (0 to {number - 1})")
    if spec.evaluate is not None and spec.evaluate.simulator not in ("lanefollow", "auto"):
        raise _bad(
            "evaluate.simulator",
            "a round drives its model in the built-in simulator (lanefollow): its rollouts become drives",
        )
    if spec.labeler == "annotators":
        if not spec.annotator_ids:
            raise _bad("annotator_ids", "name at least one annotator, or choose the synthetic labeler")
        for uid in spec.annotator_ids:
            target = db.get(User, uid)
            if target is None or access.project_role(db, target, project.id) is None:
                raise _bad("annotator_ids", f"user {uid} is not a member of project {project.name!r}")
    _check_live(db, project, spec)
    snap = dataset_service.create_snapshot(
        db,
        storage,
        project=project,
        user=user,
        name=_snapshot_name(db, project, number),
        drive_ids=None,
        setting_name="default",
        setting_version=None,
        params=None,
        fps=spec.fps,
        split=SplitParams().model_dump(),
        # the synthetic labeler's rollouts (and demos) are what a synthetic round trains on; the
        # intervener's drive-alongs what a live round without people trains on
        labels=LabelFilter(
            annotator_ids=spec.labels.annotator_ids,
            review=spec.labels.review,
            include_synthetic=spec.labels.include_synthetic
            or spec.labeler == "synthetic"
            or spec.intervener is not None,
        ),
        rounds=rounds,
    )
    db.flush()
    base = job_service.apply_preset(TrainJobConfig.model_validate({"snapshot_id": snap.id}), spec.preset)
    # a round's evaluation drives the simulator, whatever else its data would fit
    round_eval = (spec.evaluate or EvalSpec()).model_copy(update={"simulator": "lanefollow"})
    evaluate = [job_service.apply_eval_preset(round_eval, spec.preset)]
    if spec.labeler == "live" and evaluate[0].track not in TRACKS:
        raise _bad(
            "evaluate.track",
            f"a live round drives along on the model's track family, and {evaluate[0].track!r} is not "
            f"one a person can drive ({', '.join(TRACKS)})",
        )

    def queue(config: TrainJobConfig, name: str) -> Job:
        return job_service.create_train_job(
            db, config=config, evaluate=evaluate, name=name, user_id=user.id, max_attempts=max_attempts
        )

    train = queue(base, f"round {number}: {spec.preset} ({base.loss}) on {_span(rounds)}")
    bc = None
    if spec.compare_bc:
        bc_config = TrainJobConfig.model_validate({**base.model_dump(), **BEHAVIORAL_CLONING})
        bc = queue(bc_config, f"round {number}: behavioral cloning on the same data")
    jobs = [train] + ([bc] if bc is not None else [])
    row = Round(
        project_id=project.id,
        number=number,
        status=JobStatus.running,
        step="train",
        spec={**spec.model_dump(mode="json"), "rounds": rounds},
        snapshot_id=snap.id,
        train_job_id=train.id,
        bc_job_id=bc.id if bc is not None else None,
        message=f"training on {snap.n_frames} frames of rounds {_span(rounds)}",
        created_by_id=user.id,
    )
    db.add(row)
    db.flush()
    return row, jobs


def _check_live(db: Session, project: Project, spec: RoundCreate) -> None:
    """A live round is driven along by people (members who may label) or by the synthetic
    intervener, never both; the intervener and the minutes belong to live rounds only."""
    if spec.labeler != "live":
        if spec.intervener is not None:
            raise _bad("intervener", "the synthetic intervener drives along in a live round (labeler 'live')")
        return
    if spec.intervener is not None:
        if spec.annotator_ids:
            raise _bad(
                "intervener",
                "a live round is driven along by the chosen annotators or the synthetic intervener, not both",
            )
        return
    if not spec.annotator_ids:
        raise _bad(
            "annotator_ids",
            "name at least one annotator to drive along, or choose the synthetic intervener (intervener)",
        )
    for uid in spec.annotator_ids:
        target = db.get(User, uid)
        role = access.project_role(db, target, project.id) if target is not None else None
        if target is None or role is None:
            raise _bad("annotator_ids", f"user {uid} is not a member of project {project.name!r}")
        if role not in (Role.annotator, Role.admin) or not target.is_active:
            why = "an inactive account" if not target.is_active else f"a {role.value}"
            raise _bad("annotator_ids", f"user {uid} ({target.username}) is {why}: cannot drive along")


def _span(rounds: Sequence[int]) -> str:
    """What a round's job trains on, in its name: "round 0", "rounds 0-2" or "rounds 0, 2"."""
    rs = sorted(set(rounds))
    if len(rs) == 1:
        return f"round {rs[0]}"
    if rs == list(range(rs[0], rs[-1] + 1)):
        return f"rounds {rs[0]}-{rs[-1]}"
    return "rounds " + ", ".join(str(r) for r in rs)


def cancel_round(db: Session, row: Round) -> Round:
    """Stop the round: its jobs still queued or running are cancelled; its rollouts so far
    stay drives of the project."""
    if row.status in TERMINAL_JOB_STATUSES:
        raise _busy("round", f"round {row.number} is already {row.status.value}")
    for job_id in (row.train_job_id, row.bc_job_id):
        job = db.get(Job, job_id) if job_id is not None else None
        if job is not None and job.status not in TERMINAL_JOB_STATUSES:
            job_service.cancel_job(db, job)
        for child in db.scalars(select(Job).where(Job.parent_id == job_id)) if job_id is not None else []:
            if child.status not in TERMINAL_JOB_STATUSES:
                job_service.cancel_job(db, child)
    finish(row, JobStatus.cancelled, "cancelled")
    return row


def finish(row: Round, status: JobStatus, message: str) -> None:
    row.status, row.message = status, message[:500]
    row.step = "done" if status == JobStatus.succeeded else row.step
    row.finished_at = row.updated_at = utcnow()
    row.lease_until = None


# -- read model ----------------------------------------------------------------------------
@dataclass
class ModelResult:
    """A round's trained model (its own, or behavioral cloning on the same data)."""

    job_id: int
    status: str
    model_id: int | None = None
    evaluation_id: int | None = None
    time_lasted_s: dict[str, float] | None = None
    """mean, std, min, max over the evaluation's trials; None until it is evaluated."""


def model_result(db: Session, job_id: int | None) -> ModelResult | None:
    job = db.get(Job, job_id) if job_id is not None else None
    if job is None:
        return None
    out = ModelResult(job_id=job.id, status=job.status.value)
    model = db.scalar(select(TrainedModel).where(TrainedModel.job_id == job.id))
    if model is None:
        return out
    out.model_id = model.id
    ev = db.scalar(
        select(Evaluation)
        .join(Job, Evaluation.job_id == Job.id)
        .where(Evaluation.model_id == model.id, Job.parent_id == job.id, Job.kind == JobKind.evaluate)
        .order_by(Evaluation.id)
    )
    if ev is not None:
        out.evaluation_id = ev.id
        out.time_lasted_s = (ev.summary or {}).get("time_lasted_s") or None
    return out


def labeled_minutes(db: Session, snapshot_id: int | None) -> float | None:
    """Minutes of driving in the snapshot (its labeled drives, whole)."""
    snap = db.get(DatasetSnapshot, snapshot_id) if snapshot_id is not None else None
    if snap is None:
        return None
    ids = (snap.params or {}).get("drive_ids") or []
    total = db.scalar(select(func.sum(Drive.duration_s)).where(Drive.id.in_(ids))) if ids else 0.0
    return float(total or 0.0) / 60.0


def project_rounds(db: Session, project: Project) -> list[Round]:
    return list(db.scalars(select(Round).where(Round.project_id == project.id).order_by(Round.number)))
