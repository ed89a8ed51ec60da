"""Jobs, grids and the orphan sweep through the API and the service, on SQLite and
PostgreSQL, without a worker (tests/worker runs them through real workers)."""

from __future__ import annotations

from datetime import timedelta
from typing import Any

import pytest

from backend.db import write_session
from backend.models import (
    DatasetSnapshot,
    EvalTrial,
    Evaluation,
    Grid,
    Job,
    JobKind,
    JobStatus,
    ProjectMember,
    Role,
    TrainedModel,
    User,
    utcnow,
)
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


@pytest.fixture
def project_id(db, snapshot_id) -> int:  # type: ignore[no-untyped-def]
    return db.get(DatasetSnapshot, snapshot_id).project_id


@pytest.fixture
def member(login, db, project_id):  # type: ignore[no-untyped-def]
    """A client logged in as a member of the snapshot's project, with this role there."""

    def make(username: str = "ann", role: Role = Role.annotator, account_role: Role | None = None):  # type: ignore[no-untyped-def]
        client = login(username, account_role or role)
        uid = db.query(User).filter_by(username=username).one().id
        db.add(ProjectMember(project_id=project_id, user_id=uid, role=role))
        db.commit()
        return client

    return make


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
def test_bad_config_is_a_422_naming_the_field(member, snapshot_id, config, field):
    client = member("ann")
    r = client.post("/api/jobs", json={"config": {"snapshot_id": snapshot_id, **config}})
    assert _fields(r) == [field]


def test_unknown_snapshot_and_bad_track_are_named(member, snapshot_id):
    client = member("ann")
    r = client.post("/api/jobs", json={"config": {"snapshot_id": snapshot_id + 99}})
    assert r.status_code == 404, r.text
    assert [d["field"] for d in r.json()["error"]["details"]] == ["body.config.snapshot_id"]
    assert f"snapshot {snapshot_id + 99} not found" in r.json()["error"]["message"]
    r = client.post(
        "/api/jobs", json={"config": {"snapshot_id": snapshot_id}, "evaluate": [{"track": "monza"}]}
    )
    assert _fields(r) == ["body.evaluate.0.track"]
    assert "should be 'easy', 'paper-like'" in r.json()["error"]["details"][0]["message"]  # track is an enum


def test_create_read_list_cancel(member, snapshot_id, project_id):
    client = member("ann")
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
    # the default loss is the corrected target; the learning rate is PilotNet's, stored as such
    assert job["name"] == "corrected α=1 lr=0.001 seed=0" and job["config"]["lr"] == 1e-3
    assert job["project_id"] == project_id

    listed = client.get("/api/jobs", params={"status": "queued"}).json()
    assert listed["total"] == 1 and listed["items"][0]["id"] == job["id"]
    assert client.get(f"/api/jobs/{job['id']}/metrics").json() == {"items": []}

    r = client.post(f"/api/jobs/{job['id']}/cancel")
    assert r.status_code == 200 and r.json()["status"] == "cancelled"
    r = client.post(f"/api/jobs/{job['id']}/cancel")
    assert r.status_code == 409 and "already cancelled" in r.json()["error"]["message"]
    assert client.get("/api/jobs/999").status_code == 404


def test_new_jobs_get_the_configured_number_of_attempts(app, member, snapshot_id):
    """BACKSEAT_JOB_MAX_ATTEMPTS sets how often a new job may be started before it fails."""
    client = member("ann")
    assert client.post("/api/jobs", json={"config": {"snapshot_id": snapshot_id}}).json()["max_attempts"] == 3
    app.state.settings = app.state.settings.model_copy(update={"job_max_attempts": 5})
    job = client.post("/api/jobs", json={"config": {"snapshot_id": snapshot_id}}).json()
    assert job["max_attempts"] == 5
    grid = {"base": {"snapshot_id": snapshot_id}, "axes": {"seed": [0, 1]}, "evaluate": [{}]}
    r = client.post("/api/grids", json=grid)
    assert r.status_code == 201, r.text
    assert [j["max_attempts"] for j in r.json()["jobs"]] == [5, 5]


def test_viewers_read_but_do_not_queue(member, snapshot_id):
    viewer = member("vic", Role.viewer)
    r = viewer.post("/api/jobs", json={"config": {"snapshot_id": snapshot_id}})
    assert r.status_code == 403
    assert viewer.get("/api/jobs").status_code == 200
    # an annotator account with the viewer role in the project: the project role counts
    capped = member("cap", Role.viewer, account_role=Role.annotator)
    assert capped.post("/api/jobs", json={"config": {"snapshot_id": snapshot_id}}).status_code == 403


