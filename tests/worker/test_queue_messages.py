"""What crosses the queue is declared once (backend.queue): every task the backend sends is
registered by the worker under that name, and takes exactly its message's fields."""

from __future__ import annotations

import inspect

import pytest

from backend import queue


def test_every_task_is_registered_and_takes_its_message() -> None:
    from worker.celery_app import app

    app.loader.import_default_modules()  # the worker's task modules, as a worker process loads them
    for task in queue.TASKS:
        assert task.name in app.tasks, f"no worker task {task.name}"
        registered = app.tasks[task.name]
        params = [p for p in inspect.signature(registered.run).parameters if p != "self"]
        assert params == task.parameters(), task.name
        route = app.amqp.router.route({}, task.name)["queue"].name
        assert route == task.queue, task.name


def test_a_message_goes_to_its_task_and_queue_only() -> None:
    sent = []

    class Sender:
        def send_task(self, name: str, **kw: object) -> None:
            sent.append((name, kw))

    queue.send(Sender(), queue.TRAIN, queue.JobMessage(job_id=7), task_id="t-7")
    assert sent == [("backseat.train", {"kwargs": {"job_id": 7}, "queue": "train", "task_id": "t-7"})]
    with pytest.raises(TypeError):
        queue.send(Sender(), queue.ROUND, queue.JobMessage(job_id=7))
