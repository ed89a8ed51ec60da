"""The annotation team's workflow in real Chromium against the real server: an admin splits
drives over annotators with an overlap k = 2 from the Drives page; an annotator labels part
of a drive (fake gamepad), undoes a take and clears a range on the labeling page, is asked
before completing below 100 % and goes on to the next drive; the admin rejects the pass on
the Review page, the annotator sees it back in the queue with the comment; and a snapshot of
approved passes only shows another feedback preview than one of every pass."""

from __future__ import annotations

import re
import time
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import expect

from tests.e2e.test_labeling import FAKE_GAMEPAD, INPUT, Api, current_frame, log_in, simulated_drive_zip

# A loaded machine's late animation frame, on demand: with `window.__lateFrameMs` set, every
# callback of the next animation frame runs that much later, and is given the time it runs at.
LATE_ANIMATION_FRAME = """
(() => {
  const raf = window.requestAnimationFrame.bind(window);
  let lateUntil = 0;
  window.__lateFrameMs = 0;
  window.requestAnimationFrame = (cb) => raf((ts) => {
    if (window.__lateFrameMs) {
      lateUntil = performance.now() + window.__lateFrameMs;
      window.__lateFrameMs = 0;
    }
    const wait = lateUntil - performance.now();
    if (wait <= 0) return cb(ts);
    setTimeout(() => cb(performance.now()), wait);
  });
})();
"""

pytestmark = pytest.mark.browser


def labels_of(api: Api, drive_id: int, username: str) -> list[float | None]:
    return api.call("GET", f"/api/drives/{drive_id}/labels")["annotators"].get(username, [])


