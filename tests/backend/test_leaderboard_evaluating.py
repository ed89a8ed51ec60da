"""A model under evaluation is on the leaderboard from the moment its evaluation is queued,
with the evaluation job's progress and ETA; its evaluation says the same (issue #23 item 12).
No worker: the job rows are set as a worker's reports leave them."""

from __future__ import annotations

import pytest

from backend.models import (
    DatasetSnapshot,
    Evaluation,
    Job,
    JobKind,
    JobStatus,
    ProjectMember,
    Role,
    TrainedModel,
    User,
)
from tests.worker.conftest import make_snapshot


@pytest.fixture
def setup(app, settings, login, db):  # type: ignore[no-untyped-def]
    snapshot_id = make_snapshot(app.state.engine, settings.storage_url, files=False)
    project_id = db.get(DatasetSnapshot, snapshot_id).project_id
    client = login("ann")
    db.add(
        ProjectMember(
            project_id=project_id,
            user_id=db.query(User).filter_by(username="ann").one().id,
            role=Role.annotator,
        )
    )
    db.commit()
    train = client.post(
        "/api/jobs", json={"preset": "backseat", "config": {"snapshot_id": snapshot_id}, "evaluate": [{}]}
    ).json()
    model = TrainedModel(project_id=project_id, job_id=train["id"], name="first", artifact_key="jobs/x/model")
    db.add(model)
    db.flush()
    job = Job(
        project_id=project_id,
        kind=JobKind.evaluate,
        queue="eval",
        status=JobStatus.queued,
        parent_id=train["id"],
        config={"model_id": model.id, "trials": 8},
    )
    db.add(job)
    db.flush()
    ev = Evaluation(
        project_id=project_id,
        model_id=model.id,
        job_id=job.id,
        simulator="lanefollow",
        track="paper-like",
        trials=8,
    )
    db.add(ev)
    db.commit()
    return client, db, model, job, ev, train


def test_leaderboard_lists_a_model_being_evaluated_with_progress_and_eta(setup):
    client, db, model, job, ev, _ = setup
    board = client.get("/api/leaderboard").json()
    assert board["rows"] == []  # nothing ranked yet ...
    (pending,) = board["evaluating"]  # ... but the model is there, queued
    assert pending["model_id"] == model.id and pending["evaluation_id"] == ev.id
    assert pending["status"] == "queued" and pending["trials"] == 8 and pending["eta_s"] is None

    job.status, job.progress, job.step, job.total_steps, job.eta_s = JobStatus.running, 0.42, 3, 8, 95.0
    job.message = "evaluating: 3/8 trials done, 42% driven"
    db.commit()
    (pending,) = client.get("/api/leaderboard").json()["evaluating"]
    assert pending["status"] == "running" and pending["trials_done"] == 3
    assert pending["progress"] == pytest.approx(0.42) and pending["eta_s"] == pytest.approx(95.0)

    # the training job's page reads its model's evaluations: the same progress and ETA
    (item,) = client.get(f"/api/models/{model.id}/evaluations").json()["items"]
    assert item["status"] == "running" and item["trials_done"] == 3
    assert item["progress"] == pytest.approx(0.42) and item["eta_s"] == pytest.approx(95.0)

    job.status, job.progress, job.eta_s = JobStatus.succeeded, 1.0, 0.0
    db.commit()
    assert client.get("/api/leaderboard").json()["evaluating"] == []


def test_other_projects_do_not_see_the_evaluation_under_way(setup, login):
    outsider = login("out")
    assert outsider.get("/api/leaderboard").json()["evaluating"] == []
