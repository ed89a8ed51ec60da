"""Celery tasks: thin shells around the core. They take ids, re-read rows, and
report progress into the database, not the result backend.

``train`` and ``evaluate`` are idempotent by job id (see worker.jobs), so they are
``acks_late`` with ``reject_on_worker_lost``: a message whose worker process died is
redelivered, and a duplicate does nothing. The job row's status is kept by the signal
handlers in worker.signals (claim on prerun, failed on failure) and by the task bodies
(succeeded / cancelled, in the same transaction as their results)."""

from __future__ import annotations

import os
import socket
import time
from typing import Any

from backend.models import JobStatus
from backend.queue import EVALUATE, PING, TRAIN
from worker import signals
from worker.celery_app import app
from worker.jobs import JobCancelled, LeaseLost


@app.task(name=PING.name)
def ping(payload: str = "ping") -> dict[str, object]:
    """Round-trips through a worker; used by health checks and tests."""
    return {"pong": payload, "host": socket.gethostname(), "pid": os.getpid(), "at": time.time()}


def _run(task_id: str | None, job_id: int, body: Any) -> dict[str, Any]:
    claim = signals.CLAIMS.get(task_id or "")
    if claim is None:
        return {"job_id": job_id, "skipped": True}
    try:
        result: dict[str, Any] = body(claim)
        return result
    except JobCancelled:
        claim.finish(JobStatus.cancelled, message="cancelled")
        return {"job_id": job_id, "cancelled": True}
    except LeaseLost:
        return {"job_id": job_id, "lost": True}


@app.task(name=TRAIN.name, bind=True, acks_late=True, reject_on_worker_lost=True)
def train(self: Any, job_id: int) -> dict[str, Any]:
    """Train the job's config on its snapshot; resume from its checkpoint if it has one."""
    from worker.training import run_train

    return _run(self.request.id, job_id, lambda claim: run_train(claim, app))


@app.task(name=EVALUATE.name, bind=True, acks_late=True, reject_on_worker_lost=True)
def evaluate(self: Any, job_id: int) -> dict[str, Any]:
    """Evaluate the job's model on its simulator and track, or on a snapshot's recorded drives
    (offline, replay)."""
    from worker.evaluation import run_evaluate
    from worker.recorded_evaluation import RECORDED_KINDS, run_recorded
    from worker.rounds import notify_for_evaluation

    def body(claim: Any) -> dict[str, Any]:
        recorded = claim.config.get("simulator") in RECORDED_KINDS
        return run_recorded(claim) if recorded else run_evaluate(claim)

    result = _run(self.request.id, job_id, body)
    notify_for_evaluation(app, job_id)  # a round waiting on this evaluation moves on now
    return result
