"""Starting a round from the API (snapshot of the earlier rounds, the preset's training job and
BC on the same snapshot), who may, what is refused; and the chain's worker steps (rollouts on
training tracks, labeled or assigned) run in-process with a scripted policy in place of a
trained model — the whole chain through a real Celery worker is tests/worker/test_rounds_worker.py."""

from __future__ import annotations

import pytest
from sqlalchemy import select

from backend.models import Drive, Job, JobStatus, LabelingPass, Role, Round, TrainedModel, User
from backseat.losses import BEHAVIORAL_CLONING
from backseat.sim.demonstrators import make_driver
from backseat.sim.record import record
from tests.backend.drive_helpers import zip_dir


def _sim_drive(admin, tmp_path, name: str, seed: int) -> int:
    d = record(make_driver("swerve", "left"), seconds=4, seed=seed)
    d.meta["name"] = name
    r = admin.post(
        f"/api/projects/{admin.project_id}/drives",
        data={"format": "backseat"},
        files=[("file", ("d.zip", zip_dir(d.save(tmp_path / name))))],
    )
    assert r.status_code == 201, r.text
    did = r.json()["id"]
    assert admin.post(f"/api/drives/{did}/synthetic-labels").status_code == 201
    return did


@pytest.fixture
def project(admin, tmp_path):
    _sim_drive(admin, tmp_path, "demo", 1)
    return admin


def test_start_round_queues_the_preset_and_bc_on_a_snapshot_of_round_0(project, db):
    pid = project.project_id
    body = {"preset": "smoke", "trials": 2, "max_minutes": 1, "evaluate": {"max_seconds": 15}}
    r = project.post(f"/api/projects/{pid}/rounds", json=body)
    assert r.status_code == 201, r.text
    rd = r.json()
    assert (rd["number"], rd["status"], rd["step"]) == (1, "running", "train")
    assert rd["spec"]["rounds"] == [0] and rd["labeled_minutes"] == pytest.approx(4 / 60, abs=0.01)
    snap = project.get(f"/api/datasets/{rd['snapshot_id']}").json()
    assert snap["name"] == "round 1" and snap["params"]["rounds"] == [0]
    train = project.get(f"/api/jobs/{rd['model']['job_id']}").json()
    bc = project.get(f"/api/jobs/{rd['bc']['job_id']}").json()
    assert train["config"]["snapshot_id"] == bc["config"]["snapshot_id"] == rd["snapshot_id"]
    assert train["config"]["loss"] == "corrected"
    assert {k: bc["config"][k] for k in BEHAVIORAL_CLONING} == BEHAVIORAL_CLONING
    assert train["config"]["epochs"] == bc["config"]["epochs"] == 1  # the preset's budget for both
    assert train["name"].startswith("round 1:") and train["status"] == "queued"
    assert train["name"].endswith(" on round 0")  # not "on rounds 0"
    # both evaluated alike: the request's cap, the preset's number of trials
    assert train["config"]["evaluate"] == bc["config"]["evaluate"]
    assert (train["config"]["evaluate"][0]["max_seconds"], train["config"]["evaluate"][0]["trials"]) == (
        15,
        1,
    )
    # one round at a time
    again = project.post(f"/api/projects/{pid}/rounds", json={})
    assert again.status_code == 409 and "round 1" in again.json()["error"]["message"]
    assert project.get(f"/api/projects/{pid}/rounds").json()["items"][0]["id"] == rd["id"]


def test_who_may_start_and_what_is_refused(project, login):
    pid = project.project_id
    ann = login("ann", Role.annotator)
    viewer = login("vic", Role.viewer)
    ids = {u["username"]: u["id"] for u in project.get("/api/users").json()["items"]}
    for name, role in (("ann", "annotator"), ("vic", "viewer")):
        project.put(f"/api/projects/{pid}/members", json={"user_id": ids[name], "role": role})
    assert ann.post(f"/api/projects/{pid}/rounds", json={}).status_code == 403
    assert viewer.post(f"/api/projects/{pid}/rounds", json={}).status_code == 403
    assert viewer.get(f"/api/projects/{pid}/rounds").status_code == 200

    def refused(body: dict, field: str) -> None:
        r = project.post(f"/api/projects/{pid}/rounds", json=body)
        assert r.status_code == 422, r.text
        assert field in r.json()["error"]["message"], r.json()

    refused({"rounds": [1]}, "body.rounds")  # round 1 cannot train on itself
    refused({"labeler": "annotators"}, "body.annotator_ids")
    refused({"labeler": "annotators", "annotator_ids": [99999]}, "body.annotator_ids")
    refused({"preset": "nope"}, "preset")
    refused({"evaluate": {"simulator": "carracing"}}, "body.evaluate.simulator")  # no rollouts there
    assert project.get(f"/api/projects/{pid}/rounds").json()["items"] == []  # nothing half-made
    assert project.get(f"/api/projects/{pid}/datasets").json()["items"] == []


def test_cancel_stops_its_jobs(project):
    pid = project.project_id
    rd = project.post(f"/api/projects/{pid}/rounds", json={"preset": "smoke"}).json()
    r = project.post(f"/api/rounds/{rd['id']}/cancel")
    assert r.status_code == 200 and r.json()["status"] == "cancelled"
    assert project.get(f"/api/jobs/{rd['model']['job_id']}").json()["status"] == "cancelled"
    assert project.get(f"/api/jobs/{rd['bc']['job_id']}").json()["status"] == "cancelled"
    assert project.post(f"/api/rounds/{rd['id']}/cancel").status_code == 409
    # and the next round can start (numbered after it)
    assert project.post(f"/api/projects/{pid}/rounds", json={"preset": "smoke"}).json()["number"] == 2


