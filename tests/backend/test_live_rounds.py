"""Live rounds (labeler ``live``): once the round's model is trained and evaluated, it queues
drive-along tasks — one per chosen annotator, or one the worker drives with the synthetic
intervener — and waits for their minutes; the drive-alongs, already labeled, are the round's
drives and the next round's snapshot takes them. The chain's worker steps run in-process with
a scripted policy (as tests/backend/test_round_chain.py does); the whole chain through a real
Celery worker is tests/worker/test_rounds_worker.py. A person's drive-along is saved here the
way the Drive page's save path saves it (ingest tagged with the model and its round, the
person's labels as a completed pass, then ``complete_task`` in the same transaction)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from sqlalchemy import select

from backend.importers import ImportOptions
from backend.models import (
    Drive,
    DriveAlongTask,
    JobStatus,
    LabelingPass,
    Project,
    Role,
    Round,
    TrainedModel,
    User,
)
from backend.services import drive_along_tasks
from backend.services import labels as label_service
from backend.services.drive_parking import PARKING
from backend.services.drives import ingest
from backend.storage import Storage
from backseat.sim.drive_along import DriveAlong
from backseat.sim.live import LiveDrive
from tests.backend.test_round_chain import _as_if_trained_and_evaluated, _sim_drive, _steer


@pytest.fixture(autouse=True)
def _end_parked_sessions(app):  # type: ignore[no-untyped-def]
    """Drive-alongs a test's sockets left waiting for a reconnect end with the test."""
    yield
    PARKING.expire_all()


@pytest.fixture
def project(admin, tmp_path):
    _sim_drive(admin, tmp_path, "demo", 1)
    return admin


def _member(admin, login, name: str, role: str = "annotator"):
    client = login(name, Role.annotator)
    uid = next(u["id"] for u in admin.get("/api/users").json()["items"] if u["username"] == name)
    admin.put(f"/api/projects/{admin.project_id}/members", json={"user_id": uid, "role": role})
    return client, uid


def _refused(admin, body: dict, field: str) -> None:
    r = admin.post(f"/api/projects/{admin.project_id}/rounds", json=body)
    assert r.status_code == 422, r.text
    assert field in r.json()["error"]["message"], r.json()


def test_bad_live_rounds_are_refused_naming_the_field(project, login):
    _, ann = _member(project, login, "ann")
    _, vic = _member(project, login, "vic", "viewer")
    live = {"preset": "smoke", "labeler": "live"}
    _refused(project, live, "body.annotator_ids")  # nobody to drive along
    _refused(project, {**live, "annotator_ids": [99999]}, "body.annotator_ids")  # unknown user
    _refused(project, {**live, "annotator_ids": [ann, vic]}, "body.annotator_ids")  # a viewer cannot drive
    for minutes in (0, -1, 30.5):
        _refused(
            project, {**live, "annotator_ids": [ann], "drive_along_minutes": minutes}, "drive_along_minutes"
        )
    _refused(project, {**live, "intervener": "reckless"}, "intervener")  # not a preset
    _refused(project, {**live, "intervener": "prompt", "annotator_ids": [ann]}, "body.intervener")
    _refused(project, {"preset": "smoke", "intervener": "prompt"}, "body.intervener")  # not a live round
    _refused(project, {**live, "intervener": "prompt", "evaluate": {"track": "reneg-unity"}}, "body.evaluate")
    pid = project.project_id
    assert project.get(f"/api/projects/{pid}/rounds").json()["items"] == []  # nothing half-made
    assert project.get(f"/api/projects/{pid}/datasets").json()["items"] == []


