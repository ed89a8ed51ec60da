"""Faults while people label (issue 10), with real processes: the API server SIGKILLed and
restarted under three annotators in real Chromium, the browser's network gone for 30 s
(offline), requests that hang with no answer (a drop the browser does not notice), and a
session that expires or is revoked mid-labeling. Each ends with the same audit through the API and the
database: every played frame has exactly one stored correction per annotator, no batch or
sample stored twice, and the page's save indicator went "Unsaved" and came back to "All
corrections saved" by itself (no reload, no click).

The fake gamepad (an init script overriding ``Navigator.prototype.getGamepads``) is the one
stand-in: a headless browser has no gamepad. The stick holds one level before the fault,
another during it and a third after, so the audit also sees that the samples taken while
the server or the network was away are the ones stored."""

from __future__ import annotations

import contextlib
import re
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from playwright.sync_api import expect

from tests.conftest import wait_until
from tests.e2e.test_labeling import FAKE_GAMEPAD, INPUT, Api, current_frame, mapped_deg, simulated_drive_zip

pytestmark = [pytest.mark.browser, pytest.mark.slow]

# Raw stick levels: before, during and after the fault.
BEFORE, DURING, AFTER = 0.6, -0.4, 0.25
# Drive lengths at 20 fps. The kill's outage lasts as long as the API takes to start again
# (it imports torch: 6 s on an idle 2-core machine, 25 s under load), and labeling goes on
# through it, at 1x, so that drive is longer: 2 s at 2x, then up to 43 s of outage at 1x.
KILL_SECONDS, SHORT_SECONDS = 45.0, 15.0


def status(page: Any) -> Any:
    return page.get_by_role("status", name="Save status")


def state(page: Any) -> str:
    return status(page).get_attribute("data-state") or ""


def stick(page: Any, value: float) -> None:
    page.evaluate("v => { window.__fakePad.axes[1] = v; }", value)


def api_login(page: Any, base: str, username: str, password: str) -> Api:
    """Logs the page's context in through the API (the cookies land in the context)."""
    r = page.request.post(base + "/api/auth/login", data={"username": username, "password": password})
    assert r.ok, f"login {username}: {r.status} {r.text()}"
    return Api(page, base)


def ui_login(page: Any, username: str, password: str) -> None:
    page.get_by_label("Username").fill(username)
    page.get_by_label("Password").fill(password)
    page.get_by_role("button", name="Log in").click()


@pytest.fixture(scope="module")
def admin(browser: Any, restartable_server: Any) -> Iterator[Api]:
    context = browser.new_context()
    page = context.new_page()
    yield api_login(page, restartable_server.url, restartable_server.username, restartable_server.password)
    context.close()


@pytest.fixture(scope="module")
def drive_zip(tmp_path_factory: pytest.TempPathFactory) -> Callable[[float], bytes]:
    made: dict[float, bytes] = {}

    def get(seconds: float) -> bytes:
        if seconds not in made:
            made[seconds] = simulated_drive_zip(tmp_path_factory.mktemp("fault-drive"), seconds=seconds)
        return made[seconds]

    return get


