"""Celery signals: mirror job status into the database and set up worker processes.

- ``task_prerun``: claim the job row (running, attempt + 1, worker host, heartbeat) and
  start its heartbeat thread; a message for a finished or live job claims nothing.
- ``task_failure``: the job failed, with the exception as its error.
- ``task_postrun``: stop the heartbeat.
- ``worker_init`` / ``worker_process_init``: explicit torch and OpenCV thread counts (and,
  after a fork, a fresh database pool).
- ``worker_ready``: the orphan sweep, now and every ``job_sweep_interval_s``."""

from __future__ import annotations

import logging
from typing import Any

from celery import signals

from backend.queue import EVALUATE, TRAIN
from worker.jobs import Claim, JobCancelled, LeaseLost, claim, dispose_engine, fail

log = logging.getLogger(__name__)

JOB_TASKS = {TRAIN.name: "train", EVALUATE.name: "evaluate"}
CLAIMS: dict[str, Claim] = {}
"""Claims of the tasks running in this process, by Celery task id."""
_sweeper: Any = None


def set_threads() -> None:
    from worker.threads import set_threads as choose_and_set

    choose_and_set(force=True)


@signals.worker_init.connect
def _on_worker_init(**_: Any) -> None:
    set_threads()  # the solo pool runs tasks in this process


@signals.worker_process_init.connect
def _on_process_init(**_: Any) -> None:
    dispose_engine()
    set_threads()


@signals.worker_ready.connect
def _on_ready(sender: Any = None, **_: Any) -> None:
    global _sweeper
    from worker.celery_app import app
    from worker.sweep import SweepThread

    _sweeper = SweepThread(app)
    _sweeper.start()


@signals.worker_shutdown.connect
def _on_shutdown(**_: Any) -> None:
    if _sweeper is not None:
        _sweeper.stopped.set()


@signals.task_prerun.connect
def _on_prerun(
    sender: Any = None, task_id: str | None = None, kwargs: dict[str, Any] | None = None, **_: Any
) -> None:
    kind = JOB_TASKS.get(getattr(sender, "name", ""))
    if kind is None or task_id is None:
        return
    job_id = int((kwargs or {}).get("job_id", 0))
    c = claim(job_id, task_id, kind=kind)
    if c is not None:
        CLAIMS[task_id] = c
        c.start_heartbeat()


@signals.task_failure.connect
def _on_failure(
    sender: Any = None, task_id: str | None = None, exception: BaseException | None = None, **_: Any
) -> None:
    c = CLAIMS.get(task_id or "")
    if c is None or isinstance(exception, JobCancelled | LeaseLost):
        return
    try:
        fail(c.job_id, c.attempt, f"{type(exception).__name__}: {exception}")
    except Exception:  # noqa: BLE001 (the sweep fails it later if this write cannot be made)
        log.exception("job %s: could not record the failure", c.job_id)


@signals.task_postrun.connect
def _on_postrun(task_id: str | None = None, **_: Any) -> None:
    c = CLAIMS.pop(task_id or "", None)
    if c is not None:
        c.stop_heartbeat()
