"""Approved work is locked, and the synthetic driver kept apart, in real Chromium (issue #23,
items 4 and 6): the review queue leaves the synthetic driver's pass out until asked for;
an approved pass is reopened with its button, comes back to "To review" marked reopened, and
its history names who approved and reopened it; the snapshot form lists the synthetic driver
as an annotator of its own, unticked where a person has labeled, and the preview follows it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import expect

from tests.e2e.test_labeling import Api, log_in, simulated_drive_zip

pytestmark = pytest.mark.browser


def test_reopen_history_and_the_synthetic_driver_apart(page: Any, live_server: Any, tmp_path: Path) -> None:
    log_in(page, live_server)
    api = Api(page, live_server.url)
    base, me = live_server.url, live_server.username
    pid = api.call("POST", "/api/projects", {"name": "Locked"})["id"]
    drive = api.upload(f"/api/projects/{pid}/drives", simulated_drive_zip(tmp_path, seconds=2))
    did, n = drive["id"], drive["n_frames"]
    api.call("POST", f"/api/drives/{did}/synthetic-labels")
    lp = api.call("POST", f"/api/drives/{did}/passes", {})["id"]
    samples = [{"frame": f, "c_deg": 2.0} for f in range(10)]
    api.call("POST", f"/api/passes/{lp}/batches", {"batch_id": "a", "seq": 0, "samples": samples})
    api.call("POST", f"/api/passes/{lp}/complete")

    page.goto(f"{base}/review?project={pid}")
    table = page.get_by_role("table", name="Passes to review")
    expect(table.get_by_role("row")).to_have_count(2)  # header + the person's pass only
    page.get_by_label("Include the synthetic driver's passes").check()
    expect(table.get_by_role("row")).to_have_count(3)
    expect(table).to_contain_text("synthetic")
    page.get_by_label("Include the synthetic driver's passes").uncheck()
    who = f"{me}'s pass 1 of {drive['name']}"
    table.get_by_role("button", name=f"Approve {who}").click()
    expect(page.get_by_text("Nothing to review")).to_be_visible()

    page.get_by_role("button", name="Approved", exact=True).click()
    expect(table).to_contain_text("Approved: locked")
    table.get_by_role("button", name=f"Reopen {who}").click()
    expect(page.get_by_text("None.")).to_be_visible()
    page.get_by_role("button", name="To review").click()
    expect(table).to_contain_text("Reopened after approval")
    table.get_by_label(f"History of {who}").click()
    changes = table.get_by_role("list", name=f"Changes to {who}")
    expect(changes.get_by_role("listitem")).to_have_count(3)
    expect(changes.get_by_role("listitem").nth(1)).to_contain_text(f"{me} approved the pass")
    expect(changes.get_by_role("listitem").nth(2)).to_contain_text(f"{me} reopened the pass (after approval)")

    page.goto(f"{base}/datasets?project={pid}")
    form = page.get_by_role("form", name="New snapshot")
    synthetic = form.get_by_role("group", name="Annotators").get_by_label("synthetic:synthetic-0")
    expect(synthetic).not_to_be_checked()
    preview = page.get_by_role("figure", name="Preview: feedback of the chosen drives")
    expect(preview).to_contain_text("10 frames")
    synthetic.check()
    expect(preview).to_contain_text(f"{n} frames")
