"""The labeling app in real Chromium against the real server: a simulated drive uploaded
through the REST API, labeled with a fake gamepad (an init script overriding
``Navigator.prototype.getGamepads``, the one thing a headless browser cannot have) and
with the keyboard, through an offline spell, failing saves and a reload, then checked
frame by frame through the API."""

from __future__ import annotations

import io
import math
import os
import re
import time
import zipfile
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import expect

pytestmark = pytest.mark.browser

# A gamepad for a browser that has none: the page polls navigator.getGamepads() every
# animation frame, and the test moves the stick through window.__fakePad.
FAKE_GAMEPAD = """
(() => {
  const pad = { id: "Fake Wheel (e2e)", axes: [0, 0, 0, 0], connected: true };
  window.__fakePad = pad;
  Navigator.prototype.getGamepads = function () {
    const g = { id: pad.id, index: 0, connected: pad.connected, mapping: "standard",
                timestamp: performance.now(), axes: pad.axes.slice(), buttons: [] };
    return [pad.connected ? g : null, null, null, null];
  };
})();
"""


def mapped_deg(raw: float, s: dict[str, Any], cal: tuple[float, float, float] = (-1.0, 0.0, 1.0)) -> float:
    """The documented mapping (frontend/src/lib/labeling/mapping.ts): calibrate, dead zone,
    invert, gain, clamp to [-1, 1], times the device range in degrees."""
    lo, mid, hi = cal
    x = (raw - mid) / ((hi - mid) if raw >= mid else (mid - lo))
    x = max(-1.0, min(1.0, x))
    dz = s["dead_zone"]
    x = 0.0 if abs(x) <= dz else math.copysign((abs(x) - dz) / (1 - dz), x)
    if s["invert"]:
        x = -x
    return max(-1.0, min(1.0, x * s["gain"])) * s["range_deg"]


def simulated_drive_zip(tmp: Path, *, seconds: float, seed: int = 3, driver: str = "swerve") -> bytes:
    """A drive from the built-in simulator, in the core format, zipped for upload."""
    from backseat.sim.demonstrators import make_driver
    from backseat.sim.record import record

    d = record(make_driver(driver, None if driver == "optimal" else "left"), seconds=seconds, seed=seed)
    d.meta["name"] = f"{driver}-{seconds:.0f}s"
    folder = d.save(tmp / "drive")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                zf.write(p, p.relative_to(folder).as_posix())
    return buf.getvalue()


class Api:
    """The REST API with the browser's session (cookies shared with the page) and CSRF header."""

    def __init__(self, page: Any, base: str) -> None:
        self.page, self.base = page, base

    def _headers(self) -> dict[str, str]:
        csrf = {c["name"]: c["value"] for c in self.page.context.cookies()}.get("backseat_csrf", "")
        return {"X-CSRF-Token": csrf}

    def call(self, method: str, path: str, body: Any = None) -> Any:
        r = self.page.request.fetch(self.base + path, method=method, data=body, headers=self._headers())
        assert r.ok, f"{method} {path}: {r.status} {r.text()}"
        return r.json()

    def upload(self, path: str, data: bytes) -> Any:
        r = self.page.request.post(
            self.base + path,
            multipart={
                "file": {"name": "drive.zip", "mimeType": "application/zip", "buffer": data},
                "format": "backseat",
            },
            headers=self._headers(),
        )
        assert r.ok, f"upload: {r.status} {r.text()}"
        return r.json()


# The annotator's input settings for this test: the mapping is checked through them.
INPUT = {"device": "gamepad", "axis": 1, "invert": True, "dead_zone": 0.1, "gain": 1.5, "range_deg": 22.0}
LEVELS = [0.6, -0.4, 0.25]  # raw axis values the fake stick holds, one per played segment


def log_in(page: Any, server: Any) -> None:
    page.goto(server.url + "/login")
    page.get_by_label("Username").fill(server.username)
    page.get_by_label("Password").fill(server.password)
    page.get_by_role("button", name="Log in").click()
    expect(page.get_by_role("group", name="Account")).to_contain_text(server.username)


def current_frame(page: Any) -> int:
    return int(page.get_by_label("Current frame").inner_text())


