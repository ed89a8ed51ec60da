"""Jobs, grids and the orphan sweep through the API and the service, on SQLite and
PostgreSQL, without a worker (tests/worker runs them through real workers)."""

from __future__ import annotations

from datetime import timedelta
from typing import Any

import pytest

from backend.db import write_session
from backend.models import EvalTrial, Evaluation, Grid, Job, JobKind, JobStatus, Role, TrainedModel, utcnow
from tests.worker.conftest import make_snapshot
from worker.sweep import sweep


class RecordingSender:
    """Stands in for the Celery app where the test only checks what would be sent."""

    def __init__(self) -> None:
        self.sent: list[tuple[str, dict[str, Any]]] = []

    def send_task(self, name: str, *args: Any, **kwargs: Any) -> None:
        self.sent.append((name, kwargs))


@pytest.fixture
def snapshot_id(app, settings) -> int:  # type: ignore[no-untyped-def]
    return make_snapshot(app.state.engine, settings.storage_url, files=False)


def _fields(r: Any) -> list[str]:
    assert r.status_code == 422, r.text
    body = r.json()["error"]
    assert body["code"] == "validation_error"
    return [d["field"] for d in body["details"]]


@pytest.mark.parametrize(
    ("config", "field"),
    [
        ({"lr": 0}, "body.config.lr"),
        ({"loss": "mse"}, "body.config.loss"),
        ({"alpha": 2}, "body.config.alpha"),
        ({"epochs": 0}, "body.config.epochs"),
        ({"device": "tpu"}, "body.config.device"),
        ({"optimizer": "sgd"}, "body.config.optimizer"),
    ],
)
def test_bad_config_is_a_422_naming_the_field(login, snapshot_id, config, field):
    client = login("ann")
    r = client.post("/api/jobs", json={"config": {"snapshot_id": snapshot_id, **config}})
    assert _fields(r) == [field]


def test_unknown_snapshot_and_bad_track_are_named(login, snapshot_id):
    client = login("ann")
    r = client.post("/api/jobs", json={"config": {"snapshot_id": snapshot_id + 99}})
    assert _fields(r) == ["body.config.snapshot_id"]
    assert f"snapshot {snapshot_id + 99} does not exist" in r.json()["error"]["message"]
    r = client.post(
        "/api/jobs", json={"config": {"snapshot_id": snapshot_id}, "evaluate": [{"track": "monza"}]}
    )
    assert _fields(r) == ["body.evaluate.0.track"]
    assert "'monza' is not one of" in r.json()["error"]["details"][0]["message"]


def test_create_read_list_cancel(login, snapshot_id):
    client = login("ann")
    r = client.post(
        "/api/jobs",
        json={"preset": "smoke", "config": {"snapshot_id": snapshot_id, "epochs": 2}, "evaluate": [{}]},
    )
    assert r.status_code == 201, r.text
    job = r.json()
    # the preset fills what the request left out, never what it set
    assert job["config"]["epochs"] == 2 and job["config"]["max_frames"] == 200
    assert job["config"]["evaluate"][0]["trials"] == 1 and job["config"]["evaluate"][0]["max_seconds"] == 20
    assert job["status"] == "queued" and job["kind"] == "train" and job["queue"] == "train"
    assert job["name"] == "scalar α=1 lr=1e-05 seed=0"

    listed = client.get("/api/jobs", params={"status": "queued"}).json()
    assert listed["total"] == 1 and listed["items"][0]["id"] == job["id"]
    assert client.get(f"/api/jobs/{job['id']}/metrics").json() == {"items": []}

    r = client.post(f"/api/jobs/{job['id']}/cancel")
    assert r.status_code == 200 and r.json()["status"] == "cancelled"
    r = client.post(f"/api/jobs/{job['id']}/cancel")
    assert r.status_code == 409 and "already cancelled" in r.json()["error"]["message"]
    assert client.get("/api/jobs/999").status_code == 404


def test_viewers_read_but_do_not_queue(login, snapshot_id):
    viewer = login("vic", Role.viewer)
    r = viewer.post("/api/jobs", json={"config": {"snapshot_id": snapshot_id}})
    assert r.status_code == 403
    assert viewer.get("/api/jobs").status_code == 200


