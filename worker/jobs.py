"""A job's life in a worker: claim the row, heartbeat, report progress, finish.

Every write after the claim is guarded by the attempt number the claim took: once the sweep
has re-queued a job (its worker looked dead) and another worker has claimed it, the old
process's writes match no row, its heartbeat notices, and it stops. That, plus the status
check in :func:`claim`, makes the tasks idempotent by job id: a duplicate or late message for
a finished or live job does nothing."""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
from dataclasses import dataclass, field
from datetime import timedelta
from typing import Any

from sqlalchemy import update
from sqlalchemy.orm import Session

from backend.core.config import get_settings
from backend.db import get_engine, write_session
from backend.models import TERMINAL_JOB_STATUSES, Job, JobMetric, JobStatus, utcnow

log = logging.getLogger(__name__)


class JobCancelled(Exception):
    """Raised inside a task (between steps) when its job's cancel flag is set."""


class LeaseLost(Exception):
    """Another worker owns the job now (the sweep re-queued it); this process stops."""


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


@dataclass
class Claim:
    """This process's hold on a job: its attempt number, and the flags the heartbeat sets."""

    job_id: int
    attempt: int
    kind: str
    config: dict[str, Any]
    cancel: threading.Event = field(default_factory=threading.Event)
    lost: threading.Event = field(default_factory=threading.Event)
    _stop: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None
    _last_report: float = 0.0

    # -- the heartbeat thread ----------------------------------------------------------
    def start_heartbeat(self, interval_s: float | None = None) -> None:
        interval = interval_s or get_settings().job_heartbeat_s
        self._thread = threading.Thread(
            target=self._beat, args=(interval,), name=f"heartbeat-job-{self.job_id}", daemon=True
        )
        self._thread.start()

    def stop_heartbeat(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10)

    def _beat(self, interval: float) -> None:
        while not self._stop.wait(interval):
            try:
                self.heartbeat()
            except Exception:  # noqa: BLE001 (a locked or briefly unreachable DB: try next beat)
                log.warning("job %s: heartbeat failed", self.job_id, exc_info=True)

    def heartbeat(self) -> None:
        with write_session() as db:
            res = db.execute(self._mine(update(Job)).values(heartbeat_at=utcnow()))
            if res.rowcount == 0:  # type: ignore[attr-defined]
                self.lost.set()
                return
            job = db.get(Job, self.job_id)
            if job is not None and job.cancel_requested:
                self.cancel.set()

    def _mine(self, stmt: Any) -> Any:
        return stmt.where(
            Job.id == self.job_id, Job.attempts == self.attempt, Job.status == JobStatus.running
        )

    # -- checks between steps ----------------------------------------------------------
    def should_stop(self) -> bool:
        return self.cancel.is_set() or self.lost.is_set()

    def check(self) -> None:
        """Raise JobCancelled / LeaseLost if the job should stop now."""
        if self.lost.is_set():
            raise LeaseLost(f"job {self.job_id}: another worker owns attempt > {self.attempt}")
        if self.cancel.is_set():
            raise JobCancelled(f"job {self.job_id} cancelled")

    # -- writes ------------------------------------------------------------------------
    def locked_job(self, db: Session) -> Job:
        """The job row, locked, if this claim still owns it; else LeaseLost."""
        job = db.get(Job, self.job_id, with_for_update=True, populate_existing=True)
        if job is None or job.attempts != self.attempt or job.status != JobStatus.running:
            self.lost.set()
            raise LeaseLost(f"job {self.job_id}: no longer attempt {self.attempt} of a running job")
        return job

    def report(
        self,
        *,
        force: bool = False,
        metrics: tuple[str, int, int, dict[str, Any]] | None = None,
        **fields: Any,
    ) -> bool:
        """Update progress fields and append a metrics row (kind, step, epoch, values); unless
        ``force``, at most once per job_metrics_interval_s. Returns whether it wrote."""
        now = time.monotonic()
        if not force and now - self._last_report < get_settings().job_metrics_interval_s:
            return False
        from worker.threads import set_threads

        set_threads(force=False)  # follow the machine's load (one thread while others use the cores)
        self._last_report = now
        with write_session() as db:
            job = self.locked_job(db)
            for k, v in fields.items():
                setattr(job, k, v)
            job.heartbeat_at = utcnow()
            if job.cancel_requested:
                self.cancel.set()
            if metrics is not None:
                kind, step, epoch, values = metrics
                db.add(JobMetric(job_id=self.job_id, kind=kind, step=step, epoch=epoch, metrics=values))
        return True

    def finish(
        self, status: JobStatus, *, message: str = "", error: str | None = None, **fields: Any
    ) -> None:
        with write_session() as db:
            job = self.locked_job(db)
            job.status = status
            job.finished_at = utcnow()
            job.message = message[:500]
            job.error = error
            job.eta_s = 0.0 if status == JobStatus.succeeded else None
            for k, v in fields.items():
                setattr(job, k, v)


def claim(job_id: int, task_id: str | None, *, kind: str) -> Claim | None:
    """Take the job for this process, or None when there is nothing to do: the row is gone,
    finished, cancelled, or running with a fresh heartbeat on another worker (a duplicate
    delivery), or it has used up its attempts."""
    ws = get_settings()
    with write_session() as db:
        job = db.get(Job, job_id, with_for_update=True)
        if job is None:
            log.warning("job %s: no such row; dropping the message", job_id)
            return None
        if job.kind.value != kind:
            log.error("job %s is a %s job, not %s; dropping the message", job_id, job.kind.value, kind)
            return None
        if job.status in TERMINAL_JOB_STATUSES:
            log.info("job %s is already %s; nothing to do", job_id, job.status.value)
            return None
        now = utcnow()
        if job.status == JobStatus.running:
            hb = job.heartbeat_at
            if hb is not None and now - hb < timedelta(seconds=ws.job_stale_after_s):
                log.info("job %s is running on %s; ignoring a duplicate delivery", job_id, job.worker)
                return None
        if job.cancel_requested:
            job.status, job.finished_at, job.message = JobStatus.cancelled, now, "cancelled before it started"
            return None
        if job.attempts >= job.max_attempts:
            job.status, job.finished_at = JobStatus.failed, now
            job.error = f"gave up after {job.attempts} attempts (last worker: {job.worker})"
            return None
        job.attempts += 1
        job.status = JobStatus.running
        job.started_at = job.started_at or now
        job.heartbeat_at = now
        job.worker = worker_name()
        if task_id:
            job.celery_task_id = task_id
        job.message = "started" if job.attempts == 1 else f"restarted (attempt {job.attempts})"
        return Claim(job_id=job.id, attempt=job.attempts, kind=kind, config=dict(job.config))


def fail(job_id: int, attempt: int, error: str) -> None:
    """Mark the job failed if ``attempt`` still owns it (task_failure signal)."""
    with write_session() as db:
        res = db.execute(
            update(Job)
            .where(Job.id == job_id, Job.attempts == attempt, Job.status == JobStatus.running)
            .values(status=JobStatus.failed, finished_at=utcnow(), error=error[:4000], message="failed")
        )
        if res.rowcount == 0:  # type: ignore[attr-defined]
            log.info("job %s: not marking failed, attempt %s no longer owns it", job_id, attempt)


def dispose_engine() -> None:
    """After a fork: drop the parent's pooled connections without closing them under it."""
    try:
        get_engine().dispose(close=False)
    except Exception:  # noqa: BLE001
        log.debug("no engine to dispose", exc_info=True)
