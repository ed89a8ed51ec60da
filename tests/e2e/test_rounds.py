"""Rounds in real Chromium against the real server and Celery worker: on a project with one
labeled simulated drive (round 0), an admin starts round 1 from the Rounds page with the
smoke preset and the synthetic labeler; the chain (snapshot, training and BC on the same data,
evaluation, rollouts on training tracks, synthetic labels) runs to the end, the round's model
is on the leaderboard, the chart plots it, and the next round offers rounds 0 and 1."""

from __future__ import annotations

import re
from typing import Any

import pytest
from playwright.sync_api import expect

from tests.e2e.test_dashboard import Api, shot, sim_drive_zip, upload
from tests.e2e.test_login import log_in

pytestmark = pytest.mark.browser


def test_start_next_round_from_the_page_to_a_leaderboard_row(
    page: Any, live_server: Any, screenshot: Any
) -> None:
    page.set_viewport_size({"width": 1280, "height": 900})
    page.goto(live_server.url + "/login")
    log_in(page, live_server.username, live_server.password)
    expect(page.get_by_role("group", name="Account")).to_contain_text(live_server.username)
    api = Api(page, live_server.url)
    project = api.post("/api/projects", data={"name": "Rounds"})
    upload(api, project["id"], "swerve-left.zip", sim_drive_zip(), "backseat", name="swerve-left (sim)")

    page.goto(f"{live_server.url}/rounds?project={project['id']}")
    expect(page.get_by_role("table", name="Rounds")).to_contain_text("No round yet")
    form = page.get_by_role("form", name="Start next round")
    expect(form.get_by_role("heading")).to_have_text("Start round 1")
    form.get_by_label("Preset").select_option("smoke")
    form.get_by_label("Rollouts").fill("2")
    form.get_by_label("At most (minutes in all)").fill("0.5")
    expect(form.get_by_label("The synthetic backseat driver")).to_be_checked()
    form.get_by_role("button", name="Start next round").click()

    rounds = page.get_by_role("table", name="Rounds")
    row = rounds.get_by_role("row", name=re.compile(r"^1 "))
    expect(row).to_contain_text("rounds 0")
    expect(row).to_contain_text("succeeded", timeout=240_000)
    expect(row).to_contain_text("labeled by the synthetic backseat driver")
    expect(page.get_by_role("img", name="Time lasted per round against labeled minutes")).to_be_visible()
    expect(form.get_by_role("heading")).to_have_text("Start round 2")
    expect(form.get_by_label("1", exact=True)).to_be_checked()  # round 1's labeled rollouts
    shot(page, screenshot, "rounds")

    # a snapshot can take or leave a round's drives at once
    page.goto(f"{live_server.url}/datasets?project={project['id']}")
    snap = page.get_by_role("form", name="New snapshot")
    expect(snap.get_by_role("group", name="Rounds")).to_be_visible()
    expect(snap.get_by_text("Drives (3 of 3)")).to_be_visible()
    snap.get_by_label("Round 1 (rollouts)").uncheck()
    expect(snap.get_by_text("Drives (1 of 3)")).to_be_visible()

    # the round's model, and BC on the same data, are on the leaderboard
    page.goto(f"{live_server.url}/models?project={project['id']}")
    board = page.get_by_role("table", name="Leaderboard")
    expect(board).to_contain_text("round 1: smoke")
    expect(board).to_contain_text("round 1: behavioral cloning on the same data")
    # and the rollouts are drives of round 1, labeled by the synthetic driver
    drives = page.request.get(f"{live_server.url}/api/projects/{project['id']}/drives").json()["items"]
    rollouts = [d for d in drives if d["meta"].get("round") == 1]
    assert len(rollouts) == 2 and all(d["meta"]["provenance"]["split"] == "train" for d in rollouts)
