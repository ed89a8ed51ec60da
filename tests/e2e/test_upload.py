"""The drive-upload page in real Chromium against the real server: a simulated core-format
drive (with one annotator's labels) uploaded through the form with its streamed progress
reaching "done", listed, soft-deleted and restored; a Udacity CSV with a bad steering value
rejected with an error naming the file, row and field; then the uploaded drive on the
labeling page with its thumbnail strip, marked complete so the queue counts it done."""

from __future__ import annotations

import io
import re
import time
import zipfile
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import expect

from tests.e2e.test_labeling import Api, log_in

pytestmark = pytest.mark.browser


def labeled_drive_zip(tmp: Path, seconds: float = 4.0) -> bytes:
    """A short simulated swerving drive in the core format with one annotator's labels."""
    from backseat.sim.demonstrators import make_driver
    from backseat.sim.labeler import annotators, track_for_drive
    from backseat.sim.record import record, save_labels

    drive = record(make_driver("swerve", "left"), seconds=seconds, seed=5)
    folder = drive.save(tmp / "drive")
    a = annotators(1, seed=0)[0]
    save_labels(folder, a.name, drive, a.label(drive, track_for_drive(drive)))
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                zf.write(p, p.relative_to(folder).as_posix())
    return buf.getvalue()


# Udacity's driving_log.csv (7 columns, no header): row 3's steering is not a number.
BAD_UDACITY = "".join(
    f"IMG/center_2016_12_01_13_30_48_{ms:03d}.jpg,IMG/left.jpg,IMG/right.jpg,{steer},0.5,0,20.1\n"
    for ms, steer in [(100, "0.0"), (200, "0.05"), (300, "abc"), (400, "0.1")]
)


def choose(form: Any, filename: str, data: bytes, mime: str) -> None:
    form.get_by_label(re.compile(r"^Drive files?")).set_input_files(
        {"name": filename, "mimeType": mime, "buffer": data}
    )


def test_upload_drives_through_the_page(page: Any, live_server: Any, tmp_path: Path, screenshot: Any) -> None:
    t0 = time.monotonic()
    log_in(page, live_server)
    api = Api(page, live_server.url)
    project = api.call("POST", "/api/projects", {"name": f"uploads-{time.time_ns()}"})

    # The page is in the admin's navigation.
    page.get_by_role("link", name="Drives").click()
    expect(page.get_by_role("heading", level=1, name="Drives")).to_be_visible()
    page.goto(f"{live_server.url}/drives?project={project['id']}")
    form = page.get_by_role("form", name="Upload a drive")
    drives = page.get_by_role("table", name="Drives")
    expect(drives).to_contain_text("No drives in this project yet.")

    # A core-format drive: the progress bar reaches 100 % and says what was imported.
    form.get_by_label("Format", exact=True).select_option("backseat")
    form.get_by_label("Drive name").fill("uploaded swerve")
    expect(form.get_by_label("θ max (degrees)")).to_be_disabled()  # drive.json declares it
    choose(form, "swerve.zip", labeled_drive_zip(tmp_path), "application/zip")
    form.get_by_role("button", name="Upload").click()
    status = form.get_by_role("status", name="Import status")
    expect(status).to_have_text(re.compile(r"Imported “uploaded swerve”: 80 frames"), timeout=30_000)
    expect(form.get_by_label("Import progress")).to_have_js_property("value", 100)
    row = drives.get_by_role("row", name=re.compile("uploaded swerve"))
    expect(row).to_contain_text("backseat")
    expect(row).to_contain_text("80")
    expect(row).to_contain_text("50°")
    expect(row).to_contain_text("active")
    screenshot(page, "upload", full_page=True)

    # A Udacity CSV with a bad row: the error names the file, the row and the field.
    form.get_by_label("Format", exact=True).select_option("udacity")
    form.get_by_label("θ max (degrees)").fill("30")
    form.get_by_label("Steering units").select_option("normalized")
    choose(form, "driving_log.csv", BAD_UDACITY.encode(), "text/csv")
    form.get_by_role("button", name="Upload").click()
    error = form.get_by_role("alert", name="Import error")
    expect(error).to_contain_text("driving_log.csv")
    expect(error).to_contain_text("row 3")
    expect(error).to_contain_text("steering")
    expect(error).to_contain_text("'abc' is not a number")
    assert len(api.call("GET", f"/api/projects/{project['id']}/drives")["items"]) == 1

    # The drive has labels, so deleting it is soft, and an admin restores it.
    page.once("dialog", lambda d: d.accept())
    row.get_by_role("button", name="Delete uploaded swerve").click()
    expect(page.get_by_role("status").filter(has_text="can restore it")).to_be_visible()
    expect(row).to_contain_text("deleted")
    assert api.call("GET", f"/api/projects/{project['id']}/drives")["items"] == []
    row.get_by_role("button", name="Restore uploaded swerve").click()
    expect(row).to_contain_text("active")
    drive = api.call("GET", f"/api/projects/{project['id']}/drives")["items"][0]

    # On the labeling page: the thumbnail strip under the timeline, and "complete".
    me = api.call("GET", "/api/auth/me")
    api.call("POST", f"/api/drives/{drive['id']}/assignments", {"user_id": me["id"]})
    row.get_by_role("link", name="uploaded swerve").click()
    expect(page.get_by_role("heading", level=1, name="uploaded swerve")).to_be_visible()
    strip = page.get_by_role("img", name="Thumbnail strip")
    expect(strip).to_have_attribute("data-loaded", "true")
    box_strip, box_line = strip.bounding_box(), page.get_by_role("slider", name="Timeline").bounding_box()
    assert abs(box_strip["x"] - box_line["x"]) < 12 and abs(box_strip["width"] - box_line["width"]) < 24
    page.get_by_role("button", name="Mark labeling complete").click()
    # Nothing labeled: the page asks first (completing below 100 % coverage).
    page.get_by_role("button", name="Complete anyway").click()
    expect(page.get_by_role("status", name="Completion")).to_contain_text("Completed")
    screenshot(page, "labeling-complete", full_page=True)
    queue = {q["drive"]["id"]: q for q in api.call("GET", "/api/me/queue")["items"]}
    assert queue[drive["id"]]["completed"] is True
    page.goto(live_server.url + "/label")
    expect(page.get_by_role("table", name="Your labeling queue")).to_contain_text("uploaded swerve")
    assert time.monotonic() - t0 < 40
