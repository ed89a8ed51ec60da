"""Drive-along sessions over the Drive page's WebSocket (the app's own ASGI stack, the server's
clock in real time): a trained model of the project steers, a scripted stick nudges, takes
over and hands back, the takeover button takes over; every frame says who steered the step
that made it, a takeover is applied from the first step after its message, and the saved
drive is the model's drive tagged with the model's round, with the person's labels stored as
their completed pass (takeover corrections, nudges, approvals as 0) and the takeover spans as
interventions. Bad models and inputs are errors naming the field."""

from __future__ import annotations

import math
import shutil
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sqlalchemy import select

from backend.models import Correction, DatasetSnapshot, Drive, LabelingPass, Role, Round, TrainedModel
from backend.services.drive_parking import PARKING
from backseat.sim.camera import CameraParams
from tests.backend.test_car_rounds import _round_with_a_model, _sim_drive
from tests.backend.test_drive_sim import Socket, _close_code, _url
from tests.backend.test_drive_sim import short_countdown as short_countdown  # noqa: F401 - autouse
from tests.conftest import wait_until

pytestmark = pytest.mark.timeout(120)

MODEL_STEER = 0.02
"""The test model's steering everywhere (fraction of θ max): nearly straight, slightly right."""
THETA_MAX = 50.0
SEED = 10
"""A start on the easy track where the model's near-straight driving and the script's
takeover stay on the road for 90 steps (checked offline with DriveAlong)."""


@pytest.fixture(autouse=True)
def _end_parked_sessions(app):  # type: ignore[no-untyped-def]
    """Sessions a test's sockets left waiting for a reconnect end with the test, before its app."""
    yield
    PARKING.expire_all()


def constant_model(out: Path, steer: float = MODEL_STEER) -> Path:
    """An exported PilotNet (Trainer.export, what a job writes) that steers ``steer`` whatever
    it sees: its output layer's weights zeroed and its bias atanh(steer)."""
    import torch

    from backseat.datasets import FeedbackDataset, Preprocess
    from backseat.drive import Drive as CoreDrive
    from backseat.train import TrainConfig, Trainer

    rng = np.random.default_rng(0)
    n = 4
    d = CoreDrive(
        theta=np.zeros(n),
        t=np.arange(n) / 2.0,
        speed=np.ones(n),
        pose=np.zeros((n, 3)),
        frames=rng.integers(0, 256, (n, 120, 160, 3), dtype=np.uint8),
    )
    ds = FeedbackDataset.from_drives(
        [d], [np.ones(n)], preprocess=Preprocess(66, 200, crop_top=0.25), fps=None
    )
    trainer = Trainer(TrainConfig(loss="scalar", batch_size=4, epochs=1, threads=1), ds)
    head: Any = trainer.net.head  # type: ignore[union-attr]
    with torch.no_grad():
        head.out.weight.zero_()
        head.out.bias.fill_(math.atanh(steer))
    return trainer.export(out)


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
    return constant_model(tmp_path_factory.mktemp("along") / "model")


def _store(settings, key: str, artifact: Path) -> None:
    shutil.copytree(artifact, Path(settings.storage_url) / key)


def _model(db, settings, project_id: int, exported: Path, *, key: str = "models/along") -> int:
    _store(settings, key, exported)
    m = TrainedModel(project_id=project_id, name="pilot", artifact_key=key)
    db.add(m)
    db.commit()
    return m.id


def _run(s: Socket, script: list[tuple[int, dict[str, Any]]], stop_at: int) -> str:
    """Start, send each message once the stream shows frame k, pause at ``stop_at``; the
    state it stopped in (paused, or ended when the car left the road first)."""
    s.send(type="start")
    s.until("state", "running")
    todo = list(script)
    while True:
        m = s.next()
        if m["type"] == "state" and m["state"] == "ended":
            return "ended"
        if m["type"] != "frame":
            continue
        while todo and m["k"] >= todo[0][0]:
            s.send(**todo.pop(0)[1])
        if m["k"] >= stop_at:
            s.send(type="pause")
            return str(s.until("state", "paused")["state"])


