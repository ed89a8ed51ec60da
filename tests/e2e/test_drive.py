"""The Drive page in real Chromium against the real server: an admin drives the built-in
simulator with a fake gamepad (an init script overriding ``Navigator.prototype.getGamepads``)
through the labeling input settings, pauses, saves, and the saved drive's steering follows
the stick; then it plays in the labeling app like any drive."""

from __future__ import annotations

import re
import time
from typing import Any

import numpy as np
import pytest
from playwright.sync_api import expect

from tests.e2e.test_labeling import FAKE_GAMEPAD, Api, log_in, mapped_deg

pytestmark = pytest.mark.browser

# inverted, with a dead zone and gain: the page must map the stick as labeling does
INPUT = {"device": "gamepad", "axis": 1, "invert": True, "dead_zone": 0.1, "gain": 1.5, "range_deg": 22.0}
RAW = 0.15  # the stick's deflection, alternating sides every second (a gentle swerve)
SEGMENT_S = 1.0
SEED = 30  # a start on the easy track that such a swerve stays on for several seconds


def stick(raw: float) -> float:
    """The steering (fraction of θ max) the page sends for a raw axis value."""
    return mapped_deg(raw, INPUT) / INPUT["range_deg"]


def set_axis(page: Any, v: float) -> None:
    page.evaluate("v => { window.__fakePad.axes[1] = v; }", v)


def test_drive_with_a_gamepad_and_save_a_labelable_drive(
    page: Any, live_server: Any, screenshot: Any
) -> None:
    page.add_init_script(FAKE_GAMEPAD)
    log_in(page, live_server)
    api = Api(page, live_server.url)
    pid = api.call("POST", "/api/projects", {"name": "Driven"})["id"]
    api.call("PUT", "/api/me/input-settings", INPUT)
    api.call(
        "PUT",
        "/api/me/settings",
        {"settings": {"labeling": {"calibration": {"min": -1, "center": 0, "max": 1}}}},
    )

    page.goto(f"{live_server.url}/drive?project={pid}")
    setup = page.get_by_role("form", name="Choose a track")
    setup.get_by_label("Track").select_option("easy")
    setup.get_by_label("Seed").fill(str(SEED))
    setup.get_by_label("Kind").select_option("swerve-left")
    setup.get_by_role("button", name="Drive").click()

    set_axis(page, RAW)
    page.get_by_role("button", name="Start driving").click()
    expect(page.get_by_label("Countdown")).to_be_visible()
    state = page.get_by_label("Drive state")
    expect(state).to_have_text("running", timeout=10_000)
    started = time.monotonic()
    schedule = []  # (seconds after the start, raw value held from then on)
    for k in range(6):
        raw = RAW if k % 2 == 0 else -RAW
        set_axis(page, raw)
        schedule.append((time.monotonic() - started, raw))
        time.sleep(SEGMENT_S)
        if state.inner_text() == "ended":
            break
    if state.inner_text() == "running":
        page.keyboard.press("Space")
        expect(state).to_have_text("paused")
    screenshot(page, "drive")
    p95 = page.evaluate("() => window.__backseatDrive.percentile(95)")
    assert p95 is not None

    form = page.get_by_role("form", name="Save the drive")
    expect(form.get_by_label("Kind")).to_have_value("swerve-left")
    form.get_by_label("Name").fill("e2e swerve")
    form.get_by_role("button", name="Save drive").click()
    saved = page.get_by_label("Saved drive")
    expect(saved).to_contain_text("e2e swerve", timeout=30_000)

    drives = api.call("GET", f"/api/projects/{pid}/drives")["items"]
    assert [d["name"] for d in drives] == ["e2e swerve"]
    drive = drives[0]
    meta = drive["meta"]
    assert (meta["kind"], meta["track"], meta["track_seed"]) == ("swerve-left", "easy", SEED)
    n = drive["n_frames"]
    assert n >= 2 * SEGMENT_S * 20, f"only {n} frames: the car left the road at once"
    frames = api.call("GET", f"/api/drives/{drive['id']}/frames?count={n}")["items"]
    t = np.array([f["t"] for f in frames])
    theta = np.array([f["theta"] for f in frames])
    assert np.allclose(np.diff(t), 0.05), "every simulator step is a frame"
    # Each held stick value: over the second half of its second (past the latency, the
    # actuator lag and the steering rate limit) the wheels steer what the mapped stick says.
    checked = 0
    for (t0, raw), (t1, _) in zip(schedule, schedule[1:], strict=False):
        sel = (t >= t0 + 0.5 * (t1 - t0)) & (t < t1 - 0.1)
        if sel.sum() < 5:
            continue
        assert abs(theta[sel].mean() - stick(raw)) < 0.04, (raw, stick(raw), theta[sel].round(3))
        checked += 1
    assert checked >= 1
    assert stick(RAW) < 0  # inverted: the check above saw the settings applied

    # the drive plays in the labeling app like any other
    page.get_by_role("link", name="Label it").click()
    expect(page.get_by_label("Current frame")).to_have_text("0", timeout=15_000)

    # the synthetic backseat driver labels it from the drive list, and shows as synthetic
    page.goto(f"{live_server.url}/drives?project={pid}")
    page.get_by_role("button", name="Synthetic labels for e2e swerve").click()
    expect(
        page.get_by_role("status").filter(has_text="labeled by the synthetic backseat driver")
    ).to_be_visible()
    labels = api.call("GET", f"/api/drives/{drive['id']}/labels")["annotators"]
    assert len(labels["synthetic:synthetic-0"]) == n
    page.goto(f"{live_server.url}/dashboard?project={pid}")
    row = (
        page.get_by_role("table", name="Annotators")
        .get_by_role("row")
        .filter(has_text="synthetic:synthetic-0")
    )
    expect(row.get_by_text("synthetic", exact=True)).to_be_visible()


