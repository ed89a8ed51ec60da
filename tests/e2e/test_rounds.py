"""Rounds in real Chromium against the real server and Celery worker: on a project with one
labeled simulated drive (round 0), an admin starts round 1 from the Rounds page with the
smoke preset and the synthetic labeler; the chain (snapshot, training and BC on the same data,
evaluation, rollouts on training tracks, synthetic labels) runs to the end, the round's model
is on the leaderboard, the chart plots it, and the next round offers rounds 0 and 1. Then two
trials of that model's evaluation are sent to labeling from the model page and an annotator
finds them in the queue and labels one."""

from __future__ import annotations

import re
import time
from typing import Any

import pytest
from playwright.sync_api import expect

from tests.e2e.test_dashboard import Api, shot, sim_drive_zip, upload
from tests.e2e.test_labeling import FAKE_GAMEPAD, INPUT
from tests.e2e.test_labeling import Api as Rest
from tests.e2e.test_login import log_in

pytestmark = pytest.mark.browser


def test_start_next_round_from_the_page_to_a_leaderboard_row(
    page: Any, browser: Any, live_server: Any, screenshot: Any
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

    # Send to labeling by hand: two trials of an evaluation, from the model page
    url, pid = live_server.url, project["id"]
    (rd,) = page.request.get(f"{url}/api/projects/{pid}/rounds").json()["items"]
    mid = rd["model"]["model_id"]
    rest = Rest(page, url)
    ev = rest.call("POST", f"/api/models/{mid}/evaluations", {"trials": 2, "max_seconds": 10, "video": False})
    deadline = time.monotonic() + 120
    while not rest.call("GET", f"/api/evaluations/{ev['id']}")["trial_rows"] and time.monotonic() < deadline:
        time.sleep(1)
    page.goto(f"{url}/models?project={pid}&model={mid}")
    send = page.get_by_role("form", name=f"Send evaluation {ev['id']} to labeling")
    send.get_by_label("Trials").fill("2")
    send.get_by_label("Round").fill("1")
    send.get_by_role("button", name="Send to labeling").click()
    expect(send.get_by_role("status")).to_contain_text("Queued: 2 trial(s)")

    def sent() -> list[dict[str, Any]]:
        items = page.request.get(f"{url}/api/projects/{pid}/drives").json()["items"]
        return [d for d in items if d["meta"].get("provenance", {}).get("evaluation_id") == ev["id"]]

    deadline = time.monotonic() + 120
    while len(sent()) < 2 and time.monotonic() < deadline:
        time.sleep(1)
    trials = sent()
    assert [d["meta"]["provenance"]["trial"] for d in trials] == [0, 1]

    # an annotator finds them in the queue and labels one
    name, password = f"ann-{time.time_ns()}", "annotator password"
    user = rest.call("POST", "/api/users", {"username": name, "password": password})
    rest.call("PUT", f"/api/projects/{pid}/members", {"user_id": user["id"]})
    for d in trials:
        rest.call("POST", f"/api/drives/{d['id']}/assignments", {"user_id": user["id"]})
    ctx = browser.new_context(viewport={"width": 1100, "height": 900})
    ann = ctx.new_page()
    ann.add_init_script(FAKE_GAMEPAD)
    ann.goto(url + "/login")
    log_in(ann, name, password)
    expect(ann.get_by_role("group", name="Account")).to_contain_text(name)
    Rest(ann, url).call("PUT", "/api/me/input-settings", INPUT)
    ann.goto(url + "/label")
    for d in trials:
        expect(ann.get_by_role("main")).to_contain_text(d["name"])
    ann.goto(f"{url}/label/{trials[0]['id']}")
    expect(ann.get_by_text("Input: gamepad")).to_be_visible()
    ann.evaluate("v => { window.__fakePad.axes[1] = v; }", 0.5)
    ann.keyboard.press("Space")
    expect(ann.get_by_role("button", name="Pause")).to_be_visible()
    time.sleep(1.0)
    ann.keyboard.press("Space")
    expect(ann.get_by_role("status", name="Save status")).to_have_text(
        "All corrections saved", timeout=15_000
    )
    labels = page.request.get(f"{url}/api/drives/{trials[0]['id']}/labels").json()["annotators"]
    assert len(labels.get(name, [])) > 0
    ctx.close()


def test_a_live_round_with_the_synthetic_intervener_from_the_page(
    page: Any, browser: Any, live_server: Any
) -> None:
    """Start next round, live, driven along by the human-like intervener: the worker drives its
    task, the round succeeds with its drive-along, and the Team page counts the intervener's
    takeovers and engaged minutes. An annotator's queue lists a people round's task, linking to
    the Drive page preset with its model, track and seed."""
    page.set_viewport_size({"width": 1280, "height": 900})
    page.goto(live_server.url + "/login")
    log_in(page, live_server.username, live_server.password)
    expect(page.get_by_role("group", name="Account")).to_contain_text(live_server.username)
    api = Api(page, live_server.url)
    project = api.post("/api/projects", data={"name": f"Live {time.time_ns()}"})
    pid = project["id"]
    upload(api, pid, "swerve-left.zip", sim_drive_zip(), "backseat", name="swerve-left (sim)")

    page.goto(f"{live_server.url}/rounds?project={pid}")
    form = page.get_by_role("form", name="Start next round")
    form.get_by_label("Preset").select_option("smoke")
    form.get_by_label("Live: drive along with the model and take over").check()
    expect(form.get_by_label("Rollouts")).to_be_hidden()  # a live round has no rollouts of its own
    form.get_by_label("Driven along by").select_option("human-like")
    form.get_by_label("Minutes each").fill("0.2")
    form.get_by_role("button", name="Start next round").click()
    row = page.get_by_role("table", name="Rounds").get_by_role("row", name=re.compile(r"^1 "))
    # (not "succeeded": BC's column says so once BC is trained)
    expect(row).to_contain_text("1 drive-along (", timeout=240_000)
    expect(row).to_contain_text("human-like intervener")

    page.goto(f"{live_server.url}/dashboard?project={pid}")
    team = page.get_by_role("table", name="Annotators")
    ivr = team.get_by_role("row", name=re.compile("synthetic:intervener-human-like"))
    expect(ivr).to_be_visible()
    (rd,) = page.request.get(f"{live_server.url}/api/projects/{pid}/rounds").json()["items"]
    drive = page.request.get(f"{live_server.url}/api/drives/{rd['drive_ids'][0]}").json()
    takeovers = drive["meta"]["drive_along"]["takeovers"]
    assert takeovers >= 1
    cells = ivr.get_by_role("cell")
    expect(cells.nth(cells.count() - 3)).to_have_text(
        str(takeovers)
    )  # takeovers, engaged minutes, last active
    expect(cells.nth(cells.count() - 2)).to_have_text("0.2")

    # a people round: the annotator's queue offers the task, linking to the Drive page preset
    rest = Rest(page, live_server.url)
    name, password = f"ann-{time.time_ns()}", "annotator password"
    user = rest.call("POST", "/api/users", {"username": name, "password": password})
    rest.call("PUT", f"/api/projects/{pid}/members", {"user_id": user["id"]})
    body = {"preset": "smoke", "labeler": "live", "annotator_ids": [user["id"]], "drive_along_minutes": 0.05}
    live = rest.call("POST", f"/api/projects/{pid}/rounds", body)
    deadline = time.monotonic() + 240
    while not rest.call("GET", f"/api/rounds/{live['id']}")["tasks"] and time.monotonic() < deadline:
        time.sleep(1)
    (task,) = rest.call("GET", f"/api/rounds/{live['id']}")["tasks"]
    ctx = browser.new_context(viewport={"width": 1100, "height": 900})
    ann = ctx.new_page()
    ann.goto(live_server.url + "/login")
    log_in(ann, name, password)
    expect(ann.get_by_role("group", name="Account")).to_contain_text(name)
    ann.goto(live_server.url + "/label")
    tasks = ann.get_by_role("table", name="Your drive-along tasks")
    link = tasks.get_by_role("link", name=re.compile(r"Drive along with model \d+"))
    expect(link).to_contain_text(f"track {task['track']} #{task['seed']}, 0.05 minutes")
    expect(link).to_have_attribute(
        "href",
        f"/drive?project={pid}&model={task['model_id']}&track={task['track']}&seed={task['seed']}&task={task['id']}",
    )
    # the link opens the Drive page preset for the task; the annotator drives along and saves
    link.click()
    expect(ann.get_by_role("note", name="Drive-along task")).to_contain_text("0.05 minutes")
    setup = ann.get_by_role("form", name="Choose a track")
    expect(setup.get_by_label("Seed")).to_have_value(str(task["seed"]))
    expect(setup.get_by_label("Seed")).to_be_disabled()
    setup.get_by_role("button", name="Drive along").click()
    ann.get_by_role("button", name="Start driving").click()
    # 3 s of the task's minutes end the recording (or the model leaves the road first)
    expect(ann.get_by_label("Drive state")).to_have_text("ended", timeout=30_000)
    ann.get_by_role("form", name="Save the drive").get_by_role("button", name="Save drive").click()
    expect(ann.get_by_label("Saved drive")).to_contain_text("with your labels", timeout=30_000)
    got = rest.call("GET", f"/api/drive-along-tasks/{task['id']}")
    assert len(got["drive_ids"]) == 1 and got["driven_s"] > 0, got
    rd = rest.call("GET", f"/api/rounds/{live['id']}")
    assert got["drive_ids"][0] in rd["drive_ids"]
    if got["completed_at"]:  # the whole 3 s driven: the round is done
        assert rd["status"] == "succeeded", rd["message"]
    ctx.close()
    if rd["status"] == "running":
        rest.call("POST", f"/api/rounds/{live['id']}/cancel")