def play_for(page: Any, seconds: float) -> int:
    """Space, wait, space; returns the frame it paused on."""
    page.keyboard.press("Space")
    expect(page.get_by_role("button", name="Pause")).to_be_visible()
    time.sleep(seconds)
    page.keyboard.press("Space")
    expect(page.get_by_role("button", name="Play")).to_be_visible()
    time.sleep(0.15)  # the frame counter refreshes at 10 Hz
    return current_frame(page)


def saved(page: Any) -> None:
    expect(page.get_by_role("status", name="Save status")).to_have_text(
        "All corrections saved", timeout=15_000
    )


@pytest.fixture
def drive(page: Any, live_server: Any, tmp_path: Path) -> dict[str, Any]:
    """A 10 s swerving drive (200 frames at 20 fps) assigned to the logged-in admin."""
    log_in(page, live_server)
    api = Api(page, live_server.url)
    project = api.call("POST", "/api/projects", {"name": f"labeling-{time.time_ns()}"})
    d = api.upload(f"/api/projects/{project['id']}/drives", simulated_drive_zip(tmp_path, seconds=10.0))
    me = api.call("GET", "/api/auth/me")
    api.call("POST", f"/api/drives/{d['id']}/assignments", {"user_id": me["id"]})
    api.call("PUT", "/api/me/input-settings", INPUT)
    return {**d, "api": api, "username": me["username"]}


def test_label_with_gamepad_and_keyboard_through_outages_and_a_reload(
    page: Any, live_server: Any, drive: dict[str, Any], screenshot: Any
) -> None:
    api: Api = drive["api"]
    n = drive["n_frames"]
    page.add_init_script(FAKE_GAMEPAD)

    # The queue lists the assigned drive; open it.
    page.goto(live_server.url + "/label")
    queue = page.get_by_role("table", name="Your labeling queue")
    expect(queue).to_contain_text(drive["name"])
    screenshot(page, "labeling-queue")
    queue.get_by_role("link", name=drive["name"]).click()
    expect(page.get_by_role("heading", level=1, name=drive["name"])).to_be_visible()
    expect(page.get_by_text("Input: gamepad")).to_be_visible()
    saved(page)

    # 2x: three presses of ] from 1x (1.25, 1.5, 2).
    for _ in range(3):
        page.keyboard.press("]")
    expect(page.get_by_label("Speed", exact=True)).to_have_value("2")

    # Gamepad: the stick holds one level per segment; pausing between segments.
    pauses = []
    for level in LEVELS:
        page.evaluate("v => { window.__fakePad.axes[1] = v; }", level)
        time.sleep(0.05)
        pauses.append(play_for(page, 0.45))
    screenshot(page, "labeling")

    # Offline: samples stay in IndexedDB, the indicator says so, and they go once back online.
    page.evaluate("v => { window.__fakePad.axes[1] = v; }", 0.0)
    page.context.set_offline(True)
    offline_from = current_frame(page)
    offline_to = play_for(page, 0.4)
    expect(page.get_by_role("status", name="Save status")).to_contain_text("Unsaved", timeout=10_000)
    screenshot(page, "labeling-unsaved")
    page.context.set_offline(False)
    saved(page)

    # Keyboard fallback while playing: → ramps the correction up, release returns it to 0.
    page.keyboard.press("Space")
    page.keyboard.down("ArrowRight")
    time.sleep(0.35)
    page.keyboard.up("ArrowRight")
    time.sleep(0.2)
    page.keyboard.press("Space")
    time.sleep(0.15)
    keyboard_to = current_frame(page)

    # The server fails every batch (503) while a reload drops the page: nothing is lost.
    page.route("**/api/passes/*/batches", lambda route: route.fulfill(status=503, body="{}"))
    page.evaluate("v => { window.__fakePad.axes[1] = v; }", -0.9)
    outage_to = play_for(page, 0.4)
    expect(page.get_by_role("status", name="Save status")).to_contain_text("Unsaved", timeout=10_000)
    time.sleep(0.3)  # the paused frame's sample reaches IndexedDB
    page.reload()
    expect(page.get_by_role("heading", level=1, name=drive["name"])).to_be_visible()
    expect(page.get_by_role("status", name="Save status")).to_contain_text("Unsaved", timeout=10_000)
    page.unroute("**/api/passes/*/batches")
    page.keyboard.press("End")  # retry comes with the next backoff tick
    saved(page)

    # What the server holds: one current correction per frame of everything played.
    labels = api.call("GET", f"/api/drives/{drive['id']}/labels")["annotators"][drive["username"]]
    history = api.call("GET", f"/api/drives/{drive['id']}/labels/history?start=0&count={n}")["items"]
    last = outage_to
    assert all(c is not None for c in labels[: last + 1]), [i for i, c in enumerate(labels) if c is None][:20]
    assert all(c is None for c in labels[last + 2 :])

    # Frame by frame, the gamepad segments hold exactly the documented mapping of their level
    # (a paused frame is labeled again by the next segment, which supersedes it).
    start = 0
    for level, stop in zip(LEVELS, pauses, strict=True):
        want = mapped_deg(level, INPUT)
        got = labels[start:stop]
        assert got == pytest.approx([want] * len(got), abs=1e-6), (level, start, stop)
        start = stop
    assert labels[offline_from:offline_to] == pytest.approx([0.0] * (offline_to - offline_from))
    kb = labels[offline_to + 1 : keyboard_to]
    assert max(kb) > 1.0 and min(kb) == 0.0 and all(0.0 <= c <= 22.0 for c in kb)
    rising = kb[: kb.index(max(kb)) + 1]
    assert rising == sorted(rising), "the arrow key ramps up while held"
    assert labels[keyboard_to : outage_to + 1] == pytest.approx(
        [mapped_deg(-0.9, INPUT)] * (outage_to - keyboard_to + 1)
    )

    # None duplicated: every stored sample is unique by (frame, pass, seq) and by client time.
    keys = [(h["frame"], h["pass_number"], h["seq"]) for h in history]
    assert len(keys) == len(set(keys))
    stamps = [(h["frame"], h["client_t"]) for h in history]
    assert len(stamps) == len(set(stamps))
    current = sorted(h["frame"] for h in history if h["current"])
    assert current == list(range(last + 1)), "exactly one current sample per played frame"