def test_grid_queues_every_combination_and_groups_results(login, snapshot_id, db):
    client = login("ann")
    body = {
        "name": "paper",
        "base": {"snapshot_id": snapshot_id},
        "axes": {"loss": ["scalar"], "alpha": [0, 1], "lr": [1e-6, 1e-5], "seed": [0, 1, 2]},
        "evaluate": [{"track": "paper-like", "trials": 8}],
    }
    r = client.post("/api/grids", json=body)
    assert r.status_code == 201, r.text
    grid = r.json()
    assert len(grid["jobs"]) == 12 and len(grid["groups"]) == 4
    cells = {(g["params"]["alpha"], g["params"]["lr"]) for g in grid["groups"]}
    assert cells == {(0.0, 1e-6), (0.0, 1e-5), (1.0, 1e-6), (1.0, 1e-5)}
    assert all(len(g["jobs"]) == 3 and g["status"] == {"queued": 3} for g in grid["groups"])

    # Pretend the workers finished one cell: three models (seeds), each evaluated.
    cell = next(g for g in grid["groups"] if g["params"] == {"alpha": 1.0, "lr": 1e-5})
    for k, job_id in enumerate(cell["jobs"]):
        job = db.get(Job, job_id)
        job.status = JobStatus.succeeded
        model = TrainedModel(job_id=job_id, grid_id=grid["id"], artifact_key=f"jobs/{job_id}/model")
        db.add(model)
        db.flush()
        trials = [100.0 + 10 * k, 120.0 + 10 * k]
        ev = Evaluation(
            model_id=model.id,
            simulator="lanefollow",
            track="paper-like",
            trials=2,
            summary={
                "time_lasted_s": {"mean": sum(trials) / 2, "std": 10.0, "min": trials[0], "max": trials[1]}
            },
        )
        ev.trial_rows = [
            EvalTrial(
                trial=i,
                seed=2**32 - 1 - i,  # trial seeds are uint32
                time_lasted_s=t,
                distance_m=0,
                mean_abs_lateral_m=0,
                interventions_per_km=0,
                reason="off_road",
            )
            for i, t in enumerate(trials)
        ]
        db.add(ev)
    db.commit()
    grid = client.get(f"/api/grids/{grid['id']}").json()
    cell = next(g for g in grid["groups"] if g["params"] == {"alpha": 1.0, "lr": 1e-5})
    res = cell["results"]["lanefollow/paper-like"]
    assert res["time_lasted_s_over_models"]["mean"] == pytest.approx(120.0)
    assert (
        res["time_lasted_s_over_models"]["min"] == 110.0 and res["time_lasted_s_over_models"]["max"] == 130.0
    )
    assert res["time_lasted_s_over_trials"]["n"] == 6
    assert cell["status"] == {"succeeded": 3}

    r = client.post(f"/api/grids/{grid['id']}/cancel")
    assert sorted({j["status"] for j in r.json()["jobs"]}) == ["cancelled", "succeeded"]


def test_grid_larger_than_max_jobs_is_refused(login, snapshot_id, db):
    client = login("ann")
    body = {
        "base": {"snapshot_id": snapshot_id},
        "axes": {"seed": list(range(10)), "lr": [1e-5, 1e-4]},
        "evaluate": [{}],
        "max_jobs": 5,
    }
    assert _fields(client.post("/api/grids", json=body)) == ["body.axes"]
    body = {"base": {"snapshot_id": snapshot_id}, "axes": {"alpha": [0.5, 2]}, "evaluate": [{}]}
    assert _fields(client.post("/api/grids", json=body)) == ["body.axes.alpha"]
    assert db.query(Grid).count() == 0


def _running(db, *, attempts: int, age_s: float, max_attempts: int = 3) -> int:  # type: ignore[no-untyped-def]
    job = Job(
        kind=JobKind.train,
        status=JobStatus.running,
        attempts=attempts,
        max_attempts=max_attempts,
        worker="gone:123",
        heartbeat_at=utcnow() - timedelta(seconds=age_s),
        celery_task_id="old",
    )
    db.add(job)
    db.commit()
    return job.id


def test_sweep_requeues_orphans_with_bounded_retries(app, db):
    orphan = _running(db, attempts=1, age_s=120)
    exhausted = _running(db, attempts=3, age_s=120)
    alive = _running(db, attempts=1, age_s=1)
    sender = RecordingSender()
    actions = sweep(sender, stale_after_s=60, engine=app.state.engine)
    assert {(a.job_id, a.action) for a in actions} == {(orphan, "requeued"), (exhausted, "failed")}
    db.expire_all()
    o, e, a = db.get(Job, orphan), db.get(Job, exhausted), db.get(Job, alive)
    assert o.status == JobStatus.queued and "gone:123 stopped responding" in o.message
    assert sender.sent == [
        ("backseat.train", {"kwargs": {"job_id": orphan}, "queue": "train", "task_id": o.celery_task_id})
    ]
    assert o.celery_task_id != "old"
    assert e.status == JobStatus.failed and "gave up after 3 of 3 attempts" in e.error
    assert a.status == JobStatus.running
    db.rollback()  # end this session's (write-locking) transaction before sweeping again
    # a second sweep finds nothing more to do
    assert sweep(sender, stale_after_s=60, engine=app.state.engine) == []


def test_cancel_of_a_running_job_sets_the_flag(login, snapshot_id, db):
    client = login("ann")
    with write_session(client.app.state.engine) as s:  # type: ignore[attr-defined]
        job = Job(kind=JobKind.train, status=JobStatus.running, attempts=1, heartbeat_at=utcnow())
        s.add(job)
    r = client.post(f"/api/jobs/{job.id}/cancel")
    assert r.status_code == 200
    assert r.json()["status"] == "running" and r.json()["cancel_requested"] is True


def test_sweep_resends_a_queued_job_whose_message_the_broker_lost(app, db):
    from datetime import timedelta

    lost = Job(
        kind=JobKind.train,
        status=JobStatus.queued,
        celery_task_id="t-lost",
        created_at=utcnow() - timedelta(minutes=10),
    )
    fresh = Job(kind=JobKind.train, status=JobStatus.queued, celery_task_id="t-fresh")
    db.add_all([lost, fresh])
    db.commit()
    sender = RecordingSender()
    actions = sweep(sender, stale_after_s=60, engine=app.state.engine)
    assert [(a.job_id, a.action) for a in actions] == [(lost.id, "resent")]
    # The same task id: if the first message still arrives, the task's claim ignores the second.
    assert sender.sent == [
        ("backseat.train", {"kwargs": {"job_id": lost.id}, "queue": "train", "task_id": "t-lost"})
    ]
    db.expire_all()
    assert db.get(Job, lost.id).status == JobStatus.queued
    db.rollback()
    assert sweep(sender, stale_after_s=60, engine=app.state.engine) == []  # not again until it is stale again
