"""The Drive page in real Chromium against the real server: an admin drives the built-in
simulator with a fake gamepad (an init script overriding ``Navigator.prototype.getGamepads``)
through the labeling input settings, pauses, saves, and the saved drive's steering follows
the stick; then it plays in the labeling app like any drive."""

from __future__ import annotations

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
