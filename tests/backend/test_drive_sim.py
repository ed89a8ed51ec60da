"""Driving the built-in simulator over the Drive page's WebSocket with a real client (the
app's own ASGI stack through Starlette's test client, the server's clock in real time),
saving the drive through the ingest path, and reading it back like any drive."""

from __future__ import annotations

import json
import struct
from typing import Any

import numpy as np
import pytest
from starlette.websockets import WebSocketDisconnect

from backend.api.routes import drive_sim
from backend.models import Role
from backseat.sim.env import FPS

pytestmark = pytest.mark.timeout(60)  # a protocol bug shows as a hang on receive


@pytest.fixture(autouse=True)
def short_countdown(monkeypatch: pytest.MonkeyPatch) -> None:
    # the countdown is real seconds on the server's clock; one keeps the tests short
    monkeypatch.setattr(drive_sim, "COUNTDOWN_S", 1)


class Socket:
    """The browser's side of the protocol: JSON text messages and binary frames."""

    def __init__(self, ws: Any) -> None:
        self.ws = ws
        self.frames: list[dict[str, Any]] = []

    def send(self, **msg: Any) -> None:
        self.ws.send_text(json.dumps(msg))

    def next(self) -> dict[str, Any]:
        """The next message; frames come back as their header with ``jpeg`` bytes."""
        m = self.ws.receive()
        if m.get("bytes") is not None:
            raw = m["bytes"]
            (n,) = struct.unpack(">I", raw[:4])
            head = json.loads(raw[4 : 4 + n])
            head["jpeg"] = raw[4 + n :]
            head["type"] = "frame"
            self.frames.append(head)
            return head
        if m["type"] == "websocket.close":
            raise WebSocketDisconnect(m.get("code", 1000))
        return json.loads(m["text"])

    def until(self, type_: str, state: str | None = None, *, limit: int = 10_000) -> dict[str, Any]:
        for _ in range(limit):
            m = self.next()
            if m["type"] == "error" and type_ != "error":
                raise AssertionError(m)
            if m["type"] == type_ and (state is None or m.get("state") == state):
                return m
        raise AssertionError(f"no {type_} {state}")


def _url(pid: int, **q: Any) -> str:
    query = "&".join(f"{k}={v}" for k, v in q.items())
    # wss: the session cookie is Secure, and a browser sends it only over TLS
    return f"wss://testserver/api/projects/{pid}/sim-drive" + (f"?{query}" if query else "")


def test_drive_pause_and_save_a_drive_that_follows_the_stick(admin):
    pid = admin.project_id
    options = admin.get("/api/sim-drive/options").json()
    assert options["fps"] == FPS and "swerve-left" in {k["id"] for k in options["kinds"]}
    with admin.websocket_connect(_url(pid, track="easy", seed=7)) as ws:
        s = Socket(ws)
        hello = s.next()
        assert hello["type"] == "hello" and (hello["track"], hello["seed"]) == ("easy", 7)
        first = s.next()
        assert first["type"] == "frame" and first["k"] == 0 and first["jpeg"][:2] == b"\xff\xd8"
        assert s.until("state")["state"] == "ready"
        s.send(type="steer", value=-0.4, seq=1)
        s.send(type="start")
        assert s.until("state", "countdown")["count"] == 1
        s.until("state", "running")
        # hold left for 15 frames, then right for 15
        while s.until("frame")["k"] < 15:
            pass
        s.send(type="steer", value=0.4, seq=2)
        while True:
            m = s.next()
            if m["type"] == "state" and m["state"] == "ended":
                stopped = "ended"  # left the road before 30 frames: saved all the same
                break
            if m["type"] == "frame" and m["k"] >= 30:
                s.send(type="pause")
                stopped = s.until("state", "paused")["state"]
                break
        shown = [f["k"] for f in s.frames]
        assert shown == list(range(len(shown))), "every step is streamed in order"
        acks = [f["ack"] for f in s.frames]
        assert acks == sorted(acks) and acks[-1] == 2

        s.send(type="save", kind="bogus", name="")
        err = s.until("error")
        assert err["status"] == 422 and err["details"][0]["field"] == "kind"
        s.until("state", stopped)
        assert admin.get(f"/api/projects/{pid}/drives").json()["items"] == []  # nothing half-saved

        s.send(type="save", kind="swerve-left", name="my first drive")
        s.until("state", "saving")
        saved = s.until("state", "saved")
        drive = saved["drive"]
        s.send(type="save", kind="swerve-left", name="again")
        assert s.until("error")["status"] == 409  # one recording, one drive

    # the drive is a drive of the project, in the core format, with every step
    assert [d["id"] for d in admin.get(f"/api/projects/{pid}/drives").json()["items"]] == [drive["id"]]
    assert drive["name"] == "my first drive"
    meta = drive["meta"]
    assert (meta["kind"], meta["track"], meta["track_seed"], meta["seed"]) == ("swerve-left", "easy", 7, 7)
    assert meta["recorded_by"] == "root" and meta["driver"] == "human"
    n = drive["n_frames"]
    assert n == saved["n_frames"] >= 16
    # frames the server stepped are the drive's frames: the last one shown was never driven on
    assert s.frames[-1]["k"] == n
    frames = admin.get(f"/api/drives/{drive['id']}/frames").json()["items"]
    assert [f["index"] for f in frames] == list(range(n))
    t = np.array([f["t"] for f in frames])
    assert len(t) == n and np.allclose(np.diff(t), 1 / FPS), "0 dropped frames at the simulator's rate"
    theta = np.array([f["theta"] for f in frames])
    # the steering follows the stick (rate limit and actuator lag: a few frames behind)
    assert theta[12:16].mean() < -0.2
    assert theta[-1] > 0.1 and theta[-1] - theta[15] > 0.3
    assert np.allclose(theta[: n - 1], [f["theta"] for f in s.frames[1:n]], atol=1e-5)
    chunk = admin.get(f"/api/drives/{drive['id']}/chunks/0")
    assert chunk.status_code == 200 and chunk.content[:2] == b"\xff\xd8"
    # labelable like any drive, by the synthetic backseat driver too: the meta names its track
    r = admin.post(f"/api/drives/{drive['id']}/synthetic-labels")
    assert r.status_code == 201, r.text
    labels = admin.get(f"/api/drives/{drive['id']}/labels").json()["annotators"]
    assert len(labels["synthetic:synthetic-0"]) == n