def test_assign_label_undo_complete_review_and_snapshot(
    browser: Any, live_server: Any, tmp_path: Path, screenshot: Any
) -> None:
    base = live_server.url
    admin_ctx = browser.new_context(viewport={"width": 1200, "height": 900})
    admin_page = admin_ctx.new_page()
    log_in(admin_page, live_server)
    admin = Api(admin_page, base)
    tag = time.time_ns()
    project = admin.call("POST", "/api/projects", {"name": f"team-{tag}"})
    drives = [  # named by their length: swerve-5s, -6s, -7s
        admin.upload(
            f"/api/projects/{project['id']}/drives", simulated_drive_zip(tmp_path / str(s), seconds=s)
        )
        for s in (5.0, 6.0, 7.0)
    ]
    people = []
    for i in range(3):
        name, password = f"t{i}-{tag}", f"pw-{tag}-{i}"
        user = admin.call("POST", "/api/users", {"username": name, "password": password})
        admin.call("PUT", f"/api/projects/{project['id']}/members", {"user_id": user["id"]})
        people.append({"name": name, "password": password, "id": user["id"]})

    # Bulk assignment from the Drives page: 3 drives x 3 annotators, k = 2.
    admin_page.goto(f"{base}/drives?project={project['id']}")
    form = admin_page.get_by_role("form", name="Assign drives")
    for d in drives:
        form.get_by_role("group", name="Drives to assign").get_by_label(d["name"]).check()
    for p in people:
        form.get_by_label(p["name"]).check()
    form.get_by_label("Annotators per drive (k)").fill("2")
    form.get_by_role("button", name="Assign").click()
    expect(form.get_by_role("status", name="Assignment result")).to_contain_text("6 assignments made")
    form.scroll_into_view_if_needed()
    screenshot(admin_page, "assign")
    counts = [
        sum(
            1
            for d in drives
            if any(
                a["user_id"] == p["id"]
                for a in admin.call("GET", f"/api/drives/{d['id']}/assignments")["items"]
            )
        )
        for p in people
    ]
    assert sorted(counts) == [2, 2, 2], counts

    # The first annotator labels their first drive in part.
    ann = people[counts.index(2)]
    ctx = browser.new_context(viewport={"width": 1100, "height": 900})
    page = ctx.new_page()
    page.add_init_script(FAKE_GAMEPAD)
    page.add_init_script(LATE_ANIMATION_FRAME)
    page.goto(base + "/login")
    page.get_by_label("Username").fill(ann["name"])
    page.get_by_label("Password").fill(ann["password"])
    page.get_by_role("button", name="Log in").click()
    expect(page.get_by_role("group", name="Account")).to_contain_text(ann["name"])
    ann_api = Api(page, base)
    ann_api.call("PUT", "/api/me/input-settings", INPUT)
    # Opened by URL, the Drives page offers an annotator no upload and no assignment.
    page.goto(f"{base}/drives?project={project['id']}")
    expect(page.get_by_role("heading", level=1, name="Drives")).to_be_visible()
    expect(page.get_by_role("table")).to_contain_text(drives[0]["name"])
    expect(page.get_by_role("form", name="Upload a drive")).to_have_count(0)
    expect(page.get_by_role("form", name="Assign drives")).to_have_count(0)
    page.goto(base + "/label")
    next_link = page.get_by_role("link", name="Next drive:")
    expect(next_link).to_be_visible()
    next_link.click()
    heading = page.get_by_role("heading", level=1)
    expect(page.get_by_text("Input: gamepad")).to_be_visible()
    drive_name = heading.inner_text()
    did = int(page.url.rstrip("/").split("/")[-1])

    def take(level: float, seconds: float, late_first_frame: bool = False) -> int:
        page.evaluate("v => { window.__fakePad.axes[1] = v; }", level)
        if late_first_frame:  # the next animation frame comes 300 ms late (LATE_ANIMATION_FRAME)
            page.evaluate(
                """() => {
                    window.__lateFrameMs = 300;
                    window.dispatchEvent(new KeyboardEvent("keydown", { key: " " }));
                }"""
            )
        else:
            page.keyboard.press("Space")
        expect(page.get_by_role("button", name="Pause")).to_be_visible()
        time.sleep(seconds)
        page.keyboard.press("Space")
        expect(page.get_by_role("button", name="Play")).to_be_visible()
        expect(page.get_by_role("status", name="Save status")).to_have_text(
            "All corrections saved", timeout=15_000
        )
        return current_frame(page)

    page.keyboard.press("Home")
    first_end = take(0.6, 1.5)
    good = labels_of(ann_api, did, ann["name"])
    unlabeled = [f for f, c in enumerate(good[: first_end + 1]) if c is None]
    assert good and not unlabeled, f"frames 0-{first_end} played, unlabeled: {unlabeled} of {len(good)}"
    # A second take over the same frames, then "Undo last take" (U): the first take is back,
    # on every frame, also when the take's first frame was sampled in a late animation frame.
    page.keyboard.press("Home")
    take(-0.4, 1.0, late_first_frame=True)
    assert labels_of(ann_api, did, ann["name"]) != good
    page.keyboard.press("u")
    result = page.get_by_role("status", name="Edit result")
    expect(result).to_contain_text("Undid the last take")
    assert labels_of(ann_api, did, ann["name"]) == good

    # Clear a range (Range start/end at frames 0 and 9), then undo the clear.
    def select_frames_0_to_9() -> None:
        page.keyboard.press("Home")
        page.get_by_role("button", name="Range start here").click()
        for _ in range(9):
            page.keyboard.press(".")
        page.get_by_role("button", name="Range end here").click()

    # Two buttons, two names: one drops the selection and keeps the labels, one clears them.
    select_frames_0_to_9()
    page.get_by_role("button", name="Deselect range").click()
    expect(page.get_by_role("button", name="Clear labels in range")).to_be_disabled()
    assert labels_of(ann_api, did, ann["name"]) == good
    select_frames_0_to_9()
    page.get_by_role("button", name="Clear labels 0–9").click()
    expect(result).to_contain_text("Cleared: frames 0–9")
    screenshot(page, "labeling-undo-clear", full_page=True)
    after = labels_of(ann_api, did, ann["name"])
    assert after[:10] == [None] * 10 and after[10 : first_end + 1] == good[10 : first_end + 1]
    page.get_by_role("button", name="Undo last undo/clear").click()
    expect(result).to_contain_text("Undid the last undo or clear")
    assert labels_of(ann_api, did, ann["name"]) == good
    # The history kept everything: two takes' samples are still there.
    hist = ann_api.call("GET", f"/api/drives/{did}/labels/history?count=500")["items"]
    assert len([h for h in hist if h["username"] == ann["name"]]) > first_end + 1

    # Completing below 100 % asks first and says how much is labeled.
    page.get_by_role("button", name="Mark labeling complete").click()
    ask = page.get_by_role("alertdialog", name="Complete below full coverage")
    expect(ask).to_contain_text("of the frames are labeled")
    page.get_by_role("button", name="Complete anyway").click()
    expect(page.get_by_role("status", name="Completion")).to_be_visible()
    expect(page.get_by_role("link", name="Next drive:")).to_be_visible()

    # The admin rejects the pass on the Review page.
    admin_page.goto(f"{base}/review?project={project['id']}")
    reviews = admin_page.get_by_role("table", name="Passes to review")
    expect(reviews).to_contain_text(ann["name"])
    # The pass opens read-only on the replay view: the annotator's labels, no pass opened.
    reviews.get_by_role("link", name=drive_name).click()
    expect(admin_page.get_by_label("Reviewing")).to_contain_text(f"Reviewing {ann['name']}'s labels")
    n_labeled = sum(c is not None for c in good)
    expect(admin_page.get_by_text(f"Labeled {n_labeled} of ")).to_be_visible()
    expect(admin_page.get_by_role("button", name="Mark labeling complete")).to_be_hidden()
    me = admin.call("GET", "/api/auth/me")["id"]
    assert not [p for p in admin.call("GET", f"/api/drives/{did}/passes")["items"] if p["user_id"] == me]
    admin_page.get_by_role("link", name="Back to the review queue").click()
    admin_page.get_by_role("button", name=f"Reject {ann['name']}'s pass 1 of {drive_name}").click()
    admin_page.get_by_label("What to fix").fill("frames 0-9 are missing.")
    screenshot(admin_page, "review")
    admin_page.get_by_role("button", name=f"Send back to {ann['name']}").click()
    expect(admin_page.get_by_text("Nothing to review")).to_be_visible()

    # Back in the annotator's queue, with the comment; on the drive's page too.
    page.goto(base + "/label")
    row = page.get_by_role("row", name=drive_name)
    expect(row).to_contain_text("Sent back: “frames 0-9 are missing.”")
    screenshot(page, "labeling-queue-sent-back")
    expect(page.get_by_role("link", name=f"Next drive: {drive_name}")).to_be_visible()
    page.get_by_role("link", name=f"Next drive: {drive_name}").click()
    # The comment's own period ends the sentence (no "missing.”.").
    expect(page.get_by_role("alert", name="Review")).to_contain_text("“frames 0-9 are missing.” Fix it")

    # A snapshot of approved passes only: the preview changes, and the list says so.
    admin_page.goto(f"{base}/datasets?project={project['id']}")
    form = admin_page.get_by_role("form", name="New snapshot")
    preview = admin_page.get_by_role("figure", name="Preview: feedback of the chosen drives")
    n = sum(c is not None for c in good)
    expect(preview).to_contain_text(f"{n} frames", timeout=20_000)
    form.get_by_label("Passes").select_option("not_rejected")  # the only pass is rejected
    expect(preview).to_contain_text("0 frames", timeout=20_000)
    form.get_by_label("Passes").select_option("all")
    expect(preview).to_contain_text(f"{n} frames", timeout=20_000)
    form.get_by_label("Name").fill("every pass")
    form.get_by_role("button", name="Create snapshot").click()
    table = admin_page.get_by_role("table", name="Snapshots")
    expect(table.get_by_role("row", name="every pass")).to_contain_text("every pass")
    admin_ctx.close()
    ctx.close()


