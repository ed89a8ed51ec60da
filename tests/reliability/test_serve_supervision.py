"""``backseat serve`` as ``make run`` starts it (API + train worker + eval worker on SQLite and
the filesystem broker); the training worker is SIGKILLed mid-job, as the out-of-memory
killer would. The API answers throughout, /api/health shows the train queue without a
worker meanwhile, the supervisor restarts the worker, and the job finishes from its
checkpoint. Ctrl-C then stops everything."""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import pytest
from sqlalchemy import create_engine

from tests.conftest import ROOT, free_port, wait_until
from tests.worker.conftest import make_snapshot

pytestmark = pytest.mark.slow

FAST = {
    "BACKSEAT_JOB_HEARTBEAT_S": "0.3",
    "BACKSEAT_JOB_STALE_AFTER_S": "3",
    "BACKSEAT_JOB_SWEEP_INTERVAL_S": "1",
    "BACKSEAT_JOB_METRICS_INTERVAL_S": "0.2",
    "BACKSEAT_WORKER_THREADS": "1",
}


class Console:
    """The serve process's console, read line by line as it comes."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.lines: list[str] = []
        assert proc.stdout is not None
        stream = proc.stdout
        self._thread = threading.Thread(
            target=lambda: self.lines.extend(iter(stream.readline, "")), daemon=True
        )
        self._thread.start()

    def wait_line(self, pattern: str, timeout: float) -> re.Match[str]:
        def find() -> re.Match[str] | None:
            return next((m for line in list(self.lines) if (m := re.search(pattern, line))), None)

        return wait_until(find, timeout=timeout, every=0.1)  # type: ignore[return-value]


def test_a_killed_train_worker_is_restarted_and_its_job_finishes_while_the_api_answers(
    tmp_path: Path,
) -> None:
    data = tmp_path / "var"
    env = {
        **os.environ,
        **FAST,
        "BACKSEAT_ENV": "test",
        "BACKSEAT_DATA_DIR": str(data),
        "BACKSEAT_DATABASE_URL": f"sqlite:///{tmp_path / 'db.sqlite'}",
        "BACKSEAT_BROKER_URL": "filesystem://",
        "BACKSEAT_STORAGE_URL": str(tmp_path / "storage"),
        "BACKSEAT_COOKIE_SECURE": "false",  # plain http on 127.0.0.1
        "PYTHONUNBUFFERED": "1",
    }
    cli = [sys.executable, "-m", "backseat.cli"]
    subprocess.run([*cli, "db", "upgrade"], cwd=ROOT, env=env, check=True, capture_output=True)
    password = secrets.token_urlsafe(12)
    subprocess.run(
        [*cli, "admin", "create-user", "ops", "--role", "admin", "--password", password],
        cwd=ROOT,
        env=env,
        check=True,
        capture_output=True,
    )
    engine = create_engine(env["BACKSEAT_DATABASE_URL"])
    snapshot_id = make_snapshot(engine, env["BACKSEAT_STORAGE_URL"], n_frames=120)
    engine.dispose()

    port = free_port()
    serve = subprocess.Popen(
        [*cli, "serve", "--port", str(port)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    console = Console(serve)
    health: list[tuple[float, Any]] = []
    polling = threading.Event()
    try:
        console.wait_line(r"Backseat is serving on http://127\.0\.0\.1:\d+", timeout=90)
        # quiet: one line per process and the URL, nothing else (logs are under var/log/)
        assert len(console.lines) == 4, console.lines
        assert {line.split()[0] for line in console.lines[:3]} == {"api", "worker-train", "worker-eval"}
        train_pid = int(console.wait_line(r"worker-train started \(pid (\d+)", timeout=1)[1])
        assert (data / "log" / "worker-train.log").is_file()

        api = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=10)
        wait_until(lambda: api.get("/api/health").json()["status"] == "ok", timeout=120, every=0.5)

        def poll() -> None:
            while not polling.is_set():
                try:
                    r = httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=5)
                    health.append((time.monotonic(), r.json() if r.status_code == 200 else r.status_code))
                except httpx.TransportError as exc:
                    health.append((time.monotonic(), repr(exc)))
                time.sleep(0.25)

        poller = threading.Thread(target=poll, daemon=True)
        poller.start()

        r = api.post("/api/auth/login", json={"username": "ops", "password": password})
        assert r.status_code == 200, r.text
        api.headers["X-CSRF-Token"] = api.cookies["backseat_csrf"]
        r = api.post(
            "/api/jobs", json={"config": {"snapshot_id": snapshot_id, "epochs": 3, "batch_size": 16}}
        )
        assert r.status_code == 201, r.text
        job_id = r.json()["id"]
        running = wait_until(
            lambda: (j := api.get(f"/api/jobs/{job_id}").json())["checkpoint_step"] and j,
            timeout=120,
            every=0.05,
        )
        assert running["status"] == "running", running  # type: ignore[index]

        killed_at = time.monotonic()
        os.kill(train_pid, signal.SIGKILL)
        console.wait_line(r"worker-train killed by SIGKILL after \d+ s; restarting in 1 s", timeout=10)
        console.wait_line(r"worker-train restarted \(pid \d+", timeout=10)

        done = wait_until(
            lambda: (j := api.get(f"/api/jobs/{job_id}").json())["status"] in ("succeeded", "failed") and j,
            timeout=240,
            every=0.5,
        )
        assert done["status"] == "succeeded", done  # type: ignore[index]
        assert done["attempts"] == 2  # type: ignore[index]
        assert done["resumed_from_step"] == running["checkpoint_step"] > 0  # type: ignore[index]
        wait_until(lambda: isinstance(h := health[-1][1], dict) and h["status"] == "ok", timeout=60)
        polling.set()
        poller.join(10)
        failed = [h for _, h in health if not isinstance(h, dict)]
        assert not failed, f"the API did not answer: {failed[:3]}"
        after = [h for t, h in health if t > killed_at]
        assert any(not h["components"]["workers"]["ok"] for h in after), "health never showed the worker down"
        assert all(h["components"]["database"]["ok"] for _, h in health)  # the API itself never failed
        gaps = [b - a for (a, _), (b, _) in zip(health, health[1:], strict=False)]
        assert max(gaps) < 5, f"the API stopped answering for {max(gaps):.1f} s"
        assert serve.poll() is None

        # Ctrl-C: everything stops, exit code 0
        os.kill(serve.pid, signal.SIGINT)
        assert serve.wait(30) == 0
        with pytest.raises(httpx.TransportError):
            httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=2)
    finally:
        polling.set()
        if serve.poll() is None:
            os.killpg(serve.pid, signal.SIGKILL)
        for line in console.lines:
            m = re.search(r"\(pid (\d+)", line)
            if m:
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.killpg(int(m[1]), signal.SIGKILL)