# ---- drive-along ---------------------------------------------------------------------------
ALONG_SEED = 16  # a start on the easy track where the test model's near-straight driving lasts
# The fake gamepad gets buttons, and while `window.__follow` is set its stick steers toward the
# road from the last frame the page drew (as the latency bench's driver): the person driving.
ALONG_DRIVER = """
(() => {
  const pad = window.__fakePad;
  pad.buttons = Array(16).fill(false);
  window.__follow = false;
  const base = Navigator.prototype.getGamepads;
  Navigator.prototype.getGamepads = function () {
    const s = window.__backseatDrive, h = s && s.last;
    const v = window.__follow && h ? -0.15 * h.lateral + 1.5 * h.heading_error : 0;
    pad.axes[0] = Math.max(-1, Math.min(1, v));
    const pads = base.call(this);
    if (pads[0]) pads[0].buttons = pad.buttons.map((p) => ({ pressed: p, touched: p, value: p ? 1 : 0 }));
    return pads;
  };
})();
"""


def add_model(server: Any, project_id: int, name: str) -> int:
    """A model of the project as a training job registers one (its export in the server's
    storage, its row in the database): one that steers straight ahead whatever it sees
    (tests/backend/test_drive_along.py), so the person's takeovers are what keeps it going."""
    import shutil

    from sqlalchemy import create_engine
    from sqlalchemy.orm import Session

    from backend.models import TrainedModel
    from tests.backend.test_drive_along import constant_model

    key = f"models/e2e-{name}"
    artifact = constant_model(server.data_dir / "export" / name, steer=0.0)
    shutil.copytree(artifact, server.data_dir / "storage" / key)
    engine = create_engine(f"sqlite:///{server.data_dir / 'db.sqlite'}")
    try:
        with Session(engine) as db:
            row = TrainedModel(project_id=project_id, name=name, artifact_key=key)
            db.add(row)
            db.commit()
            return int(row.id)
    finally:
        engine.dispose()


def take_the_wheel(page: Any, *, hold: Any, release: Any, seconds: float) -> None:
    """Take over (``hold``), steer toward the road for ``seconds``, let go (``release``);
    the page says who steers from the frames the server sent."""
    who = page.get_by_label("Who steers")
    hold()  # first, so that the stick never nudges before the takeover
    page.evaluate("() => { window.__follow = true; }")
    expect(who).to_have_text("You", timeout=5_000)
    time.sleep(seconds)
    page.evaluate("() => { window.__follow = false; }")
    release()
    expect(who).to_have_text("Model", timeout=5_000)


