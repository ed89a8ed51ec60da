"""A real Celery worker process on the filesystem broker or on Redis."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from backend.core.config import Settings

ROOT = Path(__file__).resolve().parents[2]


def worker_env(settings: Settings) -> dict[str, str]:
    env = dict(os.environ)
    env.update(
        {
            "BACKSEAT_ENV": "test",
            "BACKSEAT_DATA_DIR": str(settings.data_dir),
            "BACKSEAT_DATABASE_URL": settings.database_url,
            "BACKSEAT_BROKER_URL": settings.broker_url,
            "BACKSEAT_RESULT_BACKEND": settings.result_backend,
            "BACKSEAT_STORAGE_URL": settings.storage_url,
        }
    )
    return env


@pytest.fixture
def start_worker(tmp_path: Path) -> Iterator[Callable[..., subprocess.Popen[bytes]]]:
    procs: list[subprocess.Popen[bytes]] = []

    def start(
        settings: Settings, queues: str = "train,eval,celery", name: str = "w1"
    ) -> subprocess.Popen[bytes]:
        log = open(tmp_path / f"worker-{name}.log", "wb")  # noqa: SIM115 (outlives this call)
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "celery",
                "-A",
                "worker.celery_app",
                "worker",
                "-Q",
                queues,
                "-n",
                f"{name}@%h",
                "-c",
                "1",
                "--pool",
                "solo",
                "--loglevel",
                "INFO",
            ],
            cwd=ROOT,
            env=worker_env(settings),
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)


def wait_for(predicate: Callable[[], object], timeout: float = 30.0, interval: float = 0.2) -> object:
    deadline = time.time() + timeout
    while time.time() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s")
