"""Evaluations on recorded drives through the API, on SQLite and PostgreSQL, without a worker
(tests/worker/test_recorded_eval_worker.py runs one): the evaluation that fits the data, the
refusals that name the field, and the leaderboard's order for offline and replay rows."""

from __future__ import annotations

from typing import Any

import pytest

from backend.models import (
    DatasetSnapshot,
    Drive,
    EvalTrial,
    Evaluation,
    Job,
    ProjectMember,
    Role,
    TrainedModel,
    User,
)
from tests.worker.conftest import make_snapshot

CAMERA = {"width": 160, "height": 120, "hfov_deg": 100.0, "height_m": 0.2, "pitch_deg": 8.0, "forward_m": 0.1}
SIM = {"simulator": "backseat/LaneFollow-v0", "camera": {**CAMERA, "height_m": 1.3}}


@pytest.fixture
def snapshot(app, settings, db):  # type: ignore[no-untyped-def]
    """A snapshot of drives with these metas (what importing them stored)."""

    def make(*metas: dict[str, Any]) -> DatasetSnapshot:
        sid = make_snapshot(app.state.engine, settings.storage_url, files=False)
        snap = db.get(DatasetSnapshot, sid)
        ids = []
        for k, meta in enumerate(metas):
            d = Drive(project_id=snap.project_id, name=f"drive {k}", theta_max_deg=50.0, meta=meta)
            db.add(d)
            db.flush()
            ids.append(d.id)
        snap.params = {"drive_ids": ids}
        db.commit()
        return snap

    return make


@pytest.fixture
def client(login, db):  # type: ignore[no-untyped-def]
    def make(snap: DatasetSnapshot):  # type: ignore[no-untyped-def]
        c = login(f"ann{snap.id}", Role.annotator)
        uid = db.query(User).filter_by(username=f"ann{snap.id}").one().id
        db.add(ProjectMember(project_id=snap.project_id, user_id=uid, role=Role.annotator))
        db.commit()
        return c

    return make


def _queued_evaluations(client, snap: DatasetSnapshot, evaluate: list[dict[str, Any]]) -> list[str]:  # type: ignore[no-untyped-def]
    r = client.post(
        "/api/jobs", json={"preset": "smoke", "config": {"snapshot_id": snap.id}, "evaluate": evaluate}
    )
    assert r.status_code == 201, r.text
    return [e["simulator"] for e in r.json()["config"]["evaluate"]]


@pytest.mark.parametrize(
    ("metas", "expected"),
    [
        ([SIM, SIM], ["lanefollow"]),  # as before: the simulator's own drives
        ([{"camera": CAMERA}, {"camera": CAMERA}], ["offline", "replay"]),  # a car with a known camera
        ([{"source": "dash cam"}], ["offline"]),  # camera unknown: no replay
        ([SIM, {"camera": CAMERA}], ["lanefollow", "offline", "replay"]),  # a mix: all three
    ],
    ids=["simulator", "car", "car-no-camera", "mixed"],
)
def test_the_default_evaluation_fits_the_data(snapshot, client, metas, expected):
    snap = snapshot(*metas)
    assert _queued_evaluations(client(snap), snap, [{}]) == expected


def _error(r: Any) -> tuple[int, str, str]:
    body = r.json()["error"]
    return r.status_code, body["details"][0]["field"], body["message"]


def test_bad_recorded_evaluations_are_refused_naming_the_field(snapshot, client):
    car = snapshot({"source": "dash cam"})
    other = snapshot({"camera": CAMERA})
    c = client(car)
    base = {"preset": "smoke", "config": {"snapshot_id": car.id}}
    r = c.post("/api/jobs", json={**base, "evaluate": [{"simulator": "replay"}]})
    status, field, msg = _error(r)
    assert (status, field) == (422, "body.evaluate.0.simulator") and "camera" in msg
    r = c.post(
        "/api/jobs", json={**base, "evaluate": [{"simulator": "offline", "snapshot_id": car.id + 999}]}
    )
    assert _error(r)[:2] == (404, "body.evaluate.0.snapshot_id")
    # another project's snapshot is as unknown as a missing one
    r = c.post("/api/jobs", json={**base, "evaluate": [{"simulator": "offline", "snapshot_id": other.id}]})
    assert _error(r)[:2] == (404, "body.evaluate.0.snapshot_id")
    r = c.post("/api/jobs", json={**base, "evaluate": [{"simulator": "offline", "split": "test"}]})
    assert r.status_code == 422 and _error(r)[1] == "body.evaluate.0.split"
    assert c.get("/api/jobs").json()["total"] == 0  # nothing half-made


