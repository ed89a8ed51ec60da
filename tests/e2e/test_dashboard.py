"""The dashboard's main flow in real Chromium against the real server and Celery worker:
create a snapshot (seeing its feedback first) -> queue a tiny training job -> watch it
finish -> find the model on the leaderboard and play a trial video; then the team page on
the authors' two real labeling passes, and the admin page."""

from __future__ import annotations

import io
import re
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import expect

from tests.e2e.test_login import log_in

pytestmark = pytest.mark.browser


def sim_drive_zip() -> bytes:
    """A 20 s simulated swerving drive with camera frames and two synthetic annotators."""
    from backseat.sim.demonstrators import make_driver
    from backseat.sim.labeler import annotators, track_for_drive
    from backseat.sim.record import record, save_labels

    drive = record(make_driver("swerve", "left"), seconds=20, seed=0)
    track = track_for_drive(drive)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "swerve-left"
        drive.save(root)
        for a in annotators(2, seed=0):
            save_labels(root, a.name, drive, a.label(drive, track))
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w") as zf:
            for p in sorted(root.rglob("*")):
                if p.is_file():
                    zf.write(p, p.relative_to(root).as_posix())
    return buf.getvalue()


class Api:
    """The page's own session (cookie + CSRF header) for setting up data."""

    def __init__(self, page: Any, base: str) -> None:
        self.page, self.base = page, base
        csrf = next(c["value"] for c in page.context.cookies() if c["name"] == "backseat_csrf")
        self.headers = {"X-CSRF-Token": csrf}

    def post(self, path: str, **kw: Any) -> Any:
        r = self.page.request.post(self.base + path, headers=self.headers, timeout=60_000, **kw)
        assert r.ok, f"{path}: {r.status} {r.text()}"
        return r.json()


def upload(api: Api, project_id: int, filename: str, data: bytes, fmt: str, **form: str) -> Any:
    return api.post(
        f"/api/projects/{project_id}/drives",
        multipart={
            "file": {"name": filename, "mimeType": "application/octet-stream", "buffer": data},
            "format": fmt,
            **form,
        },
    )


def shot(page: Any, screenshot: Any, name: str) -> None:
    """The whole page, not just the viewport: these are the docs' pictures of each view."""
    page.wait_for_timeout(300)  # let the charts settle on their final width
    screenshot(page, name, full_page=True)


def queue_tiny(page: Any, preset: str, name: str) -> Any:
    """Queue a job from the form with a preset, shrunk to a few steps and two short trials;
    returns the job's detail card."""
    form = page.get_by_role("form", name="Queue training")
    form.get_by_role("button", name=re.compile(preset)).click()
    expect(form.get_by_role("button", name=re.compile(preset))).to_have_attribute("aria-pressed", "true")
    for label, value in [
        ("Epochs", "2"),
        ("Batch size", "32"),
        ("Max frames", "160"),
        ("Trials", "2"),
        ("Max seconds per trial", "8"),
        ("Job name", name),
    ]:
        form.get_by_label(label, exact=True).fill(value)
    form.get_by_role("button", name="Queue job").click()
    detail = page.get_by_role("heading", name=re.compile(rf"Job \d+: {name}"))
    expect(detail).to_be_visible()
    return page.locator("section.card", has=detail)