def test_drive_along_takes_over_nudges_approves_and_saves_labels(admin, db, settings, tmp_path, exported):
    pid = admin.project_id
    _sim_drive(admin, tmp_path, "demo", 1)
    rd, model_id = _round_with_a_model(admin, db, {"labeler": "synthetic"})
    model = db.get(TrainedModel, model_id)
    model.artifact_key = "models/round-1"
    db.commit()
    _store(settings, "models/round-1", exported)
    # the person's takeover rule: hold 0.2 s = 4 steps; nudges stand for 20° at full stick
    r = admin.put(
        "/api/me/input-settings", json={"range_deg": 20.0, "takeover_threshold": 0.3, "takeover_hold_s": 0.2}
    )
    assert r.status_code == 200, r.text

    steer = lambda seq, value, button=False: {"type": "steer", "value": value, "seq": seq, "button": button}  # noqa: E731
    script = [
        (4, steer(1, 0.1)),  # a nudge: within the threshold, recorded, not applied
        (10, steer(2, 0.0)),  # at rest: approved
        (14, steer(3, 0.4)),  # past the threshold: the person steers at once
        (20, steer(4, 0.0)),  # let go: the person keeps the wheel for the hold, then the model
        (30, steer(5, 0.0, True)),  # the takeover button, stick at rest: the person steers straight
        (34, steer(6, 0.0)),
    ]
    with admin.websocket_connect(_url(pid, track="easy", seed=SEED, model_id=model_id)) as ws:
        s = Socket(ws)
        hello = s.next()
        assert hello["model"] == {"id": model_id, "name": model.name, "round": rd["number"]}
        assert hello["takeover"] == {"threshold": 0.3, "hold_s": 0.2, "nudge_range_deg": 20.0}
        first = s.until("frame")
        assert first["k"] == 0 and first["who"] is None  # no step made the first frame
        stopped = _run(s, script, stop_at=44)
        assert stopped == "paused", "the car left the road before the script ended"
        s.send(type="save", kind="optimal", name="")
        err = s.until("error")  # a drive-along is the model's drive, none of the paper's kinds
        assert err["status"] == 422 and err["details"][0]["field"] == "kind"
        s.until("state", "paused")
        s.send(type="save", name="along 1")
        saved = s.until("state", "saved")["drive"]
        frames = [f for f in s.frames if f["who"] is not None]

    # each frame says who steered the step that made it; step k made frame k + 1
    by_ack: dict[int, list[dict[str, Any]]] = {}
    for f in frames:
        by_ack.setdefault(f["ack"], []).append(f)
    assert all(f["model_theta"] == pytest.approx(MODEL_STEER, abs=1e-5) for f in frames)
    for f in by_ack[1]:  # nudging: the model steers, the nudge is the label
        assert f["who"] == "model" and f["applied_theta"] == f["model_theta"]
        assert f["correction_deg"] == pytest.approx(0.1 * 20.0)
    assert {f["who"] for f in by_ack[2]} == {"model"}
    assert all(f["correction_deg"] == 0.0 for f in by_ack[2])
    # the takeover is applied from the first step after the message arrived
    assert [f["who"] for f in by_ack[3]] == ["person"] * len(by_ack[3])
    for f in by_ack[3]:
        assert f["applied_theta"] == pytest.approx(0.4)
        assert f["correction_deg"] == pytest.approx((0.4 - MODEL_STEER) * THETA_MAX, abs=1e-3)
    # handed back after the hold: 4 more steps of the person's (resting) stick, then the model
    assert [f["who"] for f in by_ack[4]] == ["person"] * 4 + ["model"] * (len(by_ack[4]) - 4)
    assert {f["who"] for f in by_ack[5]} == {"person"}
    assert [f["applied_theta"] for f in by_ack[5]] == [0.0] * len(by_ack[5])

    # the saved drive: the model's drive of the round, with every step
    assert saved["name"] == "along 1"
    drive = admin.get(f"/api/drives/{saved['id']}").json()
    meta = drive["meta"]
    n = drive["n_frames"]
    assert meta["kind"] == "drive-along" and meta["driver"] == "drive-along" and meta["recorded_by"] == "root"
    assert (
        meta["driven_by"] == {"model_id": model_id, "round": rd["number"]} and drive["round"] == rd["number"]
    )
    who = ["person" if f["who"] == "person" else "model" for f in sorted(frames, key=lambda f: f["k"])][:n]
    assert len(who) == n
    person = np.array([w == "person" for w in who])
    edges = np.diff(np.concatenate([[0], person.astype(int), [0]]))
    spans = [
        [int(a), int(b)] for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True)
    ]
    assert meta["interventions"]["spans"] == spans and meta["interventions"]["count"] == 2
    assert meta["drive_along"]["takeovers"] == 2
    rows = admin.get(f"/api/drives/{drive['id']}/frames?count={n}").json()["items"]
    assert np.allclose([f["theta"] for f in rows], MODEL_STEER, atol=1e-5), "θ is the model's steering"
    round_row = db.scalar(select(Round).where(Round.project_id == pid, Round.number == rd["number"]))
    db.refresh(round_row)
    assert drive["id"] in round_row.drive_ids

    # the person's labels: one completed pass, one correction per driven frame
    passes = db.scalars(select(LabelingPass).where(LabelingPass.drive_id == drive["id"])).all()
    assert [(p.source, p.completed_at is not None) for p in passes] == [("drive-along", True)]
    assert passes[0].device["takeover_hold_s"] == 0.2
    c = dict(
        db.execute(
            select(Correction.frame_index, Correction.c_deg).where(Correction.pass_id == passes[0].id)
        ).all()
    )
    assert sorted(c) == list(range(n)), "a label for every frame driven, none beyond"
    expected = {f["k"] - 1: f["correction_deg"] for f in frames if f["k"] - 1 < n}
    assert c == pytest.approx(expected, abs=1e-3)
    labels = admin.get(f"/api/drives/{drive['id']}/labels").json()["annotators"]
    assert len(labels["root"]) == n


