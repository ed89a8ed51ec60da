"""Drive-along tasks: the work a live round (labeler ``live``, :mod:`backend.services.round_chain`)
queues once its model is trained and evaluated. Each chosen annotator gets one task in their
queue — "drive along with model N, track T, M minutes" — on a track of the training split (a
seed of its own per task, never a track models are evaluated on); a live round without
people gets one task for the synthetic intervener's preset, which the worker drives
(:mod:`worker.rounds`). The round waits, at step ``drive-along``, until every task has its
minutes, then it is done; the drive-alongs are drives of the round (meta ``round``, listed in
its ``drive_ids``), so the next round's snapshot takes them with their labels.

**The Drive page's URL contract.** A task opens the Drive page preset with its project,
model, track and seed (:func:`drive_url`; the app's pages take their project as ``?project=``,
as ``/models?project=&model=`` does, so this is the route the brief wrote as
``/projects/{id}/drive?...``)::

    /drive?project={project_id}&model={model_id}&track={track}&seed={seed}&task={task_id}

The page opens its drive-along WebSocket (``/api/projects/{project_id}/sim-drive``) with that
model, track and seed and ``task={task_id}``. The server checks the task with
:func:`check_task` when the session opens (the caller's own task, still open, with that
model, track and seed) and, when the drive-along is saved, calls :func:`complete_task` in the
transaction that saves it. A task takes any number of saved drive-alongs (a person
restarts after the car leaves the road): their drive time adds up to ``driven_s``, and the
task is complete once it is within :data:`SLACK_S` of its minutes. :func:`remaining_s` (also
``GET /api/drive-along-tasks/{id}``) is how long the page may still record for it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.domain_errors import Conflict, Forbidden, Invalid, NotFound
from backend.models import (
    TERMINAL_JOB_STATUSES,
    Drive,
    DriveAlongTask,
    JobStatus,
    LabelingPass,
    Project,
    Role,
    Round,
    TrainedModel,
    User,
    utcnow,
)
from backend.services import access
from backend.services import labels as label_service
from backend.services.round_chain import finish
from backend.services.synthetic import SOURCE as SYNTHETIC
from backend.services.synthetic import synthetic_user
from backseat.sim.env import TRAIN_SEEDS

SLACK_S = 1.0
"""A task is complete when its drive-alongs are at most this much short of its minutes (a
drive's time is counted in frames; the last step of a recording is never a frame)."""
STEP = "drive-along"
"""The live round's step while it waits for its tasks."""


def task_seed(round_number: int, position: int) -> int:
    """The track seed of a round's ``position``-th task: a training-split track, another one
    per task and per round (drawn, so rounds do not step through neighbouring seeds)."""
    rng = np.random.default_rng([round_number, position])
    return int(rng.integers(*TRAIN_SEEDS))


def drive_url(task: DriveAlongTask) -> str:
    """Where the task opens (the URL contract in the module docstring)."""
    return (
        f"/drive?project={task.project_id}&model={task.model_id}&track={task.track}"
        f"&seed={task.seed}&task={task.id}"
    )


def remaining_s(task: DriveAlongTask) -> float:
    """Seconds of drive-along the task still asks for (0 once complete)."""
    if task.completed_at is not None:
        return 0.0
    return max(0.0, task.minutes * 60.0 - task.driven_s)


def round_tasks(db: Session, round_id: int) -> list[DriveAlongTask]:
    return list(
        db.scalars(
            select(DriveAlongTask)
            .where(DriveAlongTask.round_id == round_id)
            .order_by(DriveAlongTask.position)
        )
    )


def create_tasks(db: Session, row: Round, *, model_id: int, track: str) -> list[DriveAlongTask]:
    """The live round's tasks (once: a second call returns those made by the first): one per
    annotator of its spec still in the project, in the spec's order, or one for its
    intervener. In the caller's transaction."""
    have = round_tasks(db, row.id)
    if have:
        return have
    spec = row.spec or {}
    minutes = float(spec.get("drive_along_minutes") or 2.0)
    drivers: list[tuple[int | None, str | None]]
    if spec.get("intervener"):
        drivers = [(None, str(spec["intervener"]))]
    else:
        drivers = []
        for uid in dict.fromkeys(spec.get("annotator_ids") or []):
            user = db.get(User, uid)
            # one who left the project since the round began is skipped
            if user is not None and access.project_role(db, user, row.project_id) in (
                Role.annotator,
                Role.admin,
            ):
                drivers.append((uid, None))
    tasks = [
        DriveAlongTask(
            round_id=row.id,
            project_id=row.project_id,
            position=i,
            user_id=uid,
            intervener=intervener,
            model_id=model_id,
            track=track,
            seed=task_seed(row.number, i),
            minutes=minutes,
            driven_s=0.0,
            drive_ids=[],
        )
        for i, (uid, intervener) in enumerate(drivers)
    ]
    db.add_all(tasks)
    db.flush()
    return tasks


def get_task(db: Session, user: User, task_id: int) -> DriveAlongTask:
    """A task the caller may see (a member of its project); 404 otherwise."""
    task = db.get(DriveAlongTask, task_id)
    if task is None or access.project_role(db, user, task.project_id) is None:
        raise NotFound(f"drive-along task {task_id} not found")
    return task


def check_task(
    db: Session, user: User, task_id: int, *, model_id: int | None, track: str, seed: int
) -> DriveAlongTask:
    """The task a drive-along session opened with ``task=`` drives for (the Drive page's
    socket calls this before it starts): the caller's own, still open, its round still
    running, and the session's model, track and seed are the task's. 404 for a task the
    caller cannot see; 403 for another's; 409 for one that is complete or whose round has
    ended (naming ``task``); 422 naming ``model_id`` / ``track`` / ``seed`` for a mismatch.
    Fields are the session's inputs as the socket's query names them (``query.task``)."""
    task = get_task(db, user, task_id)
    if task.user_id != user.id:
        raise Forbidden(f"drive-along task {task.id} is not yours to drive")
    if task.completed_at is not None:
        raise Conflict(f"drive-along task {task.id} is already complete", field="task")
    row = db.get(Round, task.round_id)
    if row is None or row.status in TERMINAL_JOB_STATUSES:
        state = row.status.value if row is not None else "deleted"
        raise Conflict(f"the round of drive-along task {task.id} is {state}", field="task")
    for field, asked, want in (
        ("model_id", model_id, task.model_id),
        ("track", track, task.track),
        ("seed", seed, task.seed),
    ):
        if asked != want:
            raise Invalid(field, f"drive-along task {task.id} drives {field} {want}, not {asked}")
    return task


def complete_task(db: Session, task: DriveAlongTask, drive: Drive, *, last: bool = False) -> DriveAlongTask:
    """Count a saved drive-along toward its task (in the caller's transaction, the one that
    saved ``drive``): its drive time is added, the drive joins the task's round, and the
    task is complete once it has its minutes — or at once with ``last`` (the driver has no
    more to drive: the synthetic intervener's attempt ended early, and the same seed would
    end the same way). The round is settled when that was its last open task. A drive
    counted already is not counted twice; 422 ``drive_id`` (exact: the drive, not an input of
    the caller's request) for a drive of another project."""
    if drive.project_id != task.project_id:
        raise Invalid("drive_id", f"drive {drive.id} is not a drive of the task's project", exact=True)
    # the round first: two people saving their last drive-alongs at once settle it one after
    # the other, the second seeing the first's task complete
    row = db.get(Round, task.round_id, with_for_update=True)
    db.refresh(task)
    if drive.id not in (task.drive_ids or []):
        task.drive_ids = [*(task.drive_ids or []), drive.id]
        task.driven_s = float(task.driven_s) + float(drive.duration_s)
    if task.completed_at is None and (last or task.minutes * 60.0 - task.driven_s <= SLACK_S):
        task.completed_at = utcnow()
    if row is not None:
        if drive.id not in (row.drive_ids or []):
            row.drive_ids = [*(row.drive_ids or []), drive.id]
        row.updated_at = utcnow()
        settle(db, row)
    db.flush()
    return task


def settle(db: Session, row: Round) -> bool:
    """A running live round waiting for its tasks is done once every task is complete;
    returns whether it is done."""
    if row.status != JobStatus.running or row.step != STEP:
        return row.status == JobStatus.succeeded
    db.flush()
    tasks = round_tasks(db, row.id)
    open_ = [t for t in tasks if t.completed_at is None]
    driven = sum(t.driven_s for t in tasks)
    if not tasks:
        finish(row, JobStatus.failed, "none of its annotators is still in the project: nobody to drive along")
        return False
    if open_:
        row.message = (
            f"waiting for {len(open_)} of {len(tasks)} drive-along tasks ({driven / 60:.1f} of "
            f"{sum(t.minutes for t in tasks):.1f} min driven)"
        )
        return False
    who = (
        f"the {tasks[0].intervener} intervener"
        if tasks and tasks[0].intervener
        else f"{len(tasks)} annotators"
    )
    n = len(row.drive_ids or [])
    drives = f"{n} drive-along" + ("" if n == 1 else "s")
    finish(row, JobStatus.succeeded, f"{drives} ({driven / 60:.1f} min) driven with the model by {who}")
    return True


def intervener_username(preset: str) -> str:
    """The login-less account a synthetic intervener preset drives and labels as."""
    return f"synthetic:intervener-{preset}"[:64]


@dataclass(frozen=True)
class _IntervenerAccount:
    """The intervener as :func:`backend.services.synthetic.synthetic_user` names an account."""

    preset: str

    @property
    def name(self) -> str:
        return intervener_username(self.preset).removeprefix("synthetic:")

    def describe(self) -> dict[str, Any]:
        return {"intervener": self.preset}


def label_as_intervener(
    db: Session, *, drive: Drive, preset: str, corrections_deg: np.ndarray
) -> LabelingPass:
    """The intervener's drive-along labels as its completed pass over ``drive`` (once: a pass
    it has already is returned), like the synthetic backseat driver's (source synthetic)."""
    user = synthetic_user(db, _IntervenerAccount(preset))  # type: ignore[arg-type]
    earlier = db.scalar(
        select(LabelingPass).where(LabelingPass.drive_id == drive.id, LabelingPass.user_id == user.id)
    )
    if earlier is not None:
        return earlier
    c = np.asarray(corrections_deg, np.float64)
    if c.shape != (drive.n_frames,):
        raise ValueError(f"{c.shape[0]} labels for drive {drive.id}'s {drive.n_frames} frames")
    lp = label_service.import_labels(db, drive=drive, user=user, corrections_deg=c, source=SYNTHETIC)
    lp.device = {"device": "intervener", "preset": preset}
    db.flush()
    return lp


def task_view(db: Session, task: DriveAlongTask) -> dict[str, Any]:
    """What the queue and the Rounds page show of a task (schemas.rounds.DriveAlongTaskPublic)."""
    row = db.get(Round, task.round_id)
    model = db.get(TrainedModel, task.model_id) if task.model_id is not None else None
    project = db.get(Project, task.project_id)
    user = db.get(User, task.user_id) if task.user_id is not None else None
    return {
        "id": task.id,
        "project_id": task.project_id,
        "project": project.name if project is not None else "",
        "round_id": task.round_id,
        "round": row.number if row is not None else None,
        "round_status": row.status.value if row is not None else "deleted",
        "user_id": task.user_id,
        "username": user.username if user is not None else None,
        "intervener": task.intervener,
        "model_id": task.model_id,
        "model_name": model.name if model is not None else None,
        "track": task.track,
        "seed": task.seed,
        "minutes": task.minutes,
        "driven_s": task.driven_s,
        "remaining_s": remaining_s(task),
        "drive_ids": list(task.drive_ids or []),
        "completed_at": task.completed_at,
        "created_at": task.created_at,
        "url": drive_url(task),
    }


def user_tasks(db: Session, user: User) -> list[DriveAlongTask]:
    """The caller's drive-along tasks in projects they may still drive in: open ones of
    running rounds first (oldest first), then completed ones."""
    tasks = list(
        db.scalars(
            select(DriveAlongTask)
            .where(DriveAlongTask.user_id == user.id)
            .order_by(DriveAlongTask.created_at, DriveAlongTask.id)
        )
    )
    keep = [t for t in tasks if access.project_role(db, user, t.project_id) in (Role.annotator, Role.admin)]
    return sorted(keep, key=lambda t: t.completed_at is not None)
