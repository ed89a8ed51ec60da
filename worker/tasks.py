"""Celery tasks: thin shells around the core. They take ids, re-read rows, and
report progress into the database, not the result backend."""

from __future__ import annotations

import os
import socket
import time

from worker.celery_app import app


@app.task(name="backseat.ping")
def ping(payload: str = "ping") -> dict[str, object]:
    """Round-trips through a worker; used by health checks and tests."""
    return {"pong": payload, "host": socket.gethostname(), "pid": os.getpid(), "at": time.time()}
