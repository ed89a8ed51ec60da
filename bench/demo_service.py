"""The embedded service a new user gets from `make run`, for benchmarks that go through it: a
fresh SQLite database, the filesystem broker and local files in a temporary folder, the Demo
project seeded, a real Celery worker on the train and eval queues, and an admin's API client
(the app in-process). ``serve()`` starts uvicorn on the same data for a browser."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.machine import ROOT

PASSWORD = "bench password 1"  # the one `backseat setup` prints is random


@dataclass
class DemoService:
    client: Any
    """fastapi TestClient, logged in as the admin (CSRF header set)."""
    username: str
    project_id: int
    folder: Path
    env: dict[str, str]
    seed_s: float
    procs: list[subprocess.Popen[bytes]] = field(default_factory=list)

    def wait(self, path: str, done: Any, timeout_s: float, every_s: float = 1.0) -> Any:
        """Poll GET ``path`` until ``done(body)`` is truthy; returns the body."""
        deadline = time.perf_counter() + timeout_s
        while time.perf_counter() < deadline:
            body = self.client.get(path).json()
            if done(body):
                return body
            time.sleep(every_s)
        raise SystemExit(f"{path}: not done after {timeout_s:.0f} s")

    def serve(self) -> str:
        """uvicorn on this data (for screenshots); returns its URL."""
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        cmd = [
            sys.executable,
            "-m",
            "uvicorn",
            "backend.main:app",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
        ]
        self.procs.append(self._start(cmd, "api"))
        url = f"http://127.0.0.1:{port}"
        import httpx

        for _ in range(120):
            try:
                if httpx.get(url + "/api/health", timeout=2).status_code < 500:
                    return url
            except httpx.HTTPError:
                pass
            time.sleep(0.5)
        raise SystemExit("the API did not come up")

    def _start(self, cmd: list[str], name: str) -> subprocess.Popen[bytes]:
        log = open(self.folder / f"{name}.log", "wb")  # noqa: SIM115 (outlives this call)
        return subprocess.Popen(
            cmd, cwd=ROOT, env=self.env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
        )


@contextmanager
def demo_service(
    *, threads: int = 2, seconds: float | None = None, tracks_per_kind: int | None = None
) -> Iterator[DemoService]:
    """The Demo as `make run` seeds it (``seconds``/``tracks_per_kind`` shrink it)."""
    import logging

    from fastapi.testclient import TestClient

    logging.getLogger("httpx").setLevel(logging.WARNING)
    from backend.core.config import Settings
    from backend.db import write_session
    from backend.main import create_app
    from backend.migrate import upgrade
    from backend.models import Role, User
    from backend.services import users
    from backend.services.setup import DEMO_PROJECT, ensure_admin, seed_demo
    from backend.storage import Storage

    tmp = Path(tempfile.mkdtemp(prefix="backseat-bench-"))
    s = Settings(
        env="test",
        data_dir=tmp / "var",
        database_url=f"sqlite:///{tmp / 'db.sqlite'}",
        broker_url="",
        storage_url=str(tmp / "storage"),
    )
    upgrade(s.database_url)
    app = create_app(s)
    sizes = {
        k: v for k, v in {"seconds": seconds, "tracks_per_kind": tracks_per_kind}.items() if v is not None
    }
    with write_session(app.state.engine) as db:
        ensure_admin(db)
        user = db.query(User).filter_by(role=Role.admin).one()
        users.set_password(db, user=user, password=PASSWORD)
        username = user.username
        t = time.perf_counter()
        seed_demo(db, storage=Storage.from_settings(s), **sizes)
    seed_s = time.perf_counter() - t
    env = {**os.environ, **s.process_env(), "BACKSEAT_WORKER_THREADS": str(threads)}
    with TestClient(app, base_url="https://testserver") as c:
        c.post("/api/auth/login", json={"username": username, "password": PASSWORD}).raise_for_status()
        c.headers["X-CSRF-Token"] = c.cookies["backseat_csrf"]
        pid = next(p["id"] for p in c.get("/api/projects").json()["items"] if p["name"] == DEMO_PROJECT)
        svc = DemoService(client=c, username=username, project_id=pid, folder=tmp, env=env, seed_s=seed_s)
        worker = [
            sys.executable,
            "-m",
            "celery",
            "-A",
            "worker.celery_app",
            "worker",
            "-Q",
            "train,eval,celery",
        ]
        svc.procs.append(svc._start(worker + ["-c", "1", "--pool", "solo", "--loglevel", "INFO"], "worker"))
        try:
            yield svc
        finally:
            for p in svc.procs:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(10)