def test_jobs_models_and_grids_stay_in_their_project(member, login, snapshot_id, project_id, db):
    """Another project's member (or a user of no project) neither sees nor touches them,
    and cannot queue work on the snapshot: 404s that name what was asked for."""
    ann = member("ann")
    job = ann.post("/api/jobs", json={"config": {"snapshot_id": snapshot_id}}).json()
    grid = ann.post(
        "/api/grids", json={"base": {"snapshot_id": snapshot_id}, "axes": {"seed": [0, 1]}, "evaluate": [{}]}
    ).json()
    assert grid["project_id"] == project_id and {j["project_id"] for j in grid["jobs"]} == {project_id}
    model = TrainedModel(project_id=project_id, job_id=job["id"], artifact_key="jobs/x/model")
    db.add(model)
    db.flush()
    ev = Evaluation(project_id=project_id, model_id=model.id, simulator="lanefollow", track="oval", trials=1)
    db.add(ev)
    db.commit()
    outsider = login("out")  # an annotator account, member of no project
    assert outsider.get("/api/jobs").json() == {"items": [], "total": 0}
    assert outsider.get("/api/grids").json() == {"items": []}
    assert outsider.get("/api/models").json() == {"items": []}
    assert outsider.get("/api/leaderboard").json()["rows"] == []
    for path in (
        f"/api/jobs/{job['id']}",
        f"/api/jobs/{job['id']}/metrics",
        f"/api/grids/{grid['id']}",
        f"/api/models/{model.id}",
        f"/api/models/{model.id}/artifact",
        f"/api/models/{model.id}/evaluations",
        f"/api/evaluations/{ev.id}",
        f"/api/evaluations/{ev.id}/trials/0/video",
        f"/api/jobs?project_id={project_id}",
    ):
        assert outsider.get(path).status_code == 404, path
    assert outsider.post(f"/api/jobs/{job['id']}/cancel").status_code == 404
    assert outsider.post(f"/api/grids/{grid['id']}/cancel").status_code == 404
    assert outsider.post(f"/api/models/{model.id}/evaluations", json={}).status_code == 404
    r = outsider.post("/api/jobs", json={"config": {"snapshot_id": snapshot_id}})
    assert r.status_code == 404 and r.json()["error"]["details"][0]["field"] == "body.config.snapshot_id"
    r = outsider.post(
        "/api/grids", json={"base": {"snapshot_id": snapshot_id}, "axes": {"seed": [0]}, "evaluate": [{}]}
    )
    assert r.status_code == 404 and r.json()["error"]["details"][0]["field"] == "body.base.snapshot_id"
    db.expire_all()
    assert db.get(Job, job["id"]).status == JobStatus.queued
    assert db.query(Job).count() == 3  # nothing queued by the outsider
    # the member sees them all, also filtered to the project
    assert ann.get("/api/jobs", params={"project_id": project_id}).json()["total"] == 3
    assert [m["id"] for m in ann.get("/api/models").json()["items"]] == [model.id]
    assert ann.get(f"/api/evaluations/{ev.id}").json()["project_id"] == project_id