def test_a_model_no_round_trained_drives_along_untagged(admin, db, settings, exported):
    model_id = _model(db, settings, admin.project_id, exported)
    with admin.websocket_connect(_url(admin.project_id, seed=SEED, model_id=model_id)) as ws:
        s = Socket(ws)
        assert s.next()["model"]["round"] is None
        assert _run(s, [], stop_at=5) == "paused"
        s.send(type="save", name="")
        drive = s.until("state", "saved")["drive"]
        # the same frame messages are refused if malformed: the button is a boolean
        s.send(type="steer", value=0.1, seq=9, button="yes")
        assert s.until("error")["details"][0]["field"] == "button"
    assert drive["name"] == f"drive-along: pilot (easy #{SEED})"
    assert "driven_by" not in drive["meta"] and drive["round"] == 0
    assert drive["meta"]["interventions"]["count"] == 0  # the model drove every frame


def test_drive_along_errors_name_the_field(admin, login, db, settings, exported):
    pid = admin.project_id
    good = _model(db, settings, pid, exported)
    broken = TrainedModel(project_id=pid, name="gone", artifact_key="models/missing")
    db.add(broken)
    other_project = admin.post("/api/projects", json={"name": "Q"}).json()["id"]
    # a model trained on a Donkeycar's frames (its snapshot's drive recorded that camera)
    car = Drive(
        project_id=pid,
        name="tub",
        theta_max_deg=50.0,
        n_frames=1,
        meta={"camera": {**asdict(CameraParams()), "hfov_deg": 120.0}},
    )
    db.add(car)
    db.flush()
    snap = DatasetSnapshot(
        project_id=pid, name="car", status="ready", n_frames=1, params={"drive_ids": [car.id]}
    )
    db.add(snap)
    db.flush()
    _store(settings, "models/car", exported)
    car_model = TrainedModel(project_id=pid, name="car pilot", snapshot_id=snap.id, artifact_key="models/car")
    db.add(car_model)
    theirs = TrainedModel(project_id=other_project, name="theirs", artifact_key="models/along")
    db.add(theirs)
    db.commit()

    def error(**q: Any) -> tuple[int, dict[str, Any]]:
        return _close_code(admin, _url(pid, **q))

    code, err = error(model_id=10_000)
    assert code == 4422 and err["details"][0]["field"] == "query.model_id"
    code, err = error(model_id=theirs.id)  # readable to this admin, but another project's
    assert (
        code == 4422
        and err["details"][0]["field"] == "query.model_id"
        and "not a model of project" in err["message"]
    )
    code, err = error(model_id=broken.id)
    assert (
        code == 4422
        and err["details"][0]["field"] == "query.model_id"
        and "cannot be loaded" in err["message"]
    )
    code, err = error(model_id=car_model.id)
    assert code == 4422 and err["details"][0]["field"] == "query.model_id"
    assert "another camera" in err["message"] and "hfov_deg 120.0 (the simulator's 70.0)" in err["message"]
    code, err = error(model_id="x")
    assert code == 4422 and err["details"][0]["field"] == "query.model_id"
    code, err = error(round=1)
    assert code == 4422 and err["details"][0]["field"] == "query.round"
    code, err = error(model_id=good, round=3)  # the project has no round 3
    assert code == 4422 and err["details"][0]["field"] == "query.round"
    # the Drive page's rights: a viewer can read the model but not drive
    viewer = login("vic", Role.viewer)
    uid = next(u["id"] for u in admin.get("/api/users").json()["items"] if u["username"] == "vic")
    admin.put(f"/api/projects/{pid}/members", json={"user_id": uid, "role": "viewer"})
    assert viewer.get(f"/api/models/{good}").status_code == 200
    assert _close_code(viewer, _url(pid, model_id=good))[0] == 4403