def _model(db, snap: DatasetSnapshot, name: str, simulator: str, summary: dict[str, float]) -> int:  # type: ignore[no-untyped-def]
    m = TrainedModel(
        project_id=snap.project_id, name=name, snapshot_id=snap.id, artifact_key=f"models/{name}"
    )
    db.add(m)
    db.flush()
    ev = Evaluation(
        project_id=snap.project_id,
        model_id=m.id,
        simulator=simulator,
        track=f"snapshot-{snap.id}-all",
        trials=1,
        summary={k: {"mean": v} for k, v in summary.items()},
    )
    ev.trial_rows.append(
        EvalTrial(
            trial=0,
            seed=0,
            time_lasted_s=60.0,
            distance_m=600.0,
            mean_abs_lateral_m=0.1,
            interventions_per_km=0.0,
            reason=simulator,
        )
    )
    db.add(ev)
    db.commit()
    return m.id


def test_leaderboard_ranks_offline_by_error_and_replay_by_autonomy(snapshot, client, db):
    snap = snapshot({"camera": CAMERA})
    good = _model(db, snap, "good", "offline", {"mae_target_deg": 1.5})
    bad = _model(db, snap, "bad", "offline", {"mae_target_deg": 4.0})
    steady = _model(db, snap, "steady", "replay", {"autonomy_pct": 95.0})
    shaky = _model(db, snap, "shaky", "replay", {"autonomy_pct": 40.0})
    board = client(snap).get("/api/leaderboard").json()
    order = [r["model_id"] for r in board["rows"] if r["simulator"] == "offline"]
    assert order == [good, bad]
    order = [r["model_id"] for r in board["rows"] if r["simulator"] == "replay"]
    assert order == [steady, shaky]
    row = next(r for r in board["rows"] if r["model_id"] == good)
    assert row["recorded"] == {"mae_target_deg": 1.5}
    assert not [g for g in board["groups"] if g["simulator"] in ("offline", "replay")]
    assert db.query(Job).count() == 0


def test_a_model_of_another_camera_is_evaluated_with_a_stated_warning(snapshot, client, db):
    """A model trained on one camera's drives, evaluated offline on drives of another: it
    runs (how a model does on a new camera is worth knowing), and the evaluation states, for
    each such drive, both cameras; a drive of the model's own camera, or of an unknown one,
    gets no warning."""
    trained = snapshot({"camera": CAMERA})
    c = client(trained)
    model_id = _model(db, trained, "car-model", "offline", {})
    other_cam = {**CAMERA, "width": 320, "height": 160, "hfov_deg": 98.0}
    drives = [
        Drive(project_id=trained.project_id, name=name, theta_max_deg=50.0, meta=meta)
        for name, meta in (
            ("new car", {"camera": other_cam}),
            ("same car", {"camera": CAMERA}),
            ("dash cam", {}),
        )
    ]
    db.add_all(drives)
    db.flush()
    held_out = DatasetSnapshot(
        project_id=trained.project_id,
        name="held out",
        status="ready",
        n_frames=30,
        params={"drive_ids": [d.id for d in drives]},
    )
    db.add(held_out)
    db.commit()
    new_car, held_out_id = drives[0].id, held_out.id
    db.rollback()  # the fixture's session writes (SQLite's lock): none open across the requests
    r = c.post(
        f"/api/models/{model_id}/evaluations",
        json={"simulator": "offline", "snapshot_id": held_out_id, "split": "all"},
    )
    assert r.status_code == 201, r.text
    job = db.get(Job, r.json()["job_id"])
    warnings = job.config["camera_warnings"]
    db.rollback()
    assert list(warnings) == [str(new_car)], warnings
    text = warnings[str(new_car)]
    assert "'new car'" in text and "320x160, 98° wide" in text and "160x120, 100° wide" in text, text
    # on the model's own drives: nothing to warn about
    r = c.post(f"/api/models/{model_id}/evaluations", json={"simulator": "offline"})
    assert r.status_code == 201, r.text
    assert db.get(Job, r.json()["job_id"]).config["camera_warnings"] == {}
