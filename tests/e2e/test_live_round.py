"""A live round on the seeded Demo project in real Chromium, the real server and its Celery
worker, with a fake gamepad (an init script overriding ``Navigator.prototype.getGamepads``):
a global admin who is not a member of the Demo starts round 1 from the Rounds page, live,
driven along by themselves; once its smoke-sized model is trained and evaluated the queue
offers "Drive along with model N"; on the Drive page the model steers, the stick takes the
wheel twice (past the threshold, then released), the recording ends with the task's minutes and
is saved. Through the API the stored drive says who steered each frame (two takeover spans)
and carries the person's correction c = (θ_person − θ_model)·θ_max on the takeover frames and
approvals (0) elsewhere; the round is done with it, and round 2 trains on it and is charted.
While round 2 trains, a drive-along with round 1's model loses its socket (closed under the
page, as a network would): the page reconnects to the same session, paused on the frame it
stopped on, drives on and saves one drive with all of it.

The Demo is seeded here as ``backseat setup`` seeds it, with shorter drives (smoke-sized:
the model's quality is not what this checks)."""

from __future__ import annotations

import re
import subprocess
import sys
from typing import Any

import numpy as np
import pytest
from playwright.sync_api import expect

from tests.conftest import ROOT
from tests.e2e.conftest import server_env
from tests.e2e.test_labeling import FAKE_GAMEPAD, Api, log_in

pytestmark = [pytest.mark.browser, pytest.mark.timeout(900)]

THRESHOLD = 0.05
TAKEOVER = -0.1
"""The stick past the threshold: the person steers a little left (5°), as the task's track
(paper-like #473188, the seed of round 1's first task) bends; the model, nearly straight, leaves
the road after about 2.2 s on its own (checked offline with LiveDrive for a wide range of
takeover timings: the car lasts 2.1 s at least, enough for the task's minutes)."""
INPUT = {
    "device": "gamepad",
    "axis": 1,
    "invert": False,
    "dead_zone": 0.0,
    "gain": 1.0,
    "range_deg": 22.0,
    "takeover_threshold": THRESHOLD,
    "takeover_hold_s": 0.0,  # handed back at once: the two takeovers fit in the task's minutes
}
MINUTES = 0.05
"""The task: 3 s of driving along; it is complete within drive_along_tasks.SLACK_S (1 s) of that."""
SEED_DEMO = (
    "from backend.db import write_session\n"
    "from backend.services.setup import seed_demo\n"
    "with write_session() as db:\n"
    "    seed_demo(db, seconds=6.0, tracks_per_kind=1)\n"
)


TRACK_SOCKETS = """
(() => {
  const Native = window.WebSocket;
  window.__sockets = [];
  window.WebSocket = class extends Native {
    constructor(...args) { super(...args); window.__sockets.push(this); }
  };
})();
"""
"""Keeps the page's sockets, so that the test can drop the drive's connection as a network would."""


def set_axis(page: Any, v: float) -> None:
    page.evaluate("v => { window.__fakePad.axes[1] = v; }", v)


def demo_project(api: Api, live_server: Any, frontend_dist: Any) -> int:
    env = server_env(live_server.data_dir, frontend_dist)
    subprocess.run([sys.executable, "-c", SEED_DEMO], cwd=ROOT, env=env, check=True, capture_output=True)
    (pid,) = [p["id"] for p in api.call("GET", "/api/projects")["items"] if p["name"] == "Demo"]
    return int(pid)