def test_takeover_settings_are_validated_naming_the_field(admin):
    for field, bad in (("takeover_threshold", 0), ("takeover_threshold", 1.5), ("takeover_hold_s", -1)):
        r = admin.put("/api/me/input-settings", json={field: bad})
        assert r.status_code == 422, r.text
        assert r.json()["error"]["details"][0]["field"] == f"body.{field}"
    r = admin.put("/api/me/input-settings", json={"takeover_button": 40})
    assert r.status_code == 422 and r.json()["error"]["details"][0]["field"] == "body.takeover_button"
    body = {"takeover_threshold": 0.5, "takeover_hold_s": 1.0, "takeover_button": 4}
    assert admin.put("/api/me/input-settings", json=body).status_code == 200
    got = admin.get("/api/me/input-settings").json()
    assert {k: got[k] for k in body} == body


def _drive_then_drop(s: Socket, *, takeover_at: int, drop_at: int) -> tuple[str, int]:
    """Start, take over at frame ``takeover_at``; the connection goes away once frame
    ``drop_at`` is shown. The session's token and the last frame seen."""
    hello = s.next()
    s.until("state", "ready")
    s.send(type="start")
    s.until("state", "running")
    while s.until("frame")["k"] < takeover_at:  # the model drives a little
        pass
    s.send(type="steer", value=0.5, seq=1)  # the person takes over, then the tab closes
    while (m := s.next())["type"] != "state" and not (m["type"] == "frame" and m["k"] >= drop_at):
        pass
    assert m["type"] == "frame", m
    return str(hello["session"]), int(m["k"])


