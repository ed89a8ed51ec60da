"""The Drive page on loopback (targets: input-to-frame latency p95 <= 100 ms; 0 dropped frames
in the saved drive at 20 Hz; with ``--drive-along``, takeover input-to-applied p95 <= 60 ms).

A real server (uvicorn, SQLite, a temporary data dir, as ``make run`` serves it) and Debian's
Chromium through Playwright with a fake gamepad. The bench drives the page like a person
would: at every gamepad poll the fake stick is moved toward the road from the last frame the
page drew (lateral offset, heading), with a little dither so the stick changes all the time. Latency
is measured by the page itself (``window.__backseatDrive``, frontend/src/lib/driving/
protocol.ts): from the animation frame that read a new stick value (and sent it) to the
drawing of the first frame the server stepped with it. So it includes the gamepad poll, the
socket both ways, the wait for the server's next 50 ms tick, rendering, JPEG encoding and
decoding, and drawing. Then the drive is saved and its frames read back through the API:
dropped frames = steps of simulated time without a frame (t must go 0, 0.05, 0.10, ...).

    .venv/bin/python bench/browser_drive_latency.py --seconds 30

``--drive-along``: a model of the project steers (one that steers straight ahead, installed
as a job registers one) and the page's fake gamepad takes the wheel every 1.3-1.9 s (at
random, so that presses fall at every phase of the server's clock): it holds the takeover
button for 0.5 s while its stick steers toward the road, then lets go (the model steers again
after the 0.3 s hold). Takeover latency is measured by the page too: from the
animation frame that read the button press (and sent it) to the drawing of the first frame
whose header says the person steered the step that made it, so it is input-to-applied as the
person sees it: the poll, the socket, the wait for the next tick (the takeover is applied on
the first step after the input arrives), the step, encoding, decoding and drawing. The model's
forward per step (measured on the server, sent in each header) is reported beside it.

Figures go to bench/results/browser_drive_latency.txt (appended, with the date, the mode and
the load).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.e2e.conftest import CHROMIUM_ARGS, migrate_and_create_admin, server_env  # noqa: E402
from tests.e2e.test_drive import add_model  # noqa: E402
from tests.e2e.test_labeling import FAKE_GAMEPAD, Api, log_in  # noqa: E402

OUT = ROOT / "bench" / "results" / "browser_drive_latency.txt"
FPS = 20.0
# A driver inside the page: the fake gamepad's stick is computed at every poll from the last
# frame the page drew (steer toward the road's middle and along it), plus a dither that flips
# every 100 ms so the stick never rests. Inside the page, no test-harness round trip adds load.
DRIVER = """
(() => {
  const raw = (v) => Math.sign(v) * (0.05 + 0.95 * Math.min(1, Math.abs(v)));  // undo the default dead zone
  const base = Navigator.prototype.getGamepads;
  Navigator.prototype.getGamepads = function () {
    const s = window.__backseatDrive, h = s && s.last;
    const dither = Math.floor(performance.now() / 100) % 2 ? 0.06 : -0.06;
    const v = h ? Math.max(-1, Math.min(1, -0.15 * h.lateral + 1.5 * h.heading_error)) + dither : 0;
    window.__fakePad.axes[0] = raw(v);
    return base.call(this);
  };
})();
"""


# Drive-along: the fake gamepad holds the takeover button (5, the default) for HOLD ms while its
# stick steers toward the road, then rests 0.8-1.4 s (stick at rest, no button). The rest is
# drawn at random so that presses fall at every phase of the server's 50 ms clock: a fixed
# period that is a multiple of the step (1.3 s = 26 steps) would time the same phase each time.
ALONG_DRIVER = """
(() => {
  const HOLD = 500, BUTTON = 5;
  let pressAt = 1000, releaseAt = 1000 + HOLD;
  const base = Navigator.prototype.getGamepads;
  Navigator.prototype.getGamepads = function () {
    const now = performance.now();
    if (now >= releaseAt) {
      pressAt = now + 800 + 600 * Math.random();
      releaseAt = pressAt + HOLD;
    }
    const held = now >= pressAt;
    const s = window.__backseatDrive, h = s && s.last;
    const v = held && h ? -0.15 * h.lateral + 1.5 * h.heading_error : 0;
    window.__fakePad.axes[0] = Math.max(-1, Math.min(1, v));
    const pads = base.call(this);
    if (pads[0])
      pads[0].buttons = Array.from({ length: 16 }, (_, i) => {
        const p = held && i === BUTTON;
        return { pressed: p, touched: p, value: p ? 1 : 0 };
      });
    return pads;
  };
})();
"""
ALONG_SETTINGS = {"axis": 0, "dead_zone": 0.0, "takeover_hold_s": 0.3, "takeover_button": 5}


class Server:
    url: str
    username: str
    password: str
    data_dir: Path


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_server(data: Path) -> tuple[subprocess.Popen[bytes], Server]:
    dist = ROOT / "frontend" / "dist"
    if not (dist / "index.html").is_file():
        raise SystemExit("frontend/dist is not built: npm --prefix frontend run build")
    env = server_env(data, dist)
    srv = Server()
    srv.username, srv.password = "bench", migrate_and_create_admin(env, "bench")
    srv.data_dir = data
    port = free_port()
    srv.url = f"http://127.0.0.1:{port}"
    cmd = [sys.executable, "-m", "uvicorn", "backend.main:app", "--host", "127.0.0.1", "--port", str(port)]
    log = open(data / "api.log", "wb")  # noqa: SIM115 - closed with the process
    proc = subprocess.Popen(
        cmd + ["--log-level", "warning"], cwd=ROOT, env=env, stdout=log, stderr=log, start_new_session=True
    )
    deadline = time.time() + 60
    while time.time() < deadline:
        try:
            urllib.request.urlopen(srv.url + "/api/health", timeout=2)
            return proc, srv
        except OSError:
            time.sleep(0.3)
    raise SystemExit(f"the server did not start: {(data / 'api.log').read_text()[-2000:]}")


def drive(page: Any, srv: Server, *, seconds: float, track: str, seed: int, along: bool) -> dict[str, Any]:
    page.add_init_script(FAKE_GAMEPAD)
    page.add_init_script(ALONG_DRIVER if along else DRIVER)
    log_in(page, srv)
    api = Api(page, srv.url)
    pid = api.call("POST", "/api/projects", {"name": "bench"})["id"]
    if along:
        model_id = add_model(srv, pid, "straight")
        api.call("PUT", "/api/me/input-settings", ALONG_SETTINGS)
    page.goto(f"{srv.url}/drive?project={pid}")
    form = page.get_by_role("form", name="Choose a track")
    if along:
        form.get_by_label("Driver").select_option(label=f"Drive along with straight (#{model_id})")
    form.get_by_label("Track").select_option(track)
    form.get_by_label("Seed").fill(str(seed))
    form.get_by_role("button", name="Drive along" if along else "Drive", exact=True).click()
    page.get_by_role("button", name="Start driving").click()
    state = page.get_by_label("Drive state")
    state.filter(has_text="running").wait_for(timeout=15_000)
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds and state.inner_text() != "ended":
        time.sleep(0.5)
    ended = state.inner_text()
    if ended == "running":
        page.keyboard.press("Space")
        state.filter(has_text="paused").wait_for()
    stats = page.evaluate(
        "() => { const s = window.__backseatDrive;"
        " return {latencies: s.latencies, shown: s.framesShown, late: s.lateFrames,"
        " takeovers: s.takeoverLatencies, model_ms: s.modelMs}; }"
    )
    form = page.get_by_role("form", name="Save the drive")
    form.get_by_role("button", name="Save drive").click()
    page.get_by_label("Saved drive").wait_for(timeout=60_000)
    d = api.call("GET", f"/api/projects/{pid}/drives")["items"][0]
    frames = api.call("GET", f"/api/drives/{d['id']}/frames?count={d['n_frames']}")["items"]
    return {"stats": stats, "drive": d, "frames": frames, "ended": ended, "wall_s": time.monotonic() - t0}


def pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, max(0, int(-(-q * len(s) // 100)) - 1))]


def summary(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    return {f"p{q}": round(pct(values, q), 1) for q in (50, 95, 99)} | {"max": round(max(values), 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--track", default="easy")
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--drive-along", action="store_true", help="a model drives; time the takeovers")
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="backseat-drive-bench-") as tmp:
        proc, srv = start_server(Path(tmp))
        try:
            with sync_playwright() as pw:
                browser = pw.chromium.launch(
                    executable_path="/usr/bin/chromium", headless=True, args=CHROMIUM_ARGS
                )
                page = browser.new_context(viewport={"width": 1280, "height": 800}).new_page()
                page.set_default_timeout(15_000)
                r = drive(
                    page, srv, seconds=args.seconds, track=args.track, seed=args.seed, along=args.drive_along
                )
                browser.close()
        finally:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(10)
    lat = r["stats"]["latencies"]
    t = [f["t"] for f in r["frames"]]
    n = len(t)
    steps = round((t[-1] - t[0]) * FPS) + 1 if n else 0
    gaps = [round((b - a) * FPS) - 1 for a, b in zip(t, t[1:], strict=False)]
    dropped = steps - n + sum(g for g in gaps if g < 0)  # a negative gap would be a duplicate
    result: dict[str, Any] = {
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "mode": "drive-along" if args.drive_along else "drive",
        "track": args.track,
        "seed": args.seed,
        "seconds_driven": round(r["wall_s"], 1),
        "ended": r["ended"],
        "inputs_timed": len(lat),
        "latency_ms": {
            "p50": round(pct(lat, 50), 1),
            "p95": round(pct(lat, 95), 1),
            "p99": round(pct(lat, 99), 1),
            "max": round(max(lat), 1),
        },
        "frames_shown": r["stats"]["shown"],
        "frames_shown_late": r["stats"]["late"],
        "saved_frames": n,
        "sim_steps": steps,
        "dropped_frames": dropped,
        "loadavg_before": [round(x, 2) for x in load_before],
        "loadavg_after": [round(x, 2) for x in os.getloadavg()],
        "cpus": os.cpu_count(),
    }
    ok = result["latency_ms"]["p95"] <= 100 and dropped == 0
    targets = "p95 <= 100 ms, 0 dropped"
    if args.drive_along:
        took, ms = r["stats"]["takeovers"], r["stats"]["model_ms"]
        result["takeovers_timed"] = len(took)
        result["takeover_ms"] = summary(took)
        result["model_forward_ms"] = summary(ms)
        result["interventions"] = (r["drive"]["meta"].get("interventions") or {}).get("count")
        ok = ok and bool(took) and result["takeover_ms"]["p95"] <= 60
        targets += ", takeover p95 <= 60 ms"
    line = json.dumps(result)
    print(line)
    print(f"targets ({targets}):", "MET" if ok else "NOT MET")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "a") as fh:
        fh.write(line + "\n")


if __name__ == "__main__":
    main()