@pytest.fixture
def annotators(browser: Any, restartable_server: Any, admin: Api, drive_zip: Any) -> Iterator[Any]:
    """make(k, drives=1, seconds): k annotators, each in their own browser context, logged in, with the
    test's input settings, each assigned drive i % drives of a new project, its page open
    on that drive with the player running at 2x."""
    contexts: list[Any] = []

    def make(
        k: int, drives: int = 1, seconds: float = SHORT_SECONDS, init_script: str | None = None
    ) -> list[dict[str, Any]]:
        tag = time.time_ns()
        project = admin.call("POST", "/api/projects", {"name": f"faults-{tag}"})
        ds = [
            admin.upload(f"/api/projects/{project['id']}/drives", drive_zip(seconds)) for _ in range(drives)
        ]
        people = []
        for i in range(k):
            name, password = f"ann{i}-{tag}", f"pw-{tag}-{i}"
            user = admin.call("POST", "/api/users", {"username": name, "password": password})
            admin.call("PUT", f"/api/projects/{project['id']}/members", {"user_id": user["id"]})
            d = ds[i % drives]
            admin.call("POST", f"/api/drives/{d['id']}/assignments", {"user_id": user["id"]})
            context = browser.new_context(viewport={"width": 1100, "height": 760})
            context.set_default_timeout(15_000)
            contexts.append(context)
            page = context.new_page()
            page.add_init_script(FAKE_GAMEPAD)
            if init_script:
                page.add_init_script(init_script)
            api = api_login(page, restartable_server.url, name, password)
            api.call("PUT", "/api/me/input-settings", INPUT)
            people.append(
                {"name": name, "password": password, "user_id": user["id"], "drive": d, "page": page}
            )
        for p in people:  # open the pages after the set-up, so they start close together
            page = p["page"]
            page.goto(f"{restartable_server.url}/label/{p['drive']['id']}")
            expect(page.get_by_role("heading", level=1, name=p["drive"]["name"])).to_be_visible()
            expect(page.get_by_text("Input: gamepad")).to_be_visible()
            for _ in range(3):  # 1x -> 1.25, 1.5, 2
                page.keyboard.press("]")
            expect(page.get_by_label("Speed", exact=True)).to_have_value("2")
        return people

    yield make
    for context in contexts:
        context.close()


def play(page: Any) -> None:
    page.keyboard.press("Space")
    expect(page.get_by_role("button", name="Pause")).to_be_visible()


def pause(page: Any) -> int:
    """Pauses (unless the drive already ended); returns the frame it stopped on."""
    if page.get_by_role("button", name="Pause").is_visible():
        page.keyboard.press("Space")
    expect(page.get_by_role("button", name="Play")).to_be_visible()
    time.sleep(0.15)  # the frame counter refreshes at 10 Hz
    return current_frame(page)


def audit(server: Any, admin: Api, person: dict[str, Any], last: int) -> list[float]:
    """What the server stored for one annotator who played frames 0..last in one stretch,
    stick at BEFORE, then DURING, then AFTER: returns the corrections."""
    d, name = person["drive"], person["name"]
    labels = admin.call("GET", f"/api/drives/{d['id']}/labels")["annotators"].get(name, [])
    history = admin.call("GET", f"/api/drives/{d['id']}/labels/history?start=0&count={d['n_frames']}")[
        "items"
    ]
    mine = [h for h in history if h["username"] == name]

    # Zero lost: every played frame has a correction (the paused frame may be one past the
    # counter, which refreshes at 10 Hz), nothing beyond.
    missing = [i for i, c in enumerate(labels[: last + 1]) if c is None]
    assert not missing, f"{name}: {len(missing)} played frames lost, first {missing[:10]}"
    assert all(c is None for c in labels[last + 2 :]), f"{name}: frames past {last} labeled"
    played = sum(c is not None for c in labels)

    # None duplicated: one stretch labels each frame once, so the history holds exactly one
    # sample per frame, every one current; a batch stored twice would show as a second
    # sample of a frame with the same client time under another seq.
    frames = sorted(h["frame"] for h in mine)
    assert frames == list(range(played)), f"{name}: history has {len(mine)} samples for {played} frames"
    assert all(h["current"] for h in mine)
    assert len({(h["frame"], h["client_t"]) for h in mine}) == len(mine)
    # ... and the database agrees: the stored batches add up to the samples, ids unique.
    rows = server.query(
        "SELECT b.client_batch_id, b.seq, b.n_samples FROM label_batches b "
        "JOIN labeling_passes p ON p.id = b.pass_id WHERE p.user_id = ? AND p.drive_id = ?",
        person["user_id"],
        d["id"],
    )
    assert sum(n for _, _, n in rows) == played, f"{name}: batches hold {sum(n for *_, n in rows)} samples"
    assert len({r[0] for r in rows}) == len(rows) and len({r[1] for r in rows}) == len(rows)

    # The samples of each phase are the ones stored, in order (frames skipped at a level
    # change are interpolated between two levels).
    levels = [mapped_deg(v, INPUT) for v in (BEFORE, DURING, AFTER)]
    got = [c for c in labels if c is not None]
    assert got[0] == pytest.approx(levels[0]), f"{name}: first frame {got[0]}"
    lo, hi = min(levels) - 1e-6, max(levels) + 1e-6
    assert all(lo <= c <= hi for c in got)
    return got