def test_a_dropped_drive_along_resumes_where_it_was_for_its_driver_alone(
    admin, login, db, settings, exported, monkeypatch
):
    monkeypatch.setattr(settings, "drive_resume_s", 30.0)
    pid = admin.project_id
    model_id = _model(db, settings, pid, exported)
    url = _url(pid, seed=SEED, model_id=model_id)
    with admin.websocket_connect(url) as ws:
        token, last = _drive_then_drop(Socket(ws), takeover_at=3, drop_at=10)
    # the session waits for its driver: nothing saved yet
    assert admin.get(f"/api/projects/{pid}/drives").json()["items"] == []

    # one person drives a session: another admin of the project, a viewer, a wrong token
    other = login("bob", Role.admin)
    viewer = login("vic", Role.viewer)
    uid = next(u["id"] for u in admin.get("/api/users").json()["items"] if u["username"] == "vic")
    admin.put(f"/api/projects/{pid}/members", json={"user_id": uid, "role": "viewer"})
    code, err = _close_code(other, f"{url}&session={token}")
    assert (
        code == 4403
        and "another person's" in err["message"]
        and err["details"][0]["field"] == "query.session"
    )
    assert _close_code(viewer, f"{url}&session={token}")[0] == 4403
    assert _close_code(admin, f"{url}&session=nope")[0] == 4404

    # its driver reconnects: the same simulator state and records, paused where it stopped
    with admin.websocket_connect(f"{url}&session={token}") as ws:
        s = Socket(ws)
        hello = s.next()
        assert hello["resumed"] is True and hello["session"] == token
        frame = s.until("frame")
        stopped = s.until("state")
        assert stopped["state"] == "paused" and frame["k"] == stopped["n_frames"] >= last
        assert frame["who"] == "person", "the frame it stopped on, made by the person's takeover"
        # the same person in a second connection meanwhile: refused, this one goes on
        assert _close_code(admin, f"{url}&session={token}")[0] == 4409
        s.send(type="resume")  # the stick is at rest after the drop: the model steers again
        s.until("state", "running")
        while (f := s.until("frame"))["k"] < frame["k"] + 20:
            assert f["k"] > frame["k"], "it goes on from the frame it stopped on"
        s.send(type="pause")
        n = s.until("state", "paused")["n_frames"]
        s.send(type="save", name="resumed")
        drive = s.until("state", "saved")["drive"]

    (listed,) = admin.get(f"/api/projects/{pid}/drives").json()["items"]  # one drive, not two
    assert listed["id"] == drive["id"] and drive["n_frames"] == n > frame["k"]
    meta = admin.get(f"/api/drives/{drive['id']}").json()["meta"]
    assert meta["interventions"]["count"] == 1  # the takeover before the drop, in the same drive
    (a, b) = meta["interventions"]["spans"][0]
    assert 3 <= a < last and frame["k"] <= b < n, "the person steered up to the drop, then the model"
    labels = admin.get(f"/api/drives/{drive['id']}/labels").json()["annotators"]["root"]
    assert len(labels) == n


def test_a_drive_along_whose_connection_closes_unsaved_is_kept_when_not_resumed(
    admin, db, settings, exported, monkeypatch
):
    monkeypatch.setattr(settings, "drive_resume_s", 0.5)
    model_id = _model(db, settings, admin.project_id, exported)
    url = _url(admin.project_id, seed=SEED, model_id=model_id)
    with admin.websocket_connect(url) as ws:
        token, _ = _drive_then_drop(Socket(ws), takeover_at=3, drop_at=8)
    # nobody reconnected in time: the drive and the person's labels are kept
    items = wait_until(lambda: admin.get(f"/api/projects/{admin.project_id}/drives").json()["items"])
    (drive,) = items
    assert drive["name"].endswith("(kept when the connection closed)") and drive["n_frames"] >= 2
    assert drive["meta"]["interventions"]["count"] == 1
    labels = admin.get(f"/api/drives/{drive['id']}/labels").json()["annotators"]["root"]
    assert len(labels) == drive["n_frames"]
    code, err = _close_code(admin, f"{url}&session={token}")  # too late to resume
    assert code == 4404 and "time ran out" in err["message"]