def test_leaving_the_road_ends_and_restart_starts_over(admin):
    with admin.websocket_connect(_url(admin.project_id, track="easy", seed=3)) as ws:
        s = Socket(ws)
        s.until("state", "ready")
        s.send(type="steer", value=0.35, seq=1)
        s.send(type="start")
        ended = s.until("state", "ended")
        assert ended["reason"] == "off_road" and ended["n_frames"] > 0
        s.send(type="resume")
        assert s.until("error")["status"] == 409  # an ended attempt cannot go on
        s.frames.clear()
        s.send(type="restart")
        assert s.until("frame")["k"] == 0
        s.until("state", "countdown")
        s.until("state", "running")
        assert s.until("frame")["k"] == 1


def _close_code(client: Any, url: str, **kw: Any) -> tuple[int, dict[str, Any]]:
    with client.websocket_connect(url, **kw) as ws:
        s = Socket(ws)
        err = s.next()
        with pytest.raises(WebSocketDisconnect) as closed:
            s.next()
    return closed.value.code, err


def test_who_may_drive(admin, login, client, db):
    pid = admin.project_id
    ann, viewer, outsider = login("ann", Role.annotator), login("vic", Role.viewer), login("out")
    for name, role in (("ann", "annotator"), ("vic", "viewer")):
        uid = next(u["id"] for u in admin.get("/api/users").json()["items"] if u["username"] == name)
        admin.put(f"/api/projects/{pid}/members", json={"user_id": uid, "role": role})
    url = _url(pid)
    assert _close_code(viewer, url)[0] == 4403
    assert _close_code(ann, url)[0] == 4403  # uploading drives is the project admin's right
    assert _close_code(outsider, url)[0] == 4404
    assert _close_code(client, url)[0] == 4401
    code, err = _close_code(admin, _url(pid, track="moon"))
    assert code == 4422 and err["details"][0]["field"] == "query.track"
    code, err = _close_code(admin, _url(pid, seed="x"))
    assert code == 4422 and err["details"][0]["field"] == "query.seed"
    # a page on another site cannot drive with the admin's cookie
    assert _close_code(admin, url, headers={"Origin": "https://evil.example"})[0] == 4403
    # a script drives with an API token (the same credential check as every route)
    token = admin.post("/api/tokens", json={"name": "bench"}).json()["token"]
    with client.websocket_connect(url, headers={"Authorization": f"Bearer {token}"}) as ws:
        assert Socket(ws).next()["type"] == "hello"
    assert _close_code(client, url, headers={"Authorization": "Bearer nope"})[0] == 4401