def phases(got: list[float], *levels: float) -> list[list[int]]:
    """Indices where the corrections hold each level."""
    return [
        [i for i, c in enumerate(got) if c == pytest.approx(mapped_deg(v, INPUT), abs=1e-4)] for v in levels
    ]


def test_api_killed_and_restarted_while_three_annotators_label(
    restartable_server: Any, admin: Api, annotators: Any
) -> None:
    server = restartable_server
    t0 = time.monotonic()
    people = annotators(3, drives=2, seconds=KILL_SECONDS)  # two on one drive, the third on another
    setup = time.monotonic() - t0
    pages = [p["page"] for p in people]
    for page in pages:
        stick(page, BEFORE)
    for page in pages:
        play(page)
    for page in pages:
        wait_until(lambda page=page: current_frame(page) >= 30, 20, "playing before the kill")
        wait_until(lambda page=page: state(page) != "unsaved", 10, "saving before the kill")

    t_kill = time.monotonic()
    server.kill()
    for page in pages:
        stick(page, DURING)
        # Down to 1x for the outage (a segment keeps going through speed changes): the
        # restart under load can take half a minute, and the drive must outlast it.
        for _ in range(3):
            page.keyboard.press("[")
    for page in pages:  # the indicator says so while the server is gone
        expect(status(page)).to_contain_text("Unsaved", timeout=15_000)
    shown = time.monotonic() - t_kill
    startup = server.start()
    outage = time.monotonic() - t_kill
    at_restart = [current_frame(page) for page in pages]
    for page in pages:
        stick(page, AFTER)

    # Recovery by itself while labeling goes on: the next retry (backoff) saves again.
    for page in pages:
        wait_until(lambda page=page: state(page) != "unsaved", 45, "the indicator leaves Unsaved", every=0.2)
    recovered = time.monotonic() - t_kill - outage
    n = people[0]["drive"]["n_frames"]
    for page, f in zip(pages, at_restart, strict=True):
        wait_until(lambda page=page, f=f: current_frame(page) >= min(n - 1, f + 30), 20, "playing after")
    lasts = [pause(page) for page in pages]
    for page in pages:
        expect(status(page)).to_have_text("All corrections saved", timeout=30_000)

    print(
        f"\nset-up {setup:.1f} s; kill: Unsaved shown after {shown:.1f} s; "
        f"restart took {startup:.1f} s (outage {outage:.1f} s); "
        f"saving again {recovered:.1f} s after the restart; frames at the restart {at_restart}, "
        f"paused at {lasts}"
    )
    for person, last in zip(people, lasts, strict=True):
        got = audit(server, admin, person, last)
        before, during, after = phases(got, BEFORE, DURING, AFTER)
        assert during, f"{person['name']}: no sample from the outage stored"
        assert max(before) < min(during)
        if at_restart[people.index(person)] < n - 1:  # else the drive ended before the restart
            assert after, f"{person['name']}: no sample from after the restart stored"
            assert max(during) < min(after)


def test_network_gone_for_30_s(restartable_server: Any, admin: Api, annotators: Any) -> None:
    server = restartable_server
    (person,) = annotators(1)
    page = person["page"]
    stick(page, BEFORE)
    play(page)
    wait_until(lambda: current_frame(page) >= 30, 20, "playing before the drop")

    t_off = time.monotonic()
    page.context.set_offline(True)
    stick(page, DURING)
    expect(status(page)).to_contain_text("Unsaved", timeout=15_000)
    # Labeling goes on offline; then the rest of the 30 s with the drive paused.
    f_off = current_frame(page)
    wait_until(lambda: current_frame(page) >= f_off + 60, 20, "playing offline")
    last = pause(page)
    buffered = status(page).inner_text()
    wait_until(lambda: time.monotonic() - t_off >= 30, 31, "30 s offline", every=0.5)
    assert "Unsaved" in status(page).inner_text()
    page.context.set_offline(False)
    t_on = time.monotonic()
    expect(status(page)).to_have_text("All corrections saved", timeout=45_000)
    print(f"\noffline {t_on - t_off:.1f} s ({buffered}); saved {time.monotonic() - t_on:.1f} s after")

    got = audit(server, admin, person, last)
    before, during, _ = phases(got, BEFORE, DURING, AFTER)
    assert during and max(before) < min(during)


