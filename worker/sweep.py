"""The orphan sweep: no job stays "running" forever.

Neither embedded broker redelivers a task whose whole worker was killed, and Redis does so
only after its visibility timeout (hours). So every worker sweeps, at start and every
``job_sweep_interval_s``: a running job whose heartbeat is older than ``job_stale_after_s``
lost its worker. It is re-queued (a new message; the task resumes from the last checkpoint)
until it has been started ``max_attempts`` times, then failed with the reason. A job still
*queued* ``job_resend_queued_after_s`` after its message was sent has its message sent again,
in case the broker lost it (the claim makes the duplicate harmless). Several
workers may sweep at once: rows are taken with ``FOR UPDATE SKIP LOCKED`` on PostgreSQL and
under SQLite's ``BEGIN IMMEDIATE`` write lock, and a redelivered duplicate is ignored by the
task's claim."""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from datetime import datetime, timedelta

from sqlalchemy import Engine, func, or_, select

from backend.core.config import get_settings
from backend.db import write_session
from backend.models import Job, JobStatus, utcnow
from backend.queue import Sender
from backend.services.jobs import dispatch, requeue

log = logging.getLogger(__name__)


@dataclass
class SweepAction:
    job_id: int
    action: str
    """requeued, failed, cancelled (running jobs whose worker died) or resent (queued jobs)."""


def sweep(
    sender: Sender,
    *,
    stale_after_s: float | None = None,
    now: datetime | None = None,
    engine: Engine | None = None,
) -> list[SweepAction]:
    ws = get_settings()
    now = now or utcnow()
    cutoff = now - timedelta(seconds=stale_after_s if stale_after_s is not None else ws.job_stale_after_s)
    actions: list[SweepAction] = []
    to_send: list[Job] = []
    with write_session(engine) as db:
        rows = db.scalars(
            select(Job)
            .where(
                Job.status == JobStatus.running, or_(Job.heartbeat_at.is_(None), Job.heartbeat_at < cutoff)
            )
            .order_by(Job.id)
            .with_for_update(skip_locked=True)
        ).all()
        for job in rows:
            seen = job.heartbeat_at.isoformat(timespec="seconds") if job.heartbeat_at else "never"
            why = f"worker {job.worker} stopped responding (last heartbeat {seen})"
            if job.cancel_requested:
                job.status, job.finished_at, job.message = JobStatus.cancelled, now, f"cancelled; {why}"
                actions.append(SweepAction(job.id, "cancelled"))
            elif job.attempts >= job.max_attempts:
                job.status, job.finished_at = JobStatus.failed, now
                job.error = f"{why}; gave up after {job.attempts} of {job.max_attempts} attempts"
                job.message = "failed: worker lost"
                actions.append(SweepAction(job.id, "failed"))
            else:
                requeue(db, job, message=f"re-queued: {why}")
                to_send.append(job)
                actions.append(SweepAction(job.id, "requeued"))
        resend_cutoff = now - timedelta(seconds=ws.job_resend_queued_after_s)
        waiting = db.scalars(
            select(Job)
            .where(
                Job.status == JobStatus.queued,
                func.coalesce(Job.dispatched_at, Job.created_at) < resend_cutoff,
            )
            .order_by(Job.id)
            .with_for_update(skip_locked=True)
        ).all()
        for job in waiting:
            job.dispatched_at = now
            to_send.append(job)
            actions.append(SweepAction(job.id, "resent"))
    if to_send:
        dispatch(sender, to_send)
    for a in actions:
        log.warning("sweep: job %s %s", a.job_id, a.action)
    return actions


class SweepThread(threading.Thread):
    """Sweeps at start and then every interval, in the worker's main process."""

    def __init__(self, sender: Sender, interval_s: float | None = None) -> None:
        super().__init__(name="backseat-sweep", daemon=True)
        self.sender = sender
        self.interval_s = interval_s or get_settings().job_sweep_interval_s
        self.stopped = threading.Event()

    def run(self) -> None:
        while True:
            try:
                sweep(self.sender)
                from worker.rounds import poke_running  # here: the sweep itself needs no simulator

                poke_running(self.sender)
            except Exception:  # noqa: BLE001 (database briefly down: sweep again next time)
                log.warning("sweep failed", exc_info=True)
            if self.stopped.wait(self.interval_s):
                return