def test_a_global_admin_who_is_not_a_member_may_drive_along_for_a_live_round(project, db, app):
    """A global admin's role is admin in every project (access.project_role), member or not:
    a live round may name them (Start next round offers them), and the task is in their queue."""
    from worker.rounds import advance

    pid = project.project_id
    me = project.get("/api/auth/me").json()
    assert me["role"] == "admin"
    members = project.get(f"/api/projects/{pid}/members").json()["items"]
    assert me["id"] not in [m["user_id"] for m in members]
    body = {
        "preset": "smoke",
        "labeler": "live",
        "annotator_ids": [me["id"]],
        "drive_along_minutes": 0.05,
        "labels": {"include_synthetic": True},
    }
    rd = project.post(f"/api/projects/{pid}/rounds", json=body)
    assert rd.status_code == 201, rd.text
    _as_if_trained_and_evaluated(db, rd.json()["id"])
    storage = Storage.from_settings(app.state.settings)
    assert (
        advance(rd.json()["id"], policy=_steer(0.0), storage=storage, engine=app.state.engine)
        == "drive-along"
    )
    (task,) = project.get("/api/me/drive-along-tasks").json()["items"]
    assert (task["user_id"], task["round"], task["minutes"]) == (me["id"], 1, 0.05)


def _expert(live: LiveDrive) -> float:
    from backseat.sim.demonstrators import pure_pursuit

    i, env = live.info, live.env
    return pure_pursuit(env.track, i["x"], i["y"], i["yaw"], i["speed"], env.vehicle, hint=env.hint)


def _drive_along(db, storage, task: DriveAlongTask, user: User, *, seconds: float, takeover: range) -> Drive:
    """A person's drive-along for ``task``, saved as the Drive page saves one: the model (here
    the expert, so the car stays on the road) drives; the person holds the takeover button
    over ``takeover`` and steers a little more to the left than the model would."""
    along = DriveAlong(LiveDrive(track=task.track, seed=task.seed, time_limit_s=seconds))
    frames = []
    while not along.ended:
        frames.append(along.live.obs)
        k, model = along.live.n_frames, _expert(along.live)
        along.step(model, model - 0.1, k in takeover)
    assert along.live.reason == "time_limit", along.live.reason
    row = db.get(Round, task.round_id)
    core = along.to_drive(np.stack(frames), {"kind": "drive-along", "recorded_by": user.username})
    with tempfile.TemporaryDirectory() as tmp:
        folder = core.save(Path(tmp) / "d")
        opts = ImportOptions(format="backseat", model_id=task.model_id, round=row.number)
        drive = ingest(db, storage, project=db.get(Project, task.project_id), source=folder, options=opts)
    label_service.import_labels(
        db, drive=drive, user=user, corrections_deg=along.labels().astype(np.float64), source="drive-along"
    )
    drive_along_tasks.complete_task(db, task, drive)
    db.commit()
    return drive


