"""The Celery app. JSON only, two queues (``train`` and ``eval``), broker from settings:
the filesystem broker under var/ by default, Redis in production.

Measured on the development machine: the filesystem broker answers in ~110 ms at a 0.1 s
polling interval and supports revoke and ping; Redis redelivers an unacked task
only after ``visibility_timeout``, which must exceed the longest job. Neither redelivers
the job of a killed worker soon: worker.sweep does."""

from __future__ import annotations

from celery import Celery
from kombu import Queue

from backend.core.config import Settings, get_settings
from worker.broker_fs import TRANSPORT


def broker_options(settings: Settings) -> dict[str, object]:
    if settings.broker_url.startswith("filesystem"):
        folder = settings.broker_folder
        for sub in ("queue", "processed", "control"):
            (folder / sub).mkdir(parents=True, exist_ok=True)
        return {
            "data_folder_in": str(folder / "queue"),
            "data_folder_out": str(folder / "queue"),
            "processed_folder": str(folder / "processed"),
            "control_folder": str(folder / "control"),  # fanout (ping, revoke); default is ./control
            "store_processed": False,
            "polling_interval": 0.1,
        }
    if settings.broker_url.startswith(("redis", "rediss")):
        # Redis redelivers an unacked (acks_late) job only when it is older than the
        # visibility timeout, found by a scan every unacked_restore_interval s (throttle 1:
        # every scan is real). The orphan sweep re-queues dead workers' jobs much sooner.
        return {
            "visibility_timeout": settings.broker_visibility_timeout_s,
            "unacked_restore_interval": settings.broker_unacked_restore_interval_s,
            "unacked_restore_throttle": 1,
        }
    return {}


def make_celery(settings: Settings | None = None) -> Celery:
    settings = settings or get_settings()
    if settings.result_backend.startswith("file://"):
        from pathlib import Path

        Path(settings.result_backend[len("file://") :]).mkdir(parents=True, exist_ok=True)
    app = Celery(
        "backseat",
        broker=settings.broker_url,
        backend=settings.result_backend,
        include=["worker.tasks", "worker.rollouts", "worker.rounds"],
    )
    app.conf.update(
        task_serializer="json",
        result_serializer="json",
        accept_content=["json"],
        broker_transport_options=broker_options(settings),
        # the filesystem broker through worker.broker_fs: kombu's own can hand out half-written messages
        broker_transport=TRANSPORT if settings.broker_url.startswith("filesystem") else None,
        broker_connection_retry_on_startup=True,
        task_queues=[Queue("train"), Queue("eval"), Queue("celery")],
        task_default_queue="celery",
        task_routes={
            "backseat.train": {"queue": "train"},
            "backseat.evaluate": {"queue": "eval"},
            "backseat.rollouts": {"queue": "eval"},
            "backseat.round": {"queue": "eval"},
        },
        worker_prefetch_multiplier=1,
        # one job per child process: torch / simulator memory (and a GPU context) is handed
        # back after every job
        worker_max_tasks_per_child=1,
        result_expires=3600,
        task_track_started=True,
        timezone="UTC",
    )
    return app


app = make_celery()