@pytest.mark.parametrize("how", ["expired", "revoked"])
def test_session_expires_mid_labeling(restartable_server: Any, admin: Api, annotators: Any, how: str) -> None:
    server = restartable_server
    (person,) = annotators(1)
    page = person["page"]
    stick(page, BEFORE)
    play(page)
    wait_until(lambda: current_frame(page) >= 30, 20, "playing before the expiry")
    stick(page, DURING)
    time.sleep(0.2)  # a few frames at the new level
    # The session ends on the server while playing: its time is up, or it is revoked (the row
    # is gone, as after a logout elsewhere or an admin's revocation).
    if how == "expired":
        changed = server.sql(
            "UPDATE browser_sessions SET expires_at = '2000-01-01 00:00:00.000000' WHERE user_id = ?",
            person["user_id"],
        )
    else:
        changed = server.sql("DELETE FROM browser_sessions WHERE user_id = ?", person["user_id"])
    assert changed >= 1

    # The app keeps the samples and sends the browser to the login page on the first 401;
    # the last frame the counter showed before that is the least that must be stored.
    seen = 0

    def on_login() -> bool:
        nonlocal seen
        if "/login" in page.url:
            return True
        with contextlib.suppress(Exception):  # the page is changing
            seen = max(seen, int(page.get_by_label("Current frame").inner_text(timeout=300)))
        return False

    wait_until(on_login, 20, "sent to the login page", every=0.05)
    assert f"next=%2Flabel%2F{person['drive']['id']}" in page.url
    ui_login(page, person["name"], person["password"])
    # Back on the drive in the same tab, the buffer goes first.
    try:
        expect(page.get_by_role("heading", level=1, name=person["drive"]["name"])).to_be_visible(
            timeout=30_000
        )
    except AssertionError as exc:
        raise AssertionError(
            f"not back on the drive: {page.url}\n{page.locator('body').inner_text()[:600]}"
        ) from exc
    expect(status(page)).to_have_text("All corrections saved", timeout=30_000)

    d = person["drive"]
    labels = admin.call("GET", f"/api/drives/{d['id']}/labels")["annotators"][person["name"]]
    last = max(i for i, c in enumerate(labels) if c is not None)
    # The frame on screen at the instant the session ended may not have been polled yet, and
    # an unpolled frame gets no sample (rule 4 of sampler.ts); every frame before it must be
    # stored. (Seen in 2 of ~10 runs under load: the counter one frame ahead of the last sample.)
    assert last >= seen - 1, f"frames up to {seen} were on screen, stored up to {last}"
    print(f"\nsession {how} at frame ~{seen}; stored 0..{last}")
    got = audit(server, admin, person, last)
    before, during, _ = phases(got, BEFORE, DURING, AFTER)
    assert during and max(before) < min(during)


def test_requests_hang_while_the_network_is_gone(
    restartable_server: Any, admin: Api, annotators: Any
) -> None:
    """A drop the browser does not notice (packets vanish, the connection stays half-open):
    every /api request hangs with no answer and no error, and navigator.onLine stays true.
    The POST that hangs must be given up (sender.ts, timeoutMs) so the page says Unsaved and
    retries; before that fix it said "Saving…" and sent nothing more for as long as the
    request hung."""
    server = restartable_server
    (person,) = annotators(1)
    page = person["page"]
    stick(page, BEFORE)
    play(page)
    wait_until(lambda: current_frame(page) >= 30, 20, "playing before the drop")

    held: list[Any] = []
    t_drop = time.monotonic()
    page.route("**/api/**", held.append)  # never answered while the network is gone
    stick(page, DURING)
    expect(status(page)).to_contain_text("Unsaved", timeout=25_000)
    shown = time.monotonic() - t_drop
    f = current_frame(page)
    # The chunk requests hang too: once the frames fetched ahead run out, playback waits for
    # them (and records nothing) instead of running on without a picture.
    waiting = page.get_by_role("alert", name="Frames")
    wait_until(
        lambda: current_frame(page) >= min(person["drive"]["n_frames"] - 1, f + 20) or waiting.is_visible(),
        20,
        "playing, or waiting for the frames",
    )
    last = pause(page)
    page.unroute("**/api/**")
    for route in held:  # the network is back: what hung ends as a reset connection
        with contextlib.suppress(Exception):
            route.abort("connectionreset")
    t_back = time.monotonic()
    expect(status(page)).to_have_text("All corrections saved", timeout=45_000)
    print(
        f"\nhanging requests: Unsaved after {shown:.1f} s, {len(held)} requests held; "
        f"saved {time.monotonic() - t_back:.1f} s after the network came back"
    )
    got = audit(server, admin, person, last)
    before, during, _ = phases(got, BEFORE, DURING, AFTER)
    assert during and max(before) < min(during)