def test_a_live_round_with_people_queues_their_tasks_waits_and_completes(project, login, db, app):
    from worker.rounds import advance

    pid = project.project_id
    ann, ann_id = _member(project, login, "ann")
    bob, bob_id = _member(project, login, "bob")
    body = {
        "preset": "smoke",
        "labeler": "live",
        "annotator_ids": [ann_id, bob_id],
        "drive_along_minutes": 0.1,
        "labels": {"include_synthetic": True},  # round 0 has the synthetic driver's labels only
    }
    rd = project.post(f"/api/projects/{pid}/rounds", json=body)
    assert rd.status_code == 201, rd.text
    rid = rd.json()["id"]
    engine, storage = app.state.engine, Storage.from_settings(app.state.settings)
    assert ann.get("/api/me/drive-along-tasks").json()["items"] == []  # not before the model exists
    _as_if_trained_and_evaluated(db, rid)
    assert advance(rid, policy=_steer(0.0), storage=storage, engine=engine) == "drive-along"
    got = project.get(f"/api/rounds/{rid}").json()
    assert got["status"] == "running" and "waiting for 2 of 2 drive-along tasks" in got["message"]
    assert got["drive_ids"] == []  # no rollouts of its own
    model_id = got["model"]["model_id"]

    (task,) = ann.get("/api/me/drive-along-tasks").json()["items"]
    (bobs,) = bob.get("/api/me/drive-along-tasks").json()["items"]
    assert (task["user_id"], task["model_id"], task["round"], task["minutes"]) == (ann_id, model_id, 1, 0.1)
    assert task["track"] == "paper-like" and task["seed"] != bobs["seed"]  # a track each
    assert 0 <= task["seed"] < 1_000_000  # the training split's tracks
    assert task["url"] == (
        f"/drive?project={pid}&model={model_id}&track=paper-like&seed={task['seed']}&task={task['id']}"
    )
    assert task["remaining_s"] == pytest.approx(6.0) and task["completed_at"] is None
    assert ann.get(f"/api/drive-along-tasks/{bobs['id']}").status_code == 200  # a project member sees it
    # a redelivered message, or a sweep's, waits and adds nothing
    db.rollback()
    assert advance(rid, policy=_steer(0.0), storage=storage, engine=engine) == "drive-along"
    assert len(db.scalars(select(DriveAlongTask).where(DriveAlongTask.round_id == rid)).all()) == 2

    # ann drives 3 s of her 6 (the car left the road, say): her task is still open
    t_ann, t_bob = db.get(DriveAlongTask, task["id"]), db.get(DriveAlongTask, bobs["id"])
    u_ann, u_bob = db.get(User, ann_id), db.get(User, bob_id)
    first = _drive_along(db, storage, t_ann, u_ann, seconds=3.0, takeover=range(10, 20))
    first_s = first.duration_s
    mine = ann.get(f"/api/drive-along-tasks/{task['id']}").json()
    assert mine["completed_at"] is None and mine["drive_ids"] == [first.id]
    assert mine["remaining_s"] == pytest.approx(6.0 - first_s)
    assert project.get(f"/api/rounds/{rid}").json()["status"] == "running"
    # the rest of hers, then bob's: the round is done
    _drive_along(db, storage, t_ann, u_ann, seconds=mine["remaining_s"], takeover=range(30, 45))
    assert project.get(f"/api/rounds/{rid}").json()["status"] == "running"  # bob's is open
    _drive_along(db, storage, t_bob, u_bob, seconds=6.0, takeover=range(5, 25))
    done = project.get(f"/api/rounds/{rid}").json()
    assert (done["status"], done["step"]) == ("succeeded", "done"), done["message"]
    assert "3 drive-alongs" in done["message"] and "2 annotators" in done["message"]
    assert len(done["drive_ids"]) == 3 and all(t["completed_at"] for t in done["tasks"])
    assert done["interventions"] == 3  # one takeover in each drive-along
    drives = {d["id"]: d for d in project.get(f"/api/projects/{pid}/drives").json()["items"]}
    for i in done["drive_ids"]:
        meta = drives[i]["meta"]
        assert drives[i]["round"] == 1 and meta["driven_by"] == {"model_id": model_id, "round": 1}
        assert meta["interventions"]["count"] == 1
    # the drive-alongs were not put in anybody's labeling queue: they came labeled
    assert ann.get("/api/me/queue").json()["items"] == []
    # ann's completed tasks stay listed after the open ones
    assert [t["completed_at"] is not None for t in ann.get("/api/me/drive-along-tasks").json()["items"]] == [
        True
    ]
    # a task of an ended round cannot be driven again
    with pytest.raises(Exception, match="already complete"):
        drive_along_tasks.check_task(
            db, u_ann, task["id"], model_id=model_id, track="paper-like", seed=task["seed"]
        )
    db.rollback()
    # the Team page counts their takeovers and engaged minutes
    team = {a["username"]: a for a in project.get(f"/api/projects/{pid}/team").json()["annotators"]}
    assert (team["ann"]["drive_alongs"], team["ann"]["takeovers"], team["bob"]["takeovers"]) == (2, 2, 1)
    assert team["ann"]["engaged_minutes"] == pytest.approx((mine["remaining_s"] + first_s) / 60, abs=0.01)
    assert team["bob"]["engaged_minutes"] == pytest.approx(0.1, abs=0.01)
    # the next round trains on them (the people's drive-along passes)
    nxt = project.post(f"/api/projects/{pid}/rounds", json={"preset": "smoke"})
    assert nxt.status_code == 201, nxt.text
    assert nxt.json()["spec"]["rounds"] == [0, 1]
    snap = project.get(f"/api/datasets/{nxt.json()['snapshot_id']}").json()
    assert set(done["drive_ids"]) <= set(snap["params"]["drive_ids"])