def test_drive_along_take_over_twice_save_and_see_it_on_the_timeline(
    page: Any, live_server: Any, screenshot: Any
) -> None:
    page.add_init_script(FAKE_GAMEPAD)
    page.add_init_script(ALONG_DRIVER)
    log_in(page, live_server)
    api = Api(page, live_server.url)
    pid = api.call("POST", "/api/projects", {"name": "Along"})["id"]
    model_id = add_model(live_server, pid, "straight")
    api.call("PUT", "/api/me/input-settings", {"axis": 0, "dead_zone": 0.0, "takeover_hold_s": 0.3})

    page.goto(f"{live_server.url}/drive?project={pid}")
    setup = page.get_by_role("form", name="Choose a track")
    setup.get_by_label("Driver").select_option(label=f"Drive along with straight (#{model_id})")
    setup.get_by_label("Track").select_option("easy")
    setup.get_by_label("Seed").fill(str(ALONG_SEED))
    setup.get_by_role("button", name="Drive along").click()

    # the takeover button (button 5, the default) moved to 2 in the input settings, in the UI
    page.get_by_role("button", name="Input settings").click()
    page.get_by_label("Takeover button").fill("2")
    page.get_by_role("button", name="Save settings").click()
    expect(page.get_by_role("dialog")).to_be_hidden()
    assert api.call("GET", "/api/me/input-settings")["takeover_button"] == 2

    page.get_by_role("button", name="Start driving").click()
    state = page.get_by_label("Drive state")
    expect(state).to_have_text("running", timeout=10_000)
    expect(page.get_by_label("Who steers")).to_have_text("Model")
    time.sleep(0.5)

    def button(held: bool) -> None:
        page.evaluate("v => { window.__fakePad.buttons[2] = v; }", held)

    take_the_wheel(page, hold=lambda: button(True), release=lambda: button(False), seconds=1.0)
    time.sleep(0.4)
    take_the_wheel(
        page, hold=lambda: page.keyboard.down("Shift"), release=lambda: page.keyboard.up("Shift"), seconds=1.0
    )
    screenshot(page, "drive-along")
    if state.inner_text() == "running":
        page.keyboard.press("Space")
        # paused, or ended: the model may leave the road in between (saved all the same)
        expect(state).to_have_text(re.compile("paused|ended"))
    takeover_p95 = page.evaluate(
        "() => window.__backseatDrive.percentile(95, window.__backseatDrive.takeoverLatencies)"
    )
    assert takeover_p95 is not None, "both takeovers were timed to the first frame the person steered"

    form = page.get_by_role("form", name="Save the drive")
    expect(form.get_by_label("Kind")).to_have_count(0)  # the model drove: none of the paper's kinds
    form.get_by_role("button", name="Save drive").click()
    saved = page.get_by_label("Saved drive")
    expect(saved).to_contain_text("with your labels", timeout=30_000)

    drive = api.call("GET", f"/api/projects/{pid}/drives")["items"][0]
    meta = drive["meta"]
    assert meta["kind"] == "drive-along" and meta["pilot"] == {"model_id": model_id}
    assert meta["interventions"]["count"] == 2, meta["interventions"]
    n = drive["n_frames"]
    labels = api.call("GET", f"/api/drives/{drive['id']}/labels")["annotators"][live_server.username]
    assert len(labels) == n
    (a, b), (c, d) = meta["interventions"]["spans"]
    assert any(abs(x) > 0 for x in labels[a:b] + labels[c:d]), "takeover frames carry the person's c"
    assert all(x == 0 for x in labels[:a]), "the frames watched before the takeover are approved"

    # the labeling timeline shows who was steering
    page.get_by_role("link", name="Label it").click()
    expect(page.get_by_label("Current frame")).to_have_text("0", timeout=15_000)
    expect(page.get_by_label("Interventions: 2 takeovers from the pilot")).to_be_visible()
    screenshot(page, "drive-along-timeline")