def test_another_annotator_logging_in_on_the_same_tab_sees_only_their_labels(annotators: Any) -> None:
    """A shared labeling machine: one annotator logs out and the next logs in in the same
    tab (no reload). The page once kept the first one's name and showed their corrections."""
    first, second = annotators(2)
    page = first["page"]
    stick(page, BEFORE)
    play(page)
    wait_until(lambda: current_frame(page) >= 20, 20, "playing")
    pause(page)
    expect(status(page)).to_have_text("All corrections saved", timeout=30_000)
    n_frames = first["drive"]["n_frames"]
    expect(page.get_by_text(f"Labeled 0 of {n_frames} frames")).to_have_count(0)
    page.get_by_role("button", name="Log out").click()
    expect(page).to_have_url(re.compile(r"/login"))
    ui_login(page, second["name"], second["password"])
    page.evaluate(
        "path => { history.pushState({}, '', path); dispatchEvent(new PopStateEvent('popstate')); }",
        f"/label/{second['drive']['id']}",
    )
    expect(page.get_by_role("heading", level=1, name=second["drive"]["name"])).to_be_visible()
    expect(page.get_by_text(f"Labeled 0 of {n_frames} frames")).to_be_visible()


# Every chunk fetch the page makes, with its status (0: no answer) and the browser's clock
# (ms since the epoch, the clock of the samples' client_t) when the answer came.
CHUNK_LOG = """
(() => {
  const log = (window.__chunkLog = []);
  const orig = window.fetch.bind(window);
  window.fetch = async (input, init) => {
    const url = typeof input === "string" ? input : input.url;
    const m = /\\/api\\/drives\\/\\d+\\/chunks\\/(\\d+)/.exec(url);
    const start = Date.now();
    try {
      const r = await orig(input, init);
      if (m) log.push({ chunk: +m[1], status: r.status, start, end: Date.now() });
      return r;
    } catch (e) {
      if (m) log.push({ chunk: +m[1], status: 0, start, end: Date.now() });
      throw e;
    }
  };
})();
"""
FAULT_SECONDS = 10.0


