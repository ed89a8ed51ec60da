"""A snapshot's export in the browser (download buttons per format, per-annotator rows), the
Drives table's round column, the Jobs form at a 1440 px wide window, and a viewer's page:
the controls a viewer cannot use are disabled or replaced with the reason, before anything is
submitted."""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import expect

from tests.e2e.test_dashboard import Api, sim_drive_zip, upload
from tests.e2e.test_login import log_in

pytestmark = pytest.mark.browser

ANNOTATOR_COLUMNS = "drive_id,drive,frame,t,theta,annotator,pass_id,review_status,c,c_agg,f,split,flipped"

# the boxes inside a card that reach past its right edge (0.5 px: subpixel rounding)
SPILLS = """(card) => {
  const edge = card.getBoundingClientRect().right + 0.5;
  return [...card.querySelectorAll('*')]
    .filter((el) => el.getClientRects().length && el.getBoundingClientRect().right > edge)
    .map((el) => {
      const over = Math.round(el.getBoundingClientRect().right - edge);
      return `${el.tagName.toLowerCase()}.${el.className} ${over}px`;
    });
}"""


def test_export_buttons_jobs_layout_and_a_viewers_controls(browser: Any, page: Any, live_server: Any) -> None:
    page.set_viewport_size({"width": 1440, "height": 900})
    page.goto(live_server.url + "/login")
    log_in(page, live_server.username, live_server.password)
    expect(page.get_by_role("group", name="Account")).to_contain_text(live_server.username)
    api = Api(page, live_server.url)
    project = api.post("/api/projects", data={"name": "Exports"})
    pid = project["id"]
    upload(api, pid, "swerve-left.zip", sim_drive_zip(), "backseat", name="swerve-left (sim)")
    snap = api.post(f"/api/projects/{pid}/datasets", data={"name": "two annotators"})

    # Datasets: the selected snapshot has a download button per format.
    page.goto(f"{live_server.url}/datasets?project={pid}")
    card = page.get_by_role("region", name="Export “two annotators”")
    buttons = card.get_by_role("group", name="Download")
    for name in ("CSV", "JSONL", "Parquet", "WebDataset (.tar with images)"):
        expect(buttons.get_by_role("link", name=name)).to_be_visible()
    with page.expect_download() as got:
        buttons.get_by_role("link", name="CSV").click()
    rows = list(csv.DictReader(io.StringIO(Path(got.value.path()).read_text())))
    assert got.value.suggested_filename == f"project-{pid}-dataset-{snap['id']}.csv"
    assert len(rows) == snap["n_frames"] and {"c_agg", "f"} <= set(rows[0])
    # per-annotator rows: a row per label with its pass and review status; no WebDataset shard
    card.get_by_label(re.compile("^Per annotator")).check()
    expect(buttons.get_by_role("button", name="WebDataset (.tar with images)")).to_be_disabled()
    with page.expect_download() as got:
        buttons.get_by_role("link", name="CSV").click()
    text = Path(got.value.path()).read_text()
    assert text.splitlines()[0] == ANNOTATOR_COLUMNS
    per = list(csv.DictReader(io.StringIO(text)))
    assert len({r["annotator"] for r in per}) == 2 and all(r["pass_id"] for r in per)
    assert len(per) > len(rows)

    # Drives: a round column (0: demonstrations and imports)
    page.goto(f"{live_server.url}/drives?project={pid}")
    table = page.get_by_role("table", name="Drives")
    expect(table.get_by_role("columnheader", name="Round")).to_be_visible()
    expect(
        table.get_by_role("row", name=re.compile("swerve-left")).get_by_role("cell", name="0", exact=True)
    ).to_be_visible()

    # Jobs at 1440 px: nothing in the form or the jobs table reaches past its card.
    page.goto(f"{live_server.url}/jobs?project={pid}")
    form = page.get_by_role("form", name="Queue training")
    expect(form.get_by_role("button", name="Queue job")).to_be_enabled()
    spills = form.evaluate(SPILLS)
    assert spills == [], "\n".join(spills)
    assert (
        page.locator("section.table-wrap", has=page.get_by_role("table", name="Jobs")).evaluate(SPILLS) == []
    )

    # A viewer of the project: the reason instead of the controls.
    viewer = api.post(
        "/api/users", data={"username": "vera", "password": "correct horse", "role": "annotator"}
    )
    r = page.request.put(
        f"{live_server.url}/api/projects/{pid}/members",
        headers=api.headers,
        data={"user_id": viewer["id"], "role": "viewer"},
    )
    assert r.ok, r.text()
    context = browser.new_context(viewport={"width": 1440, "height": 900})
    context.set_default_timeout(10_000)
    other = context.new_page()
    try:
        other.goto(live_server.url + "/login")
        log_in(other, "vera", "correct horse")
        expect(other.get_by_role("group", name="Account")).to_contain_text("vera")
        other.goto(f"{live_server.url}/datasets?project={pid}")
        expect(other.get_by_role("note")).to_have_text(
            "Only project admins can make snapshots (you are a viewer in this project)."
        )
        expect(other.get_by_role("form", name="New snapshot")).to_have_count(0)
        expect(other.get_by_role("region", name="Export “two annotators”")).to_be_visible()  # viewers read
        other.goto(f"{live_server.url}/jobs?project={pid}")
        queue = other.get_by_role("button", name="Queue job")
        expect(queue).to_be_disabled()
        expect(queue).to_have_accessible_description(
            "Only project annotators and admins can queue training jobs (you are a viewer in this project)."
        )
        other.goto(f"{live_server.url}/drive?project={pid}")
        expect(other.get_by_role("button", name="Drive", exact=True)).to_be_disabled()
        expect(other.get_by_role("note")).to_contain_text("Only project admins can record drives")
    finally:
        context.close()