def _as_if_trained_and_evaluated(db, round_id: int) -> None:
    """What the workers would have done: the training job succeeded with a model, and the
    model's evaluation job succeeded."""
    from backend.schemas.jobs import EvalSpec
    from backend.services.jobs import create_eval_job

    row = db.get(Round, round_id)
    job = db.get(Job, row.train_job_id)
    job.status = JobStatus.succeeded
    model = TrainedModel(name=job.name, job_id=job.id, project_id=job.project_id, artifact_key="none")
    db.add(model)
    db.flush()
    ev_job, ev = create_eval_job(db, model=model, spec=EvalSpec(track="paper-like"), parent_id=job.id)
    ev_job.status = JobStatus.succeeded
    ev.summary = {"time_lasted_s": {"mean": 3.0, "std": 0.0, "min": 3.0, "max": 3.0, "n": 1}}
    db.commit()


def _steer(value: float):
    return lambda obs: value


@pytest.mark.parametrize("labeler", ["synthetic", "annotators"])
def test_the_worker_steps_drive_on_training_tracks_and_label(project, login, db, app, labeler):
    from worker.rounds import advance, rollout_seed

    pid = project.project_id
    ann = login("ann", Role.annotator)
    uid = next(u["id"] for u in project.get("/api/users").json()["items"] if u["username"] == "ann")
    project.put(f"/api/projects/{pid}/members", json={"user_id": uid, "role": "annotator"})
    body = {"preset": "smoke", "trials": 2, "max_minutes": 0.2, "labeler": labeler, "annotator_ids": [uid]}
    if labeler == "annotators":  # round 0 has the synthetic driver's labels only: asked for
        body["labels"] = {"include_synthetic": True}
    rd = project.post(f"/api/projects/{pid}/rounds", json=body).json()
    from backend.storage import Storage

    engine, storage = app.state.engine, Storage.from_settings(app.state.settings)

    # waiting for training: nothing happens
    assert advance(rd["id"], policy=_steer(0.0), storage=storage, engine=engine) == "train"
    _as_if_trained_and_evaluated(db, rd["id"])
    assert advance(rd["id"], policy=_steer(0.05), storage=storage, engine=engine) == "done"
    db.expire_all()
    row = db.get(Round, rd["id"])
    assert row.status == JobStatus.succeeded and len(row.drive_ids) == 2, row.message
    drives = [db.get(Drive, i) for i in row.drive_ids]
    model_id = drives[0].meta["provenance"]["model_id"]
    assert [d.name for d in drives] == [f"round 1 rollout {k}/2 (model {model_id})" for k in (1, 2)]
    for trial, d in enumerate(drives):
        p = d.meta["provenance"]
        assert (p["round"], p["round_id"], p["trial"], p["split"]) == (1, row.id, trial, "train")
        assert p["trial_seed"] == rollout_seed(1, trial) and d.meta["round"] == 1
        assert d.meta["track"] == "paper-like" and d.has_images
        assert d.duration_s <= 0.2 * 60 / 2 + 0.1  # its share of the minutes, at most
    listed = {d["id"]: d["round"] for d in project.get(f"/api/projects/{pid}/drives").json()["items"]}
    assert sorted(listed.values()) == [0, 1, 1] and all(listed[i] == 1 for i in row.drive_ids)
    passes = db.scalars(select(LabelingPass).where(LabelingPass.drive_id.in_(row.drive_ids))).all()
    if labeler == "synthetic":
        assert len(passes) == 2 and {db.get(User, p.user_id).username for p in passes} == {
            "synthetic:synthetic-0"
        }
    else:
        assert passes == []
        queue = [q["drive"]["id"] for q in ann.get("/api/me/queue").json()["items"]]
        assert set(row.drive_ids) <= set(queue)
    # a redelivered message adds nothing
    db.rollback()  # the fixture's session holds SQLite's write lock while it reads
    assert advance(rd["id"], policy=_steer(0.05), storage=storage, engine=engine) == "done"
    assert len(db.scalars(select(Drive).where(Drive.project_id == pid)).all()) == 3
    db.rollback()
    # the next round trains on rounds 0 and 1 (when the rollouts are labeled)
    nxt = project.post(f"/api/projects/{pid}/rounds", json={"preset": "smoke"})
    if labeler == "synthetic":
        assert nxt.status_code == 201 and nxt.json()["spec"]["rounds"] == [0, 1]
        snap = project.get(f"/api/datasets/{nxt.json()['snapshot_id']}").json()
        assert set(row.drive_ids) <= set(snap["params"]["drive_ids"])
    else:  # nobody labeled round 1 yet: its drives are left out of the snapshot
        assert nxt.status_code == 201
        snap = project.get(f"/api/datasets/{nxt.json()['snapshot_id']}").json()
        assert not set(row.drive_ids) & set(snap["params"]["drive_ids"])


def test_a_failed_training_job_fails_the_round(project, db, app):
    from backend.storage import Storage
    from worker.rounds import advance

    rd = project.post(f"/api/projects/{project.project_id}/rounds", json={"preset": "smoke"}).json()
    job = db.get(Job, rd["model"]["job_id"])
    job.status, job.error = JobStatus.failed, "RuntimeError: out of memory"
    db.commit()
    advance(rd["id"], engine=app.state.engine, storage=Storage.from_settings(app.state.settings))
    got = project.get(f"/api/rounds/{rd['id']}").json()
    assert got["status"] == "failed" and "out of memory" in got["message"]