def test_check_task_guards_who_drives_what(project, login, db, app):
    from backend.domain_errors import DomainError
    from backend.errors import api_error
    from worker.rounds import advance

    pid = project.project_id
    ann, ann_id = _member(project, login, "ann")
    _, bob_id = _member(project, login, "bob")
    body = {"preset": "smoke", "labeler": "live", "annotator_ids": [ann_id, bob_id], "drive_along_minutes": 1}
    body["labels"] = {"include_synthetic": True}
    rid = project.post(f"/api/projects/{pid}/rounds", json=body).json()["id"]
    _as_if_trained_and_evaluated(db, rid)
    advance(
        rid, policy=_steer(0.0), storage=Storage.from_settings(app.state.settings), engine=app.state.engine
    )
    db.expire_all()
    t_ann, t_bob = drive_along_tasks.round_tasks(db, rid)
    u_ann = db.get(User, ann_id)
    ok = drive_along_tasks.check_task(
        db, u_ann, t_ann.id, model_id=t_ann.model_id, track=t_ann.track, seed=t_ann.seed
    )
    assert ok.id == t_ann.id

    def refused(task_id: int, status: int, field: str | None = None, **kw) -> None:
        args = {"model_id": t_ann.model_id, "track": t_ann.track, "seed": t_ann.seed, **kw}
        with pytest.raises(DomainError) as e:
            drive_along_tasks.check_task(db, u_ann, task_id, **args)
        err = api_error(e.value, prefix="query.")  # as the socket answers it at connect
        assert err.status == status, err.message
        if field:
            assert err.details[0]["field"] == field

    refused(t_bob.id, 403)  # bob's
    refused(99999, 404)
    refused(t_ann.id, 422, "query.seed", seed=t_ann.seed + 1)
    refused(t_ann.id, 422, "query.track", track="easy")
    refused(t_ann.id, 422, "query.model_id", model_id=12345)
    db.rollback()  # the fixture's session holds SQLite's write lock while it reads
    assert project.post(f"/api/rounds/{rid}/cancel").status_code == 200
    refused(t_ann.id, 409, "query.task")  # its round was cancelled
    assert ann.get("/api/drive-along-tasks/99999").status_code == 404