def test_settings_calibration_help_and_range(
    page: Any, live_server: Any, drive: dict[str, Any], screenshot: Any
) -> None:
    api: Api = drive["api"]
    page.add_init_script(FAKE_GAMEPAD)
    page.goto(f"{live_server.url}/label/{drive['id']}")
    expect(page.get_by_role("heading", level=1, name=drive["name"])).to_be_visible()
    expect(page.get_by_text("Input: gamepad")).to_be_visible()  # the player runs

    # Help overlay from the keyboard.
    page.keyboard.press("?")
    help_dialog = page.get_by_role("dialog", name="Labeling help")
    expect(help_dialog).to_be_visible()
    screenshot(page, "labeling-help")
    help_dialog.get_by_role("button", name="Close").click()
    expect(help_dialog).to_be_hidden()

    # Calibrate an off-centre stick: rest 0.1, left -0.7, right 0.9.
    page.get_by_role("button", name="Input settings").click()
    dialog = page.get_by_role("dialog", name="Input settings")
    expect(dialog.get_by_label("Device", exact=True)).to_contain_text("Fake Wheel")
    dialog.get_by_label("Axis", exact=True).select_option("1")
    dialog.get_by_role("button", name="Calibrate").click()
    for raw in (0.1, -0.7, 0.9):
        page.evaluate("v => { window.__fakePad.axes[1] = v; }", raw)
        time.sleep(0.15)
        dialog.get_by_role("button", name=re.compile("Next|Finish")).click()
    expect(dialog).to_contain_text("left -0.70, centre 0.10, right 0.90")
    screenshot(page, "labeling-settings")
    dialog.get_by_role("button", name="Save settings").click()
    expect(dialog).to_be_hidden()
    stored = api.call("GET", "/api/me/settings")["settings"]["labeling"]["calibration"]
    assert stored == {"min": pytest.approx(-0.7), "center": pytest.approx(0.1), "max": pytest.approx(0.9)}

    # Step and seek by keyboard, select a range and label only it.
    page.keyboard.press(".")
    expect(page.get_by_label("Current frame")).to_have_text("1")
    page.keyboard.press("ArrowRight")  # paused: → steps
    expect(page.get_by_label("Current frame")).to_have_text("2")
    for _ in range(8):
        page.keyboard.press(".")
    page.get_by_role("button", name="Range start here").click()
    for _ in range(15):
        page.keyboard.press(".")
    page.get_by_role("button", name="Range end here").click()
    page.evaluate("v => { window.__fakePad.axes[1] = v; }", 0.9)  # full right after calibration
    page.get_by_role("button", name="Label frames 10–25").click()
    expect(page.get_by_text("Labeled 16 of 200 frames")).to_be_visible(timeout=10_000)
    expect(page.get_by_role("button", name="Play")).to_be_visible()
    expect(page.get_by_label("Current frame")).to_have_text("25")
    saved(page)
    labels = api.call("GET", f"/api/drives/{drive['id']}/labels")["annotators"][drive["username"]]
    labeled = [i for i, c in enumerate(labels) if c is not None]
    assert labeled == list(range(10, 26))
    # invert + gain 1.5 from INPUT; calibrated full right = 1.0 before them
    assert labels[10:26] == pytest.approx([-22.0] * 16)

    # "Undo last take" survives a reload (issue #23 item 10): the page asks the server for the
    # last take that still holds labels (the range just labeled) and reverts it.
    page.reload()
    expect(page.get_by_text("Labeled 16 of 200 frames")).to_be_visible(timeout=10_000)
    page.get_by_role("button", name="Undo last take").click()
    expect(page.get_by_role("status", name="Edit result")).to_have_text(
        "Undid the last take: frames 10–25 (16 changed)."
    )
    expect(page.get_by_text("Labeled 0 of 200 frames")).to_be_visible()
    labels = api.call("GET", f"/api/drives/{drive['id']}/labels")["annotators"].get(drive["username"], [])
    assert all(c is None for c in labels)  # (an annotator with no label left is not listed)

    # Shortcuts win over a focused control (item 7): Space on the focused "Record corrections"
    # checkbox plays and pauses, and the checkbox stays as it was.
    checkbox = page.get_by_label("Record corrections")
    checkbox.focus()
    expect(checkbox).to_be_focused()
    page.keyboard.press("Space")
    expect(page.get_by_role("button", name="Pause")).to_be_visible()
    expect(checkbox).to_be_checked()
    page.keyboard.press("Space")
    expect(page.get_by_role("button", name="Play")).to_be_visible()
    expect(checkbox).to_be_checked()
    expect(checkbox).to_be_focused()


