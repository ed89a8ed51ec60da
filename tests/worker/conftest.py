"""A real Celery worker process on the filesystem broker or on Redis."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from backend.core.config import Settings

ROOT = Path(__file__).resolve().parents[2]


def worker_env(settings: Settings) -> dict[str, str]:
    return {**os.environ, **settings.process_env()}


@pytest.fixture
def start_worker(tmp_path: Path) -> Iterator[Callable[..., subprocess.Popen[bytes]]]:
    procs: list[subprocess.Popen[bytes]] = []

    def start(
        settings: Settings,
        queues: str = "train,eval,celery",
        name: str = "w1",
        env: dict[str, str] | None = None,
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
            env={**worker_env(settings), **(env or {})},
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


def make_snapshot(engine, storage_url: str, *, n_frames: int = 200, files: bool = True, seed: int = 0) -> int:  # type: ignore[no-untyped-def]
    """A ready dataset snapshot row; with ``files``, a recorded simulator drive under
    ``drives/<n>/`` and the snapshot under ``snapshots/<id>/`` in storage, as the backend
    writes them (random feedback: these tests check the plumbing, not learning)."""
    import tempfile
    import uuid

    import numpy as np

    from backend.db import write_session
    from backend.models import DatasetSnapshot, Project

    with write_session(engine) as db:
        project = Project(name=f"p-{uuid.uuid4().hex[:8]}")
        db.add(project)
        db.flush()
        snap = DatasetSnapshot(
            project_id=project.id, name=f"s-{uuid.uuid4().hex[:8]}", status="ready", n_frames=n_frames
        )
        db.add(snap)
        db.flush()
        snap.storage_prefix = f"snapshots/{snap.id}/"
        snapshot_id = snap.id
    if not files:
        return snapshot_id
    from backseat.sim.demonstrators import make_driver
    from backseat.sim.record import record
    from backseat.snapshot import SnapshotDrive, write_snapshot

    root = Path(storage_url)
    drive = record(make_driver("swerve", "left"), seconds=n_frames / 20.0, seed=seed)
    n = len(drive)
    drive_key = f"drives/{snapshot_id}"
    drive.save(root / drive_key)
    rng = np.random.default_rng(seed)
    with tempfile.TemporaryDirectory() as tmp:
        write_snapshot(
            tmp,
            [
                SnapshotDrive(
                    path=drive_key,
                    frames=np.arange(n),
                    theta=drive.theta,
                    correction_deg=rng.uniform(-10, 10, n),
                    f=rng.uniform(-1, 1, n),
                    theta_max_deg=drive.theta_max_deg,
                    n_frames=n,
                    name="swerve-left",
                )
            ],
            feedback_params={"eps_deg": 5.0},
            normalizer_deg=22.0,
            fps=None,
            split={"val_frac": 0.15, "how": "random", "seed": 0},
            snapshot_id=snapshot_id,
        )
        import shutil

        shutil.copytree(tmp, root / f"snapshots/{snapshot_id}", dirs_exist_ok=True)
    return snapshot_id