@pytest.mark.parametrize("how", ["offline", "503"])
def test_chunks_failing_for_10_s_pause_playback_and_recording(
    restartable_server: Any, admin: Api, annotators: Any, how: str, screenshot: Any
) -> None:
    """Frames are fetched ~4 s ahead; when chunk requests fail for longer than that, the
    picture must not freeze while the counter and recording go on (the fault of issue 16:
    ~213 corrections stored for frames nobody saw, ~124 requests/s). Playback waits on the
    last frame shown, says so, records nothing, retries with backoff and goes on by itself."""
    server = restartable_server
    (person,) = annotators(1, seconds=20.0, init_script=CHUNK_LOG)
    page, d = person["page"], person["drive"]
    for _ in range(3):  # 2x -> 1x: the drive outlasts the fault
        page.keyboard.press("[")
    expect(page.get_by_label("Speed", exact=True)).to_have_value("1")
    chunk_frames = admin.call("GET", f"/api/drives/{d['id']}/chunks")["chunk_frames"]
    banner = page.get_by_role("alert", name="Frames")

    stick(page, BEFORE)
    play(page)
    wait_until(lambda: current_frame(page) >= 30, 20, "playing before the fault")
    stick(page, DURING)
    t_fault = page.evaluate("Date.now()")
    if how == "offline":
        page.context.set_offline(True)
    else:
        page.route("**/api/drives/*/chunks/*", lambda route: route.fulfill(status=503, body="busy"))
    # The frames fetched ahead run out: playback waits on the last one, and says why.
    reason = "no connection to the server" if how == "offline" else "HTTP 503"
    expect(banner).to_contain_text(f"Frames unavailable ({reason})", timeout=FAULT_SECONDS * 1000)
    expect(banner).to_contain_text("no corrections are recorded")
    if how == "503":
        screenshot(page, "labeling-frames-unavailable")
    expect(page.get_by_role("button", name="Pause")).to_be_visible()  # still "playing"
    held = current_frame(page)
    t_hold = page.evaluate("Date.now()")  # waiting from here on (the frames fetched ahead lasted this long)
    time.sleep(1.0)
    assert current_frame(page) == held, "the frame counter ran on while the picture waited"
    if how == "503":  # the corrections reached the server: the badge says so, truthfully
        expect(status(page)).to_have_text("All corrections saved", timeout=10_000)
    wait_until(
        lambda: page.evaluate("Date.now()") - t_fault >= FAULT_SECONDS * 1000, 11, "the fault", every=0.2
    )
    log = page.evaluate("window.__chunkLog")
    during = [x for x in log if x["start"] >= t_fault]
    assert current_frame(page) == held
    if how == "offline":
        page.context.set_offline(False)
    else:
        page.unroute("**/api/drives/*/chunks/*")
    t_back = time.monotonic()
    stick(page, AFTER)
    expect(banner).to_have_count(0, timeout=15_000)  # back by itself: the next retry is <= 5 s away
    resumed = time.monotonic() - t_back
    wait_until(lambda: current_frame(page) >= held + 40, 20, "playing after the fault")
    last = pause(page)
    expect(status(page)).to_have_text("All corrections saved", timeout=30_000)

    # Bounded request rate: backoff, not a try per animation frame (was ~50-120/s).
    rate = len(during) / FAULT_SECONDS
    print(
        f"\n{how}: held on frame {held}; {len(during)} chunk requests in {FAULT_SECONDS:.0f} s "
        f"({rate:.1f}/s); playing again {resumed:.1f} s after the fault ended; paused at {last}"
    )
    assert rate <= 2.0, f"{len(during)} chunk requests in {FAULT_SECONDS:.0f} s"

    got = audit(server, admin, person, last)
    before, during_fault, after = phases(got, BEFORE, DURING, AFTER)
    assert during_fault and after and max(before) < min(during_fault) and max(during_fault) < min(after)
    # No sample for a frame that was not displayed: each frame's chunk had arrived (200)
    # before the frame's sample was taken (client_t: when it came on screen).
    arrived: dict[int, int] = {}
    for x in page.evaluate("window.__chunkLog"):
        if x["status"] == 200:
            arrived.setdefault(x["chunk"], x["end"])
    history = admin.call("GET", f"/api/drives/{d['id']}/labels/history?start=0&count={d['n_frames']}")
    mine = [h for h in history["items"] if h["username"] == person["name"]]
    undisplayed = [
        h["frame"]
        for h in mine
        if h["frame"] // chunk_frames not in arrived
        or h["client_t"] * 1000 < arrived[h["frame"] // chunk_frames]
    ]
    assert not undisplayed, f"{len(undisplayed)} samples for frames not on screen, first {undisplayed[:10]}"
    # ... and none was taken while playback waited: from the hold (the banner up, the counter
    # on `held`) to the end of the fault. How long the frames fetched ahead last depends on the
    # machine's speed, so the wait starts where the page held, not at a fixed time.
    in_wait = [h["frame"] for h in mine if t_hold <= h["client_t"] * 1000 <= t_fault + FAULT_SECONDS * 1000]
    assert not in_wait, f"samples taken while playback waited: {in_wait[:10]}"
    assert max(h["frame"] for h in mine if h["client_t"] * 1000 < t_fault + FAULT_SECONDS * 1000) <= held