def test_a_live_round_with_the_intervener_drives_along_in_the_worker(project, db, app):
    from worker.rounds import advance

    pid = project.project_id
    body = {"preset": "smoke", "labeler": "live", "intervener": "human-like", "drive_along_minutes": 0.25}
    rd = project.post(f"/api/projects/{pid}/rounds", json=body)
    assert rd.status_code == 201, rd.text
    rid = rd.json()["id"]
    engine, storage = app.state.engine, Storage.from_settings(app.state.settings)
    _as_if_trained_and_evaluated(db, rid)
    # a model that drifts right: the intervener takes the wheel, recovers, hands back, again
    assert advance(rid, policy=_steer(0.06), storage=storage, engine=engine) == "done"
    done = project.get(f"/api/rounds/{rid}").json()
    assert done["status"] == "succeeded", done["message"]
    assert "human-like intervener" in done["message"]
    (task,) = done["tasks"]
    assert task["intervener"] == "human-like" and task["user_id"] is None and task["completed_at"]
    (drive_id,) = done["drive_ids"]
    drive = db.get(Drive, drive_id)
    meta = drive.meta
    assert meta["round"] == 1 and meta["driven_by"]["round"] == 1
    assert meta["provenance"]["source"] == "drive-along" and meta["provenance"]["task_id"] == task["id"]
    assert (
        meta["interventions"]["count"] >= 1
        and meta["drive_along"]["takeovers"] == meta["interventions"]["count"]
    )
    assert drive.duration_s == pytest.approx(15.0, abs=0.1)  # the task's minutes
    # labeled by the intervener's account: c on the takeover frames, 0 on the approved ones
    (lp,) = db.scalars(select(LabelingPass).where(LabelingPass.drive_id == drive_id)).all()
    assert db.get(User, lp.user_id).username == "synthetic:intervener-human-like" and lp.completed_at
    c = label_service.current_corrections(db, [drive_id])[drive_id][lp.user_id]
    takeover = np.zeros(drive.n_frames, bool)
    for a, b in meta["interventions"]["spans"]:
        takeover[a:b] = True
    assert not np.isnan(c).any() and np.abs(c[takeover]).max() > 1.0
    assert np.count_nonzero(c[~takeover] == 0.0) == meta["drive_along"]["approved_frames"]
    team = {a["username"]: a for a in project.get(f"/api/projects/{pid}/team").json()["annotators"]}
    ivr = team["synthetic:intervener-human-like"]
    assert ivr["synthetic"] and ivr["takeovers"] == meta["interventions"]["count"]
    assert ivr["engaged_minutes"] == pytest.approx(0.25, abs=0.01)
    # redelivered: nothing driven twice
    db.rollback()
    assert advance(rid, policy=_steer(0.06), storage=storage, engine=engine) == "done"
    assert len(db.scalars(select(Drive).where(Drive.project_id == pid)).all()) == 2
    db.rollback()
    # the next live round with the intervener trains on its drive-alongs (synthetic labels)
    nxt = project.post(f"/api/projects/{pid}/rounds", json=body)
    assert nxt.status_code == 201, nxt.text
    snap = project.get(f"/api/datasets/{nxt.json()['snapshot_id']}").json()
    assert drive_id in snap["params"]["drive_ids"]
    assert db.get(Round, rid).status == JobStatus.succeeded


def test_a_live_round_whose_annotators_all_left_fails_saying_so(project, login, db, app):
    from worker.rounds import advance

    pid = project.project_id
    _, ann_id = _member(project, login, "ann")
    body = {
        "preset": "smoke",
        "labeler": "live",
        "annotator_ids": [ann_id],
        "labels": {"include_synthetic": True},
    }
    rid = project.post(f"/api/projects/{pid}/rounds", json=body).json()["id"]
    assert project.delete(f"/api/projects/{pid}/members/{ann_id}").status_code == 204
    _as_if_trained_and_evaluated(db, rid)
    advance(
        rid, policy=_steer(0.0), storage=Storage.from_settings(app.state.settings), engine=app.state.engine
    )
    got = project.get(f"/api/rounds/{rid}").json()
    assert got["status"] == "failed" and "nobody to drive along" in got["message"], got["message"]
    assert got["tasks"] == []


