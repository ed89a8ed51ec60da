"""The Drive page on loopback (targets: input-to-frame latency p95 <= 100 ms; 0 dropped frames
in the saved drive at 20 Hz).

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

Figures go to bench/results/browser_drive_latency.txt (appended, with the date and load).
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


class Server:
    url: str
    username: str
    password: str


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


def drive(page: Any, srv: Server, *, seconds: float, track: str, seed: int) -> dict[str, Any]:
    page.add_init_script(FAKE_GAMEPAD)
    page.add_init_script(DRIVER)
    log_in(page, srv)
    api = Api(page, srv.url)
    pid = api.call("POST", "/api/projects", {"name": "bench"})["id"]
    page.goto(f"{srv.url}/drive?project={pid}")
    form = page.get_by_role("form", name="Choose a track")
    form.get_by_label("Track").select_option(track)
    form.get_by_label("Seed").fill(str(seed))
    form.get_by_role("button", name="Drive").click()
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
        " return {latencies: s.latencies, shown: s.framesShown, late: s.lateFrames}; }"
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--track", default="easy")
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--out", type=Path, default=OUT)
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
                r = drive(page, srv, seconds=args.seconds, track=args.track, seed=args.seed)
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
    result = {
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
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
    }
    ok = result["latency_ms"]["p95"] <= 100 and dropped == 0
    line = json.dumps(result)
    print(line)
    print("targets (p95 <= 100 ms, 0 dropped):", "MET" if ok else "NOT MET")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "a") as fh:
        fh.write(line + "\n")


if __name__ == "__main__":
    main()