def test_timeline_zooms_and_reads_out_a_frame(
    page: Any, live_server: Any, tmp_path: Path, screenshot: Any
) -> None:
    """Hover readout of θ, c and f at the frame under the pointer; + / − / 0 and the wheel zoom."""
    log_in(page, live_server)
    api = Api(page, live_server.url)
    project = api.call("POST", "/api/projects", {"name": f"timeline-{time.time_ns()}"})
    # An admin may open any drive of the project (no assignment: the admin's queue stays as
    # the other tests expect it).
    d = api.upload(f"/api/projects/{project['id']}/drives", simulated_drive_zip(tmp_path, seconds=10.0))
    drive = {**d, "api": api}
    page.goto(f"{live_server.url}/label/{drive['id']}")
    expect(page.get_by_role("heading", level=1, name=drive["name"])).to_be_visible()
    track = page.get_by_role("slider", name="Timeline")
    expect(page.get_by_role("button", name="Play")).to_be_enabled()
    box = track.bounding_box()
    assert box is not None
    n = drive["n_frames"]  # 200

    def hover(fraction: float) -> str:
        page.mouse.move(box["x"] + fraction * box["width"], box["y"] + 30)
        readout = page.get_by_label("Frame readout")
        expect(readout).to_be_visible()
        return readout.inner_text()

    def theta_deg(frame: int) -> float:
        f = drive["api"].call("GET", f"/api/drives/{drive['id']}/frames?start={frame}&count=1")["items"][0]
        return f["theta"] * drive["theta_max_deg"]

    mid = round(0.5 * (n - 1))
    text = hover(0.5)
    assert f"frame {mid} " in text and f"θ {theta_deg(mid):.1f}°" in text and "c –" in text, text
    # Zoom in around the playhead (frame 0): half the drive across the same width.
    page.mouse.move(box["x"] - 50, box["y"] - 50)
    page.keyboard.press("+")
    showing = page.get_by_label("Showing")
    half = int((n - 1) / 2 + 0.5)  # rounded as the page rounds
    expect(showing).to_have_text(f"frames 0–{half}")
    text = hover(0.5)
    quarter = int(half / 2 + 0.5)
    assert f"frame {quarter} " in text and f"θ {theta_deg(quarter):.1f}°" in text, text
    # The wheel zooms in further around the pointer; 0 shows the whole drive again.
    page.mouse.wheel(0, -400)
    expect(showing).not_to_have_text(f"frames 0–{half}")
    span = [int(x) for x in showing.inner_text().removeprefix("frames ").split("–")]
    assert span[1] - span[0] < half and span[0] <= quarter <= span[1], span
    hover(0.4)
    screenshot(page, "labeling-timeline-zoom", full_page=True)
    page.keyboard.press("0")
    expect(showing).to_have_text("whole drive")

    # A two-finger pinch on a touch screen zooms too (Chromium's touch input, through CDP).
    touch_ctx = page.context.browser.new_context(has_touch=True, viewport={"width": 1100, "height": 900})
    touch = touch_ctx.new_page()
    log_in(touch, live_server)
    touch.goto(f"{live_server.url}/label/{drive['id']}")
    expect(touch.get_by_role("button", name="Play")).to_be_enabled()
    tb = touch.get_by_role("slider", name="Timeline").bounding_box()
    assert tb is not None
    cdp = touch.context.new_cdp_session(touch)
    y, mid = tb["y"] + 30, tb["x"] + tb["width"] / 2

    def fingers(kind: str, half: float) -> None:
        points = [{"x": mid - half, "y": y, "id": 0}, {"x": mid + half, "y": y, "id": 1}]
        cdp.send(
            "Input.dispatchTouchEvent", {"type": kind, "touchPoints": [] if kind == "touchEnd" else points}
        )

    fingers("touchStart", 40)
    for half in (80, 120, 160):
        fingers("touchMove", half)
    fingers("touchEnd", 160)
    zoomed = touch.get_by_label("Showing")
    expect(zoomed).to_have_text(re.compile(r"^frames \d+–\d+$"))
    lo, hi = (int(x) for x in zoomed.inner_text().removeprefix("frames ").split("–"))
    assert hi - lo < (n - 1) / 2, (lo, hi)  # spread 4x: about a quarter of the drive
    touch_ctx.close()