def test_a_persons_drive_along_over_the_drive_pages_socket_completes_their_task(
    project, login, db, app, settings, tmp_path
):
    """The Drive page's save path: an annotator opens the socket for their task (the task's
    model, track and seed), drives along, takes over, saves; the drive counts toward the task
    in the same transaction and the round is done. Someone else's task, a mismatched seed and
    a viewer are refused at connect. Bob's socket drops mid-drive: Ann cannot take his session
    over; Bob resumes it and his saved drive-along completes the round."""
    import shutil

    from tests.backend.test_drive_along import constant_model
    from tests.backend.test_drive_sim import Socket, _close_code, _url
    from worker.rounds import advance

    pid = project.project_id
    ann, ann_id = _member(project, login, "ann")
    bob, bob_id = _member(project, login, "bob")
    vic, _ = _member(project, login, "vic", "viewer")
    body = {
        "preset": "smoke",
        "labeler": "live",
        "annotator_ids": [ann_id, bob_id],
        "drive_along_minutes": 0.015,  # 0.9 s: 18 steps
        "labels": {"include_synthetic": True},
    }
    rid = project.post(f"/api/projects/{pid}/rounds", json=body).json()["id"]
    _as_if_trained_and_evaluated(db, rid)
    model = db.scalar(select(TrainedModel).where(TrainedModel.job_id == db.get(Round, rid).train_job_id))
    model.artifact_key = "models/live"
    db.commit()
    shutil.copytree(constant_model(tmp_path / "model"), Path(settings.storage_url) / "models/live")
    advance(
        rid, policy=_steer(0.0), storage=Storage.from_settings(app.state.settings), engine=app.state.engine
    )
    db.rollback()
    mine, bobs = (c.get("/api/me/drive-along-tasks").json()["items"][0] for c in (ann, bob))
    q = {"track": mine["track"], "seed": mine["seed"], "model_id": mine["model_id"], "task": mine["id"]}

    code, err = _close_code(ann, _url(pid, **{**q, "task": bobs["id"]}))
    assert code == 4403 and "not yours" in err["message"]
    code, err = _close_code(ann, _url(pid, **{**q, "seed": mine["seed"] + 1}))
    assert code == 4422 and err["details"][0]["field"] == "query.seed"
    code, err = _close_code(vic, _url(pid, **{**q, "task": bobs["id"]}))
    assert code == 4403
    code, _ = _close_code(ann, _url(pid, track=mine["track"], seed=mine["seed"], model_id=mine["model_id"]))
    assert code == 4403  # without a task an annotator does not drive here

    def drive(client, task: dict, *, drop_at: int | None = None) -> dict:
        qq = {**q, "seed": task["seed"], "task": task["id"]}
        with client.websocket_connect(_url(pid, **qq)) as ws:
            s = Socket(ws)
            token = s.next()["session"]
            s.send(type="start")
            s.until("state", "running")
            while (m := s.next())["type"] != "state" or m["state"] != "ended":
                if m["type"] == "frame" and m["k"] == drop_at:
                    break  # the connection goes away mid-drive
                if m["type"] == "frame" and m["k"] == 5:
                    s.send(type="steer", value=0.0, seq=1, button=True)  # take the wheel
                if m["type"] == "frame" and m["k"] == 10:
                    s.send(type="steer", value=0.0, seq=2, button=False)
            else:
                assert m["reason"] == "time_limit"  # the task's minutes end the recording
                s.send(type="save", name="")
                return s.until("state", "saved")["drive"]
        # one person drives a session: the other annotator of the round cannot take it over
        code, err = _close_code(ann, _url(pid, **qq, session=token))
        assert code == 4403 and "another person's" in err["message"]
        with client.websocket_connect(_url(pid, **qq, session=token)) as ws:
            s = Socket(ws)
            assert s.next()["resumed"] is True
            assert s.until("state")["state"] == "paused"
            s.send(type="resume")
            while (m := s.next())["type"] != "state" or m["state"] != "ended":
                if m["type"] == "frame" and m["k"] == 5:
                    s.send(type="steer", value=0.0, seq=1, button=True)  # take the wheel
                if m["type"] == "frame" and m["k"] == 10:
                    s.send(type="steer", value=0.0, seq=2, button=False)
            assert m["reason"] == "time_limit"  # the task's minutes end the recording
            s.send(type="save", name="")
            return s.until("state", "saved")["drive"]

    saved = drive(ann, mine)
    got = ann.get(f"/api/drive-along-tasks/{mine['id']}").json()
    assert got["completed_at"] and got["drive_ids"] == [saved["id"]]
    assert project.get(f"/api/rounds/{rid}").json()["status"] == "running"  # bob's is open
    drive(bob, bobs, drop_at=8)
    done = project.get(f"/api/rounds/{rid}").json()
    assert (done["status"], done["step"]) == ("succeeded", "done"), done["message"]
    assert len(done["drive_ids"]) == 2 and done["interventions"] == 2
    labels = project.get(f"/api/drives/{saved['id']}/labels").json()["annotators"]
    assert list(labels) == ["ann"]
    code, err = _close_code(ann, _url(pid, **q))  # a complete task is not driven again
    assert code == 4409
