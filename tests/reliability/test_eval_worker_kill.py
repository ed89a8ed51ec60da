"""An eval worker is killed (SIGKILL) mid-evaluation: the service's sweep re-queues the job,
a second worker runs it, and the evaluation completes with every trial counted exactly once."""

from __future__ import annotations

import os
import signal
import time

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

from backend.core.config import Settings
from backend.db import read_session, write_session
from backend.main import create_app
from backend.migrate import upgrade
from backend.models import EvalTrial, Role
from backend.services import users
from tests.conftest import wait_until
from tests.worker.conftest import make_snapshot, start_worker  # noqa: F401 (fixture)

pytestmark = pytest.mark.slow

FAST = {
    "BACKSEAT_JOB_HEARTBEAT_S": "0.3",
    "BACKSEAT_JOB_STALE_AFTER_S": "3",
    "BACKSEAT_JOB_SWEEP_INTERVAL_S": "1",
    "BACKSEAT_WORKER_THREADS": "1",
}
TRIALS = 60


def test_killed_eval_worker_evaluation_completes_without_double_counting(tmp_path, start_worker):  # noqa: F811
    settings = Settings(
        env="test",
        data_dir=tmp_path / "var",
        database_url=f"sqlite:///{tmp_path / 'db.sqlite'}",
        storage_url=str(tmp_path / "storage"),
    )
    upgrade(settings.database_url)
    app = create_app(settings)
    snapshot_id = make_snapshot(app.state.engine, settings.storage_url)
    with write_session(app.state.engine) as db:
        users.create_user(db, username="admin", password="correct horse", role=Role.admin)
    with TestClient(app, base_url="https://testserver") as api:
        api.post("/api/auth/login", json={"username": "admin", "password": "correct horse"})
        api.headers["X-CSRF-Token"] = api.cookies["backseat_csrf"]
        trainer = start_worker(settings, env=FAST, queues="train,celery", name="trainer")
        job = api.post("/api/jobs", json={"preset": "smoke", "config": {"snapshot_id": snapshot_id}}).json()
        done = wait_until(
            lambda: (j := api.get(f"/api/jobs/{job['id']}").json())["status"] == "succeeded" and j,
            timeout=180,
        )
        model_id = done["model_id"]  # type: ignore[index]
        os.killpg(trainer.pid, signal.SIGKILL)

        first = start_worker(settings, env=FAST, queues="eval", name="eval1")
        r = api.post(
            f"/api/models/{model_id}/evaluations",
            json={"track": "easy", "trials": TRIALS, "max_seconds": 30, "video": False},
        )
        assert r.status_code == 201, r.text
        evaluation = r.json()
        eval_job = evaluation["job_id"]
        wait_until(lambda: api.get(f"/api/jobs/{eval_job}").json()["status"] == "running", timeout=120)
        time.sleep(1.5)  # mid-way through the trials
        assert api.get(f"/api/jobs/{eval_job}").json()["status"] == "running", "finished before the kill"
        os.killpg(first.pid, signal.SIGKILL)

        start_worker(settings, env=FAST, queues="eval", name="eval2")
        final = wait_until(
            lambda: (j := api.get(f"/api/jobs/{eval_job}").json())["status"] in ("succeeded", "failed") and j,
            timeout=300,
        )
        assert final["status"] == "succeeded", final  # type: ignore[index]
        assert final["attempts"] == 2  # type: ignore[index]
        body = api.get(f"/api/evaluations/{evaluation['id']}").json()
    with read_session(app.state.engine) as db:
        trials = list(db.scalars(select(EvalTrial.trial).where(EvalTrial.evaluation_id == evaluation["id"])))
    assert sorted(trials) == list(range(TRIALS)), "a trial is missing or counted twice"
    assert len(body["trial_rows"]) == TRIALS
    app.state.engine.dispose()