def test_a_live_round_driven_along_with_a_gamepad_trains_the_next_model(
    page: Any, live_server: Any, frontend_dist: Any
) -> None:
    url = live_server.url
    page.add_init_script(FAKE_GAMEPAD)
    page.add_init_script(TRACK_SOCKETS)
    log_in(page, live_server)
    api = Api(page, url)
    pid = demo_project(api, live_server, frontend_dist)
    me = api.call("GET", "/api/auth/me")
    # seeding made every account a member; a global admin drives along without being one
    gone = page.request.delete(f"{url}/api/projects/{pid}/members/{me['id']}", headers=api._headers())
    assert gone.status == 204, gone.text()
    api.call("PUT", "/api/me/input-settings", INPUT)
    api.call(
        "PUT",
        "/api/me/settings",
        {"settings": {"labeling": {"calibration": {"min": -1, "center": 0, "max": 1}}}},
    )

    # Start round 1, live, driven along by the admin themselves
    page.goto(f"{url}/rounds?project={pid}")
    form = page.get_by_role("form", name="Start next round")
    expect(form.get_by_role("heading")).to_have_text("Start round 1")
    form.get_by_label("Preset").select_option("smoke")
    form.get_by_label("Live: drive along with the model and take over").check()
    form.get_by_label("Minutes each").fill(str(MINUTES))
    form.get_by_label(live_server.username, exact=True).check()
    form.get_by_label("Also train on the synthetic driver's labels").check()  # the Demo's round 0
    form.get_by_label("Also train behavioral cloning on the same data").uncheck()
    form.get_by_role("button", name="Start next round").click()
    rounds = page.get_by_role("table", name="Rounds")
    expect(rounds.get_by_role("row", name=re.compile(r"^1 "))).to_contain_text(
        "waiting for 1 of 1", timeout=300_000
    )

    # the queue offers the task; it opens the Drive page preset with the model, track and seed
    page.goto(f"{url}/label")
    link = page.get_by_role("table", name="Your drive-along tasks").get_by_role(
        "link", name=re.compile(r"Drive along with model \d+")
    )
    expect(link).to_contain_text(f"{MINUTES} minutes")
    link.click()
    expect(page.get_by_role("note", name="Drive-along task")).to_contain_text(f"{MINUTES} minutes")
    page.get_by_role("form", name="Choose a track").get_by_role("button", name="Drive along").click()
    page.get_by_role("button", name="Start driving").click()
    state, who = page.get_by_label("Drive state"), page.get_by_label("Who steers")
    expect(state).to_have_text("running", timeout=15_000)
    expect(who).to_have_text("Model")
    for _ in range(2):  # take the wheel, then hand it back; each waits for the frame that says so
        set_axis(page, TAKEOVER)
        expect(who).to_have_text("You")
        set_axis(page, 0.0)
        expect(who).to_have_text("Model")
    # the recording ends when the task has its minutes
    expect(state).to_have_text("ended", timeout=30_000)
    page.get_by_role("form", name="Save the drive").get_by_role("button", name="Save drive").click()
    expect(page.get_by_label("Saved drive")).to_contain_text("with your labels", timeout=30_000)
    drive_id = int(re.search(r"#(\d+)", page.get_by_label("Saved drive").inner_text()).group(1))  # type: ignore[union-attr]

    # the stored drive: who steered each frame, and c on the takeover frames
    drive = api.call("GET", f"/api/drives/{drive_id}")
    n, meta = drive["n_frames"], drive["meta"]
    spans = meta["interventions"]["spans"]
    assert len(spans) == 2 and meta["interventions"]["count"] == 2, meta["interventions"]
    assert meta["drive_along"]["takeovers"] == 2
    theta = np.array(
        [f["theta"] for f in api.call("GET", f"/api/drives/{drive_id}/frames?count={n}")["items"]]
    )
    applied = np.array(meta["drive_along"]["applied_theta"])
    c = np.array(api.call("GET", f"/api/drives/{drive_id}/labels")["annotators"][live_server.username])
    person = np.zeros(n, bool)
    for a, b in spans:
        person[a:b] = True
    assert np.allclose(applied[person], TAKEOVER), "the person's stick steered the takeover frames"
    assert np.allclose(c[person], (TAKEOVER - theta[person]) * drive["theta_max_deg"], atol=1e-2)
    assert np.allclose(applied[~person], theta[~person], atol=1e-4), "the model steered the rest"
    assert np.all(np.abs(c[~person]) < 1e-6), "frames let be are approvals (c = 0)"

    # the round is done with the drive-along; round 2 trains on it and the chart shows its model
    page.goto(f"{url}/rounds?project={pid}")
    row1 = rounds.get_by_role("row", name=re.compile(r"^1 "))
    expect(row1).to_contain_text("1 drive-along (", timeout=30_000)
    (rd1,) = api.call("GET", f"/api/projects/{pid}/rounds")["items"]
    assert rd1["status"] == "succeeded" and drive_id in rd1["drive_ids"], rd1
    expect(form.get_by_role("heading")).to_have_text("Start round 2")
    form.get_by_label("Preset").select_option("smoke")
    form.get_by_label("Rollouts").fill("1")
    form.get_by_label("At most (minutes in all)").fill("0.1")
    form.get_by_label("Also train behavioral cloning on the same data").uncheck()
    form.get_by_role("button", name="Start next round").click()
    expect(rounds.get_by_role("row", name=re.compile(r"^2 "))).to_be_visible()

    # meanwhile, a drive-along whose socket drops: the page reconnects to the same session
    model_id = rd1["model"]["model_id"]
    page.goto(f"{url}/drive?project={pid}&model={model_id}&track=easy&seed=10")
    page.get_by_role("form", name="Choose a track").get_by_role("button", name="Drive along").click()
    page.get_by_role("button", name="Start driving").click()
    frame = page.get_by_label("Frame", exact=True)
    expect(state).to_have_text("running", timeout=15_000)
    expect(frame).to_have_text(re.compile(r"^([1-9]\d+)$"))  # 10 frames or more
    page.evaluate("() => window.__sockets.at(-1).close()")
    notice = page.get_by_role("status", name="Connection")
    expect(notice).to_contain_text("Reconnected", timeout=15_000)
    expect(state).to_have_text("paused")
    before = int(frame.inner_text())
    assert before >= 10, "the frame it stopped on, not a new drive's first"
    page.keyboard.press("Space")  # resume where it was
    expect(state).to_have_text("running", timeout=15_000)
    expect(frame).not_to_have_text(str(before))
    page.keyboard.press("Space")
    expect(state).to_have_text(re.compile("paused|ended"))
    page.get_by_role("form", name="Save the drive").get_by_role("button", name="Save drive").click()
    expect(page.get_by_label("Saved drive")).to_contain_text("with your labels", timeout=30_000)
    along = [d for d in api.call("GET", f"/api/projects/{pid}/drives")["items"] if "easy #10" in d["name"]]
    assert len(along) == 1 and along[0]["n_frames"] > before, along  # one drive, all of it

    page.goto(f"{url}/rounds?project={pid}")
    chart = page.get_by_text(re.compile(r"trained on \(rounds 1, 2\)"))
    expect(chart).to_be_visible(timeout=300_000)
    rd2 = next(r for r in api.call("GET", f"/api/projects/{pid}/rounds")["items"] if r["number"] == 2)
    snap = api.call("GET", f"/api/datasets/{rd2['snapshot_id']}")
    assert drive_id in snap["params"]["drive_ids"], "round 2 trained on the drive-along"
    if rd2["status"] == "running":  # its rollouts are not what this checks; the worker is shared
        api.call("POST", f"/api/rounds/{rd2['id']}/cancel")
