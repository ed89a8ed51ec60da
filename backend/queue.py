"""The job queue, as both sides see it: the Celery app factory, the tasks by name and queue,
and the typed message each takes. The API and the services send through :func:`send`; the
worker (``worker.celery_app``) builds its app here with its task modules and registers each
task under its :class:`Task`'s name. The worker imports this module; nothing here imports
the worker.

JSON only, two queues (``train`` and ``eval``) and Celery's default one, broker from
settings: the filesystem broker under var/ by default, Redis in production.

Measured on the development machine: the filesystem broker answers in ~110 ms at a 0.1 s
polling interval and supports revoke and ping; Redis redelivers an unacked task
only after ``visibility_timeout``, which must exceed the longest job. Neither redelivers
the job of a killed worker soon: worker.sweep does."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, Protocol

from celery import Celery
from kombu import Queue

from backend.broker_fs import TRANSPORT
from backend.core.config import Settings, get_settings


# -- messages: what crosses the queue (ids, never rows: the worker re-reads the row) -------
@dataclass(frozen=True)
class JobMessage:
    """Run the job (training or evaluation) of this row."""

    job_id: int


@dataclass(frozen=True)
class RolloutsMessage:
    """Drive an evaluation's trials again and save them as drives of round ``round``."""

    evaluation_id: int
    trials: int
    max_minutes: float
    round: int


@dataclass(frozen=True)
class RoundMessage:
    """Move this round along (train, evaluate, roll out, label)."""

    round_id: int


@dataclass(frozen=True)
class PingMessage:
    payload: str = "ping"


@dataclass(frozen=True)
class Task:
    """A task's name, the queue it runs on and the message it takes as keyword arguments."""

    name: str
    queue: str
    message: type[Any]

    def parameters(self) -> list[str]:
        return [f.name for f in fields(self.message)]


TRAIN = Task("backseat.train", "train", JobMessage)
EVALUATE = Task("backseat.evaluate", "eval", JobMessage)
ROLLOUTS = Task("backseat.rollouts", "eval", RolloutsMessage)
ROUND = Task("backseat.round", "eval", RoundMessage)
PING = Task("backseat.ping", "celery", PingMessage)
TASKS = (TRAIN, EVALUATE, ROLLOUTS, ROUND, PING)
QUEUES = ("train", "eval", "celery")
DEFAULT_QUEUE = "celery"


class Sender(Protocol):
    def send_task(self, name: str, *args: Any, **kwargs: Any) -> Any: ...


def send(sender: Sender, task: Task, message: Any, *, task_id: str | None = None) -> Any:
    """Send ``message`` to ``task`` on its queue (``task_id``: the row's own Celery id, so a
    duplicate of a job's message is recognised)."""
    if not isinstance(message, task.message):
        raise TypeError(f"{task.name} takes a {task.message.__name__}, not {type(message).__name__}")
    extra = {"task_id": task_id} if task_id is not None else {}
    return sender.send_task(task.name, kwargs=asdict(message), queue=task.queue, **extra)


# -- the Celery app ------------------------------------------------------------------------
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


def make_celery(settings: Settings | None = None, *, include: Sequence[str] = ()) -> Celery:
    """The app that sends (the API: no ``include``) or runs (the worker: its task modules)."""
    settings = settings or get_settings()
    if settings.result_backend.startswith("file://"):
        Path(settings.result_backend[len("file://") :]).mkdir(parents=True, exist_ok=True)
    app = Celery(
        "backseat", broker=settings.broker_url, backend=settings.result_backend, include=list(include)
    )
    app.conf.update(
        task_serializer="json",
        result_serializer="json",
        accept_content=["json"],
        broker_transport_options=broker_options(settings),
        # the filesystem broker through backend.broker_fs: kombu's own can hand out half-written messages
        broker_transport=TRANSPORT if settings.broker_url.startswith("filesystem") else None,
        broker_connection_retry_on_startup=True,
        task_queues=[Queue(q) for q in QUEUES],
        task_default_queue=DEFAULT_QUEUE,
        task_routes={t.name: {"queue": t.queue} for t in TASKS if t.queue != DEFAULT_QUEUE},
        worker_prefetch_multiplier=1,
        # one job per child process: torch / simulator memory (and a GPU context) is handed
        # back after every job
        worker_max_tasks_per_child=1,
        result_expires=3600,
        task_track_started=True,
        timezone="UTC",
    )
    return app
