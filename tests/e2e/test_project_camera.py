"""The project's camera on the Drives page, in real Chromium against the real server: an
admin starts from Donkeycar's default camera and saves it; a tub of 32x24 frames is then
refused with an error naming the upload and both sizes, and imported when the upload asks
to resize its frames."""

from __future__ import annotations

import re
import time
from typing import Any

import pytest
from playwright.sync_api import expect

from tests.backend.drive_helpers import donkey_zip
from tests.e2e.test_labeling import Api, log_in

pytestmark = pytest.mark.browser


def test_camera_checked_at_upload(page: Any, live_server: Any) -> None:
    log_in(page, live_server)
    api = Api(page, live_server.url)
    project = api.call("POST", "/api/projects", {"name": f"camera-{time.time_ns()}"})
    page.goto(f"{live_server.url}/drives?project={project['id']}")

    page.get_by_text("not set: each format's default").click()  # open the Camera card
    camera = page.get_by_role("form", name="Project camera")
    camera.get_by_role("button", name="donkey").click()
    expect(camera.get_by_label("Horizontal field of view (°)")).to_have_value("120")
    camera.get_by_role("button", name="Save camera").click()
    expect(camera.get_by_role("status")).to_have_text("Camera saved")
    expect(page.get_by_text("160×120, 120° wide")).to_be_visible()

    form = page.get_by_role("form", name="Upload a drive")
    form.get_by_label("Format", exact=True).select_option("donkey")
    tub = {"name": "garage-tub.zip", "mimeType": "application/zip", "buffer": donkey_zip()}
    form.get_by_label(re.compile(r"^Drive files?")).set_input_files(tub)
    form.get_by_role("button", name="Upload").click()
    error = form.get_by_role("alert", name="Import error")
    expect(error).to_contain_text("garage-tub.zip", timeout=30_000)
    expect(error).to_contain_text("32x24")
    expect(error).to_contain_text("160x120")

    form.get_by_label("Resize frames to the project's camera").check()
    form.get_by_label(re.compile(r"^Drive files?")).set_input_files(tub)
    form.get_by_role("button", name="Upload").click()
    expect(form.get_by_role("status", name="Import status")).to_have_text(
        re.compile(r"Imported .*: 5 frames"), timeout=30_000
    )
    drives = api.call("GET", f"/api/projects/{project['id']}/drives")["items"]
    assert len(drives) == 1