def test_grid_queues_every_combination_and_groups_results(member, snapshot_id, project_id, db):
    client = member("ann")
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
        model = TrainedModel(
            project_id=project_id, job_id=job_id, grid_id=grid["id"], artifact_key=f"jobs/{job_id}/model"
        )
        db.add(model)
        db.flush()
        trials = [100.0 + 10 * k, 120.0 + 10 * k]
        ev = Evaluation(
            project_id=project_id,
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


def test_grid_larger_than_max_jobs_is_refused(member, snapshot_id, db):
    client = member("ann")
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
        project_id=_project(db),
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


def _project(db) -> int:  # type: ignore[no-untyped-def]
    from backend.models import Project

    project = db.query(Project).filter_by(name="jobs").one_or_none()
    if project is None:
        project = Project(name="jobs")
        db.add(project)
        db.flush()
    return project.id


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


def test_cancel_of_a_running_job_sets_the_flag(member, project_id, db):
    client = member("ann")
    with write_session(client.app.state.engine) as s:  # type: ignore[attr-defined]
        job = Job(
            project_id=project_id,
            kind=JobKind.train,
            status=JobStatus.running,
            attempts=1,
            heartbeat_at=utcnow(),
        )
        s.add(job)
    r = client.post(f"/api/jobs/{job.id}/cancel")
    assert r.status_code == 200
    assert r.json()["status"] == "running" and r.json()["cancel_requested"] is True


def test_sweep_resends_a_queued_job_whose_message_the_broker_lost(app, db):
    from datetime import timedelta

    pid = _project(db)
    lost = Job(
        project_id=pid,
        kind=JobKind.train,
        status=JobStatus.queued,
        celery_task_id="t-lost",
        created_at=utcnow() - timedelta(minutes=10),
    )
    fresh = Job(project_id=pid, kind=JobKind.train, status=JobStatus.queued, celery_task_id="t-fresh")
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


def test_migration_backfills_project_of_existing_jobs_models_and_evaluations(database_url):
    """0005 gives rows from before it the project of what they point at; rows pointing at
    nothing go to a project without members (admins only), never to someone else's."""
    from sqlalchemy import text

    from backend.db import make_engine
    from backend.migrate import downgrade, upgrade

    downgrade(database_url, "0004")
    engine = make_engine(database_url)
    now = utcnow()
    with engine.begin() as c:
        c.execute(
            text("INSERT INTO projects (id, name, description, created_at) VALUES (7, 'p7', '', :t)"),
            {"t": now},
        )
        c.execute(
            text(
                "INSERT INTO dataset_snapshots (id, project_id, name, params, n_frames, storage_prefix,"
                " status, created_at) VALUES (3, 7, 's', '{}', 0, '', 'ready', :t)"
            ),
            {"t": now},
        )
        c.execute(
            text("INSERT INTO grids (id, name, spec, created_at) VALUES (1, 'g', '{}', :t)"), {"t": now}
        )
        job_cols = (
            "kind, status, name, config, queue, progress, step, total_steps, epoch, message,"
            " cancel_requested, attempts, max_attempts, result, created_at"
        )
        job_vals = "'succeeded', '', '{}', 'train', 0, 0, 0, 0, '', false, 1, 3, '{}', :t"
        c.execute(
            text(
                f"INSERT INTO jobs (id, snapshot_id, grid_id, {job_cols})"
                f" VALUES (1, 3, 1, 'train', {job_vals})"
            ),
            {"t": now},
        )
        c.execute(
            text(f"INSERT INTO jobs (id, parent_id, {job_cols}) VALUES (2, 1, 'evaluate', {job_vals})"),
            {"t": now},
        )
        c.execute(
            text(f"INSERT INTO jobs (id, {job_cols}) VALUES (3, 'train', {job_vals})"), {"t": now}
        )  # orphan
        model_cols = "name, config, metrics, artifact_key, code_version, created_at"
        c.execute(
            text(
                f"INSERT INTO models (id, job_id, grid_id, {model_cols})"
                " VALUES (1, 1, 1, '', '{}', '{}', 'k', '', :t)"
            ),
            {"t": now},
        )
        c.execute(
            text(
                "INSERT INTO evaluations (id, model_id, job_id, simulator, track, trials, seed, summary,"
                " created_at) VALUES (1, 1, 2, 'lanefollow', 'oval', 1, 0, '{}', :t)"
            ),
            {"t": now},
        )
        # rows pointing at the altered tables survive (SQLite recreates those tables)
        c.execute(
            text(
                "INSERT INTO eval_trials (evaluation_id, trial, seed, time_lasted_s, distance_m,"
                " mean_abs_lateral_m, interventions_per_km, reason, result)"
                " VALUES (1, 0, 0, 1, 1, 0, 0, 'x', '{}')"
            )
        )
        c.execute(
            text(
                "INSERT INTO job_metrics (job_id, kind, step, epoch, metrics, created_at)"
                " VALUES (1, 'epoch', 1, 1, '{}', :t)"
            ),
            {"t": now},
        )
    upgrade(database_url, "head")
    with engine.connect() as c:
        kept = [
            c.execute(text(f"SELECT COUNT(*) FROM {t}")).scalar_one() for t in ("eval_trials", "job_metrics")
        ]
        grid_of = c.execute(text("SELECT grid_id FROM jobs WHERE id = 1")).scalar_one()
        got = {
            t: dict(c.execute(text(f"SELECT id, project_id FROM {t}")).all())  # noqa: S608
            for t in ("grids", "jobs", "models", "evaluations")
        }
        unassigned = c.execute(text("SELECT id FROM projects WHERE id <> 7")).scalar_one()
        members = c.execute(text("SELECT COUNT(*) FROM project_members")).scalar_one()
    engine.dispose()
    assert got == {
        "grids": {1: 7},
        "jobs": {1: 7, 2: 7, 3: unassigned},
        "models": {1: 7},
        "evaluations": {1: 7},
    }
    assert members == 0
    assert kept == [1, 1] and grid_of == 1
