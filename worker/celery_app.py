"""The worker's Celery app: :func:`backend.queue.make_celery` with the task modules, so the
worker serves every task the backend sends (``celery -A worker.celery_app worker``)."""

from __future__ import annotations

from celery import Celery

from backend.core.config import Settings
from backend.queue import make_celery as make_queue_app

TASK_MODULES = ("worker.tasks", "worker.rollouts", "worker.rounds")
"""The modules that register the tasks of :data:`backend.queue.TASKS`."""


def make_celery(settings: Settings | None = None) -> Celery:
    return make_queue_app(settings, include=TASK_MODULES)


app = make_celery()