@pytest.mark.skipif(not os.environ.get("BACKSEAT_BENCH"), reason="a measurement: BACKSEAT_BENCH=1 to run")
def test_measure_playback(page: Any, live_server: Any, tmp_path: Path) -> None:
    """60 s of a 20 fps drive at 1x: late frames (due before decoded) and seek latency."""
    log_in(page, live_server)
    api = Api(page, live_server.url)
    project = api.call("POST", "/api/projects", {"name": f"bench-{time.time_ns()}"})
    seconds = float(os.environ.get("BACKSEAT_BENCH_SECONDS", "60"))
    d = api.upload(
        f"/api/projects/{project['id']}/drives",
        simulated_drive_zip(tmp_path, seconds=seconds + 2, driver="optimal"),
    )
    page.goto(f"{live_server.url}/label/{d['id']}")
    expect(page.get_by_role("heading", level=1, name=d["name"])).to_be_visible()
    page.get_by_text("Playback diagnostics").click()
    page.get_by_label("Record corrections").uncheck()
    page.get_by_role("button", name="Play").click()
    expect(page.get_by_role("button", name="Pause")).to_be_visible()
    time.sleep(seconds)
    page.get_by_role("button", name="Pause").click()
    time.sleep(0.6)
    late = int(page.get_by_test_id("late-frames").inner_text())
    played = current_frame(page)
    seeks = []
    timeline = page.get_by_role("slider", name="Timeline")
    box = timeline.bounding_box()
    for k in range(20):
        frac = ((k * 0.381966) % 1.0) * 0.98 + 0.01  # spread over the drive, far from the last one
        timeline.click(position={"x": frac * box["width"], "y": 30})
        time.sleep(0.5)
        seeks.append(float(page.get_by_test_id("seek-ms").inner_text().split()[0]))
    print(f"\nplayback: {played} frames in {seconds:.0f} s at 1x, late frames {late}")
    median = sorted(seeks)[len(seeks) // 2]
    print(f"seek: median {median:.0f} ms, max {max(seeks):.0f} ms over {len(seeks)} seeks")
    assert played > 0
