"""Logging in through the page, in real Chromium against the real server."""

from __future__ import annotations

import re
from typing import Any

import pytest
from playwright.sync_api import expect

pytestmark = pytest.mark.browser

NAV = ["Label", "Dashboard", "Datasets", "Jobs", "Models", "Admin"]
COMPONENTS = ["database", "broker", "storage", "workers"]


def log_in(page: Any, username: str, password: str) -> None:
    page.get_by_label("Username").fill(username)
    page.get_by_label("Password").fill(password)
    page.get_by_role("button", name="Log in").click()


def test_login_shows_the_shell_with_the_user(page: Any, live_server: Any, screenshot: Any) -> None:
    # A deep link while logged out lands on the login page and remembers where it was going.
    page.goto(live_server.url + "/datasets")
    expect(page).to_have_url(re.compile(r"/login\?next=%2Fdatasets$"))
    expect(page.get_by_role("heading", name="Log in to Backseat")).to_be_visible()
    health = page.get_by_role("region", name="System health")
    for name in COMPONENTS:
        expect(health.get_by_role("row", name=re.compile(name, re.I))).to_contain_text("ok")
    screenshot(page, "login")

    log_in(page, live_server.username, "not-the-password")
    expect(page.get_by_role("alert")).to_have_text("wrong username or password")
    expect(page).to_have_url(re.compile(r"/login"))

    log_in(page, live_server.username, live_server.password)
    expect(page).to_have_url(live_server.url + "/datasets")
    expect(page.get_by_role("heading", name="Datasets", level=1)).to_be_visible()
    expect(page.get_by_role("group", name="Account")).to_contain_text(f"Signed in as {live_server.username}")
    nav = page.get_by_role("navigation", name="Main")
    for name in NAV:
        expect(nav.get_by_role("link", name=name)).to_be_visible()
    expect(nav.get_by_role("link", name="Datasets")).to_have_attribute("aria-current", "page")

    page.get_by_role("link", name="Backseat").click()
    expect(page).to_have_url(live_server.url + "/")
    expect(page.get_by_role("status").filter(has_text="All systems ok")).to_be_visible()
    for name in COMPONENTS:
        expect(page.get_by_role("row", name=re.compile(name, re.I))).to_contain_text("ok")
    screenshot(page, "shell")

    # The session survives a reload and lives only in an http-only cookie.
    page.reload()
    expect(page.get_by_role("group", name="Account")).to_contain_text(live_server.username)
    cookies = {c["name"]: c for c in page.context.cookies()}
    assert cookies["backseat_session"]["httpOnly"] is True
    assert "backseat_session" not in page.evaluate("document.cookie")
    assert page.evaluate("window.localStorage.length") == 0


def test_logout_ends_the_session(page: Any, live_server: Any) -> None:
    page.goto(live_server.url + "/login")
    log_in(page, live_server.username, live_server.password)
    expect(page.get_by_role("group", name="Account")).to_contain_text(live_server.username)

    # Logout is a POST: it only succeeds if the client sent the CSRF header.
    page.get_by_role("button", name="Log out").click()
    expect(page.get_by_role("heading", name="Log in to Backseat")).to_be_visible()
    assert "backseat_session" not in {c["name"] for c in page.context.cookies()}

    page.goto(live_server.url + "/jobs")
    expect(page).to_have_url(re.compile(r"/login\?next=%2Fjobs$"))


def test_fresh_load_titles_and_next_steps(page: Any, live_server: Any, screenshot: Any) -> None:
    """No console error on a fresh load (it once asked /api/auth/me with no session: a 401),
    a title per page, the admin's getting-started checklist, and empty states that are no
    errors (Datasets with no snapshot, Jobs pointing to Datasets)."""
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.goto(live_server.url + "/")
    expect(page).to_have_title("Log in · Backseat")
    log_in(page, live_server.username, live_server.password)
    expect(page).to_have_title("Overview · Backseat")
    steps = page.get_by_role("list", name="Getting started")
    expect(steps).to_be_visible()
    expect(steps.get_by_role("listitem").first).to_be_visible()
    expect(steps.get_by_role("listitem").last).to_contain_text("round")  # the last step: rounds
    screenshot(page, "overview-admin")
    r = page.request.post(
        live_server.url + "/api/projects",
        data={"name": f"empty-{page.evaluate('Date.now()')}"},
        headers={
            "X-CSRF-Token": next(c["value"] for c in page.context.cookies() if c["name"] == "backseat_csrf")
        },
    )
    assert r.ok, r.text()
    pid = r.json()["id"]
    page.goto(f"{live_server.url}/datasets?project={pid}")
    expect(page).to_have_title("Datasets · Backseat")
    expect(page.get_by_text("No snapshots yet.")).to_be_visible()
    expect(page.get_by_text("Something went wrong")).to_have_count(0)
    page.goto(f"{live_server.url}/jobs?project={pid}")
    expect(page).to_have_title("Jobs · Backseat")
    note = page.get_by_role("note")
    expect(note).to_contain_text("No dataset snapshot is ready")
    note.get_by_role("link", name="Make a snapshot first").click()
    expect(page).to_have_title("Datasets · Backseat")
    page.goto(f"{live_server.url}/rounds?project={pid}")
    expect(page).to_have_title("Rounds · Backseat")
    expect(page.get_by_role("table", name="Rounds")).to_contain_text("No round yet")
    assert not errors, errors
