"""Training and evaluation jobs through REAL Celery worker processes, on the filesystem
broker and on this machine's Redis: a smoke job end to end (snapshot -> model ->
evaluation rows), cancel, and a worker killed with SIGKILL mid-training whose job the
service's own sweep re-queues and a new worker resumes from its checkpoint."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from backend.core.config import Settings
from backend.db import read_session
from backend.main import create_app
from backend.migrate import upgrade
from backend.models import Job, Role
from backend.services import users
from tests.conftest import wait_until
from tests.worker.conftest import make_snapshot

# Short heartbeat / sweep timings so the sweep finds a dead worker's job in seconds (the
# defaults are 5 s / 60 s / 30 s); one thread each, the machine is shared.
FAST = {
    "BACKSEAT_JOB_HEARTBEAT_S": "0.3",
    "BACKSEAT_JOB_STALE_AFTER_S": "3",
    "BACKSEAT_JOB_SWEEP_INTERVAL_S": "1",
    "BACKSEAT_JOB_METRICS_INTERVAL_S": "0.2",
    "BACKSEAT_WORKER_THREADS": "1",
}
TERMINAL = ("succeeded", "failed", "cancelled")


@pytest.fixture(params=["filesystem", pytest.param("redis", marks=pytest.mark.redis)])
def broker(request: pytest.FixtureRequest) -> str:
    return "" if request.param == "filesystem" else str(request.getfixturevalue("redis_url"))


@pytest.fixture
def settings(tmp_path: Path, broker: str) -> Settings:
    s = Settings(
        env="test",
        data_dir=tmp_path / "var",
        database_url=f"sqlite:///{tmp_path / 'db.sqlite'}",
        broker_url=broker,
        storage_url=str(tmp_path / "storage"),
    )
    upgrade(s.database_url)
    return s


@pytest.fixture
def api(settings: Settings) -> Iterator[TestClient]:
    app = create_app(settings)
    from backend.db import write_session

    with write_session(app.state.engine) as db:
        users.create_user(db, username="admin", password="correct horse", role=Role.admin)
    with TestClient(app, base_url="https://testserver") as client:
        r = client.post("/api/auth/login", json={"username": "admin", "password": "correct horse"})
        assert r.status_code == 200, r.text
        client.headers["X-CSRF-Token"] = client.cookies["backseat_csrf"]
        client.app_state = app.state  # type: ignore[attr-defined]
        yield client
    app.state.engine.dispose()


def job(api: TestClient, job_id: int) -> dict[str, Any]:
    r = api.get(f"/api/jobs/{job_id}")
    assert r.status_code == 200, r.text
    body: dict[str, Any] = r.json()
    return body


def wait_status(
    api: TestClient, job_id: int, statuses: tuple[str, ...] = TERMINAL, timeout: float = 120
) -> dict[str, Any]:
    return wait_until(lambda: (j := job(api, job_id))["status"] in statuses and j, timeout=timeout)  # type: ignore[return-value]


def stop(proc: subprocess.Popen[bytes]) -> None:
    """Done with the worker: kill it now rather than wait seconds for a warm shutdown (the
    fixture's SIGTERM); nothing of the test's is left running or queued."""
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(10)


def test_smoke_job_trains_registers_and_evaluates(api, settings, start_worker):
    snapshot_id = make_snapshot(api.app_state.engine, settings.storage_url)
    worker = start_worker(settings, env=FAST)
    r = api.post(
        "/api/jobs",
        json={
            "preset": "smoke",
            "config": {"snapshot_id": snapshot_id, "loss": "scalar", "alpha": 1.0, "lr": 1e-4},
            "evaluate": [{"track": "easy"}, {"simulator": "carracing"}],
        },
    )
    assert r.status_code == 201, r.text
    created = r.json()
    assert created["status"] == "queued" and created["config"]["epochs"] == 1  # the smoke preset
    done = wait_status(api, created["id"])
    assert done["status"] == "succeeded", done
    assert done["progress"] == 1.0 and done["step"] == done["total_steps"] > 0
    assert done["attempts"] == 1 and done["worker"] and done["started_at"] and done["finished_at"]

    metrics = api.get(f"/api/jobs/{done['id']}/metrics").json()["items"]
    epochs = [m for m in metrics if m["kind"] == "epoch"]
    assert len(epochs) == 1 and "val_loss" in epochs[0]["metrics"]
    assert any(m["kind"] == "step" and "train_loss" in m["metrics"] for m in metrics)

    model = api.get(f"/api/models/{done['model_id']}").json()
    assert model["snapshot_id"] == snapshot_id and model["job_id"] == done["id"]
    assert model["config"]["loss"] == "scalar" and model["config"]["lr"] == 1e-4
    assert model["code_version"].startswith("0.") and len(model["metrics"]["history"]) == 1
    art = api.get(f"/api/models/{model['id']}/artifact")
    assert art.status_code == 200 and art.headers["content-type"] == "application/zip"
    names = zipfile.ZipFile(io.BytesIO(art.content)).namelist()
    assert sorted(names) == [f"model-{model['id']}/config.json", f"model-{model['id']}/model.pt"]

    evals = wait_until(
        lambda: (
            (items := api.get(f"/api/models/{model['id']}/evaluations").json()["items"])
            and len(items) == 2
            and all(e["status"] in TERMINAL for e in items)
            and items
        ),
        timeout=120,
    )
    lane, car = evals
    assert lane["status"] == "succeeded" and lane["track"] == "easy" and lane["trials"] == 1
    assert len(lane["trial_rows"]) == 1 and lane["trial_rows"][0]["time_lasted_s"] > 0
    assert set(lane["summary"]["time_lasted_s"]) == {"mean", "std", "min", "max"}
    stop(worker)
    video = api.get(lane["trial_rows"][0]["video_url"])
    assert (
        video.status_code == 200
        and video.headers["content-type"] == "video/webm"
        and len(video.content) > 1000
    )
    car_job = job(api, car["job_id"])
    from backseat.sim.carracing import box2d_available

    if box2d_available():
        assert car["status"] == "succeeded"
    else:  # this machine has no Box2D: the job says what is missing
        assert car["status"] == "failed" and "Box2D" in car_job["error"]


def test_cancel_stops_a_running_job(api, settings, start_worker):
    snapshot_id = make_snapshot(api.app_state.engine, settings.storage_url, n_frames=120)
    worker = start_worker(settings, env=FAST)
    r = api.post(
        "/api/jobs",
        json={"config": {"snapshot_id": snapshot_id, "epochs": 200, "batch_size": 16, "max_frames": 200}},
    )
    job_id = r.json()["id"]
    wait_until(lambda: job(api, job_id)["step"] >= 2, timeout=90)
    r = api.post(f"/api/jobs/{job_id}/cancel")
    assert r.status_code == 200 and r.json()["cancel_requested"]
    done = wait_status(api, job_id, timeout=30)
    assert done["status"] == "cancelled" and done["step"] < done["total_steps"]
    assert done["model_id"] is None and api.get("/api/models").json()["items"] == []
    assert api.post(f"/api/jobs/{job_id}/cancel").status_code == 409
    stop(worker)


def test_killed_worker_job_resumes_from_checkpoint_via_sweep(api, settings, start_worker):
    snapshot_id = make_snapshot(api.app_state.engine, settings.storage_url, n_frames=120)
    first = start_worker(settings, name="w1", env=FAST)
    r = api.post("/api/jobs", json={"config": {"snapshot_id": snapshot_id, "epochs": 3, "batch_size": 16}})
    job_id = r.json()["id"]
    running = wait_until(lambda: (j := job(api, job_id))["checkpoint_step"] and j, timeout=90, every=0.05)
    assert running["status"] == "running", running
    os.killpg(first.pid, signal.SIGKILL)
    first.wait(10)
    with read_session(api.app_state.engine) as db:
        row = db.get(Job, job_id)
        assert row is not None
        ckpt_step, lost_worker = row.checkpoint_step, row.worker
        assert row.status.value == "running"  # nobody has noticed yet

    second = start_worker(settings, name="w2", env=FAST)
    done = wait_status(api, job_id, timeout=120)
    assert done["status"] == "succeeded", done
    assert done["attempts"] == 2 and done["worker"] != lost_worker
    assert done["resumed_from_step"] == ckpt_step > 0
    model = api.get(f"/api/models/{done['model_id']}").json()
    # the history from before the kill came back with the checkpoint: one row per epoch
    assert [int(h["epoch"]) for h in model["metrics"]["history"]] == list(range(3))
    assert model["metrics"]["steps"] == done["total_steps"]
    stop(second)


@pytest.mark.parametrize("broker", ["filesystem"], indirect=True)
def test_a_job_on_two_processes_trains_and_registers_its_model(api, settings, start_worker):
    """``processes: 2``: the worker trains through torchrun (two gloo ranks) and the job reads
    like any other: its epochs' metrics, a checkpoint per epoch, the registered model."""
    snapshot_id = make_snapshot(api.app_state.engine, settings.storage_url)
    uneven = {"snapshot_id": snapshot_id, "batch_size": 15, "processes": 2}
    r = api.post("/api/jobs", json={"config": uneven})
    assert r.status_code == 422 and "processes=2 must divide batch_size=15" in r.text
    worker = start_worker(settings, env=FAST)
    config = {"snapshot_id": snapshot_id, "epochs": 2, "batch_size": 16, "patience": None, "processes": 2}
    r = api.post("/api/jobs", json={"config": config})
    assert r.status_code == 201, r.text
    assert r.json()["config"]["processes"] == 2
    done = wait_status(api, r.json()["id"], timeout=300)
    assert done["status"] == "succeeded", done
    assert done["step"] == done["total_steps"] > 0 and done["checkpoint_step"] == done["step"]
    assert done["result"]["processes"] == 2  # the world size the ranks reported
    metrics = api.get(f"/api/jobs/{done['id']}/metrics").json()["items"]
    assert [m["epoch"] for m in metrics if m["kind"] == "epoch"] == [0, 1]
    model = api.get(f"/api/models/{done['model_id']}").json()
    assert len(model["metrics"]["history"]) == 2
    assert api.get(f"/api/models/{model['id']}/artifact").status_code == 200
    stop(worker)