def test_snapshot_train_and_find_it_on_the_leaderboard(
    page: Any, live_server: Any, shared_data: Path, screenshot: Any
) -> None:
    page.set_viewport_size({"width": 1280, "height": 900})
    page.goto(live_server.url + "/login")
    log_in(page, live_server.username, live_server.password)
    expect(page.get_by_role("group", name="Account")).to_contain_text(live_server.username)
    api = Api(page, live_server.url)
    project = api.post("/api/projects", data={"name": "Swerves"})
    upload(api, project["id"], "swerve-left.zip", sim_drive_zip(), "backseat", name="swerve-left (sim)")
    authors = upload(
        api,
        project["id"],
        "swerve_left.csv",
        (shared_data / "swerve_left.csv").read_bytes(),
        "authors",
        name="authors swerve_left",
        annotator="authors pass 1",
    )
    api.post(
        f"/api/drives/{authors['id']}/labels/import",
        multipart={
            "file": {
                "name": "no_eps_swerve_left.csv",
                "mimeType": "text/csv",
                "buffer": (shared_data / "no_eps_swerve_left.csv").read_bytes(),
            },
            "annotator": "authors pass 2 (no eps)",
        },
    )

    # Datasets: the feedback of the chosen drives shows before the snapshot exists.
    page.goto(f"{live_server.url}/datasets?project={project['id']}")  # other tests made projects too
    form = page.get_by_role("form", name="New snapshot")
    form.get_by_label("authors swerve_left").uncheck()  # telemetry only: nothing to train on
    preview = page.get_by_role("figure", name="Preview: feedback of the chosen drives")
    expect(preview).to_contain_text("400 frames")
    expect(preview.get_by_role("img", name="Histogram of feedback values")).to_be_visible()
    form.get_by_label("Name").fill("swerve sim")
    form.get_by_label("Sampling (frames/s)").fill("10")
    form.get_by_role("button", name="Create snapshot").click()
    shown = page.get_by_role("figure", name="Feedback in “swerve sim”")
    expect(shown).to_contain_text("positive (f > 0)")
    expect(page.get_by_role("table", name="Snapshots")).to_contain_text("swerve sim")
    shot(page, screenshot, "dashboard-datasets")

    # Jobs: behavioral cloning and the paper's ReNeg preset, both made tiny so they finish in
    # seconds on a shared CPU.
    page.get_by_role("link", name="Train", exact=True).click()
    expect(page).to_have_url(re.compile(r"/jobs\?project=\d+&snapshot=\d+"))
    queue_tiny(page, "Behavioral cloning", "bc tiny")
    card = queue_tiny(page, r"ReNeg scalar \(paper\)", "scalar tiny")
    # the job's own badge (its evaluations, once they run, have theirs further down the card)
    expect(card.get_by_text("succeeded", exact=True).first).to_be_visible(timeout=60_000)
    expect(card.get_by_role("img", name="Training curve of the loss")).to_be_visible()
    expect(card.get_by_role("link", name="See it on the leaderboard")).to_be_visible()
    shot(page, screenshot, "dashboard-jobs")

    # Each training job queues its evaluation; both models show up on the leaderboard.
    jobs = page.get_by_role("table", name="Jobs")
    expect(jobs.get_by_role("row", name=re.compile(r"eval.*succeeded"))).to_have_count(2, timeout=60_000)
    card.get_by_role("link", name="See it on the leaderboard").click()
    board = page.get_by_role("table", name="Leaderboard")
    expect(board).to_contain_text("scalar tiny")
    # the presets train at the network's own rate (PilotNet: 1e-3), not the paper's 1e-5
    expect(board).to_contain_text("scalar α=1 lr=1e-3")
    expect(board).to_contain_text("BC lr=1e-3")
    expect(page.get_by_role("img", name=re.compile("Time lasted per configuration"))).to_be_visible()
    board.get_by_role("checkbox").first.check()
    board.get_by_role("checkbox").last.check()
    expect(page.get_by_role("heading", name="Side by side")).to_be_visible()
    expect(page.get_by_role("group", name=re.compile(r"^Model \d+$"))).to_have_count(2)
    trials = page.get_by_role("table", name="Trials on paper-like")
    expect(trials.get_by_role("row")).to_have_count(3)
    trials.get_by_role("button", name="Play trial 1").click()
    video = page.get_by_label("Trial 1 on paper-like")
    expect(video).to_be_visible()
    page.wait_for_function("document.querySelector('video.trial-video').readyState >= 2", timeout=15_000)
    assert page.evaluate("document.querySelector('video.trial-video').videoWidth") > 0
    shot(page, screenshot, "dashboard-models")

    # Team: progress, and the authors' two passes compared on the drive's timeline.
    page.goto(f"{live_server.url}/dashboard?project={project['id']}")
    drives = page.get_by_role("table", name="Drives")
    expect(drives.get_by_role("row", name=re.compile("authors swerve_left"))).to_contain_text("100%")
    page.get_by_role("button", name="Agreement on authors swerve_left").click()
    pairs = page.get_by_role("table", name="Agreement between annotators")
    expect(pairs).to_contain_text("authors pass 1 · authors pass 2 (no eps)")
    expect(page.get_by_role("img", name="Per-frame disagreement on the drive's timeline")).to_be_visible()
    ann = page.get_by_role("table", name="Annotators", exact=True)
    expect(ann).to_contain_text("synthetic-0")
    shot(page, screenshot, "dashboard-team")

    # Admin: a token is shown once and can be revoked.
    page.goto(live_server.url + "/admin")
    tokens = page.get_by_role("form", name="New API token")
    tokens.get_by_label("Token name").fill("ci script")
    tokens.get_by_role("button", name="Create token").click()
    expect(page.get_by_label("New token")).to_contain_text("bst_")
    expect(page.get_by_role("table", name="Users")).to_contain_text(live_server.username)
    shot(page, screenshot, "dashboard-admin")
    page.get_by_role("button", name="Revoke ci script").click()
    expect(page.get_by_role("table", name="API tokens")).to_contain_text("revoked")
