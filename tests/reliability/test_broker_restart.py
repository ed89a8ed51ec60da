"""Redis, the production broker, is killed and restarted while one job runs and two wait in
the queue: every job still finishes, and none runs twice to completion (one model each, one
row per epoch). The broker here is a private Redis without persistence — the worst case,
its queue is simply gone — so what saves the queued jobs is the service's own sweep, which
resends a job still queued long after its message was sent."""

from __future__ import annotations

import os
import signal

import pytest
from sqlalchemy import func, select

from backend.core.config import Settings
from backend.db import read_session, write_session
from backend.main import create_app
from backend.migrate import upgrade
from backend.models import Job, JobMetric, Role, TrainedModel
from backend.services import users
from tests.conftest import need, wait_until
from tests.reliability.services import PrivateRedis
from tests.worker.conftest import make_snapshot, start_worker  # noqa: F401 (fixture)

pytestmark = [pytest.mark.redis, pytest.mark.slow]

FAST = {
    "BACKSEAT_JOB_HEARTBEAT_S": "0.3",
    "BACKSEAT_JOB_STALE_AFTER_S": "4",
    "BACKSEAT_JOB_SWEEP_INTERVAL_S": "1",
    "BACKSEAT_JOB_RESEND_QUEUED_AFTER_S": "6",
    "BACKSEAT_JOB_METRICS_INTERVAL_S": "0.2",
    "BACKSEAT_WORKER_THREADS": "1",
}


def test_jobs_survive_a_broker_restart_and_none_runs_twice(tmp_path, start_worker):  # noqa: F811
    import shutil

    need(shutil.which("redis-server") is not None, "redis-server is not installed")
    redis = PrivateRedis(tmp_path / "redis", persist=False)
    redis.start()
    try:
        settings = Settings(
            env="test",
            data_dir=tmp_path / "var",
            database_url=f"sqlite:///{tmp_path / 'db.sqlite'}",
            broker_url=redis.url,
            storage_url=str(tmp_path / "storage"),
        )
        upgrade(settings.database_url)
        app = create_app(settings)
        engine = app.state.engine
        snapshot_id = make_snapshot(engine, settings.storage_url)
        with write_session(engine) as db:
            users.create_user(db, username="admin", password="correct horse", role=Role.admin)
        from fastapi.testclient import TestClient

        with TestClient(app, base_url="https://testserver") as api:
            api.post("/api/auth/login", json={"username": "admin", "password": "correct horse"})
            api.headers["X-CSRF-Token"] = api.cookies["backseat_csrf"]
            worker = start_worker(settings, env=FAST, queues="train")
            config = {
                "snapshot_id": snapshot_id,
                "loss": "scalar",
                "lr": 1e-4,
                "epochs": 3,
                "max_frames": 200,
                "batch_size": 16,
            }
            ids = []
            for seed in range(3):
                r = api.post("/api/jobs", json={"config": {**config, "seed": seed}})
                assert r.status_code == 201, r.text
                ids.append(r.json()["id"])
            # generous: a worker starting on a loaded machine (over 90 s at load ~10 on 2 cores)
            wait_until(lambda: api.get(f"/api/jobs/{ids[0]}").json()["status"] == "running", timeout=240)

            redis.kill()
            redis.start()

            def all_done() -> bool:
                return all(api.get(f"/api/jobs/{i}").json()["status"] in ("succeeded", "failed") for i in ids)

            wait_until(all_done, timeout=240, every=1)
            jobs = [api.get(f"/api/jobs/{i}").json() for i in ids]
        assert [j["status"] for j in jobs] == ["succeeded"] * 3, [(j["status"], j["error"]) for j in jobs]
        with read_session(engine) as db:
            for i in ids:
                assert (
                    db.scalar(select(func.count()).select_from(TrainedModel).where(TrainedModel.job_id == i))
                    == 1
                )
                epochs = list(
                    db.scalars(
                        select(JobMetric.epoch).where(JobMetric.job_id == i, JobMetric.kind == "epoch")
                    )
                )
                assert sorted(epochs) == [0, 1, 2], (
                    f"job {i}: epochs logged {sorted(epochs)}, expected each of 3 once"
                )
                assert db.get(Job, i).attempts <= 2
            # The restart really lost the waiting jobs' messages: the sweep had to resend them.
            assert all(db.get(Job, i).dispatched_at is not None for i in ids[1:])
        os.killpg(worker.pid, signal.SIGKILL)
        engine.dispose()
    finally:
        redis.kill()
