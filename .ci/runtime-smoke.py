"""The production path with exactly what `make run` installs: a fresh venv from the Makefile's
`install` target (no test extras, so a test tool cannot supply a missing runtime package),
`backseat serve` on PostgreSQL and Redis, and one smoke-preset job from queueing to the
leaderboard. Fails (exit 1) with the server's logs when any step does.

    python3.11 .ci/runtime-smoke.py            # what .ci/run does after `make test`

Needs PostgreSQL on 127.0.0.1:5432 (user postgres, trust) and Redis on 127.0.0.1:6379. Uses its
own database (backseat_runtime_smoke) and Redis db 14, both emptied before and after. The
client side is stdlib only: it may run with any Python.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from http.cookiejar import CookieJar
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VENV = ROOT / "var" / "runtime-venv"
DATA = ROOT / "var" / "runtime-smoke"
DB = "backseat_runtime_smoke"
REDIS_DB = 14
TIMEOUT_S = 900


def step(msg: str) -> None:
    print(f"[runtime-smoke] {msg}", flush=True)


def psql(sql: str) -> None:
    subprocess.run(
        ["psql", "-h", "127.0.0.1", "-U", "postgres", "-d", "postgres", "-qc", sql],
        check=True,
        capture_output=True,
    )


def redis_flush() -> None:
    subprocess.run(
        ["redis-cli", "-h", "127.0.0.1", "-n", str(REDIS_DB), "flushdb"], check=True, capture_output=True
    )


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Client:
    """Cookie session + CSRF header, as the browser does."""

    def __init__(self, base: str) -> None:
        self.base, self.jar = base, CookieJar()
        self.opener = urllib.request.build_opener(urllib.request.HTTPCookieProcessor(self.jar))
        self.csrf = ""

    def call(self, method: str, path: str, body: object = None) -> tuple[int, object]:
        data = json.dumps(body).encode() if body is not None else None
        req = urllib.request.Request(self.base + path, data=data, method=method)
        req.add_header("Content-Type", "application/json")
        if self.csrf:
            req.add_header("X-CSRF-Token", self.csrf)
        try:
            with self.opener.open(req, timeout=30) as r:
                status, raw = r.status, r.read()
        except urllib.error.HTTPError as e:
            status, raw = e.code, e.read()
        for c in self.jar:
            if c.name == "backseat_csrf":
                self.csrf = c.value or ""
        try:
            return status, json.loads(raw or b"null")
        except ValueError:
            return status, raw.decode(errors="replace")

    def ok(self, method: str, path: str, body: object = None) -> dict:
        status, doc = self.call(method, path, body)
        if status >= 400:
            raise RuntimeError(f"{method} {path}: {status} {doc}")
        assert isinstance(doc, dict)
        return doc


def wait(what: str, probe, timeout_s: float) -> object:
    """Poll ``probe()`` until it returns something truthy (an outcome, not a fixed time)."""
    deadline = time.monotonic() + timeout_s
    last: object = None
    while time.monotonic() < deadline:
        try:
            last = probe()
        except (OSError, RuntimeError) as e:
            last = e
        else:
            if last:
                return last
        time.sleep(1)
    raise RuntimeError(f"{what}: not done after {timeout_s:.0f} s (last: {last})")


def main() -> int:
    t0 = time.monotonic()
    shutil.rmtree(VENV, ignore_errors=True)
    shutil.rmtree(DATA, ignore_errors=True)
    step(f"building {VENV.relative_to(ROOT)} with `make install` (the runtime install only)")
    subprocess.run(["make", "-s", "install", f"VENV={VENV}"], cwd=ROOT, check=True)
    psql(f"DROP DATABASE IF EXISTS {DB} WITH (FORCE)")
    psql(f"CREATE DATABASE {DB}")
    redis_flush()
    port = free_port()
    env = {
        **{k: v for k, v in os.environ.items() if not k.startswith("BACKSEAT_")},
        "BACKSEAT_ENV": "production",
        "BACKSEAT_SECRET_KEY": os.urandom(24).hex(),
        "BACKSEAT_COOKIE_SECURE": "false",  # plain http on loopback
        "BACKSEAT_DATA_DIR": str(DATA),
        "BACKSEAT_DATABASE_URL": f"postgresql+psycopg://postgres@127.0.0.1:5432/{DB}",
        "BACKSEAT_BROKER_URL": f"redis://127.0.0.1:6379/{REDIS_DB}",
        "BACKSEAT_RESULT_BACKEND": f"redis://127.0.0.1:6379/{REDIS_DB}",
        "BACKSEAT_STORAGE_URL": str(DATA / "storage"),
        "BACKSEAT_WORKER_THREADS": "2",
    }
    backseat = str(VENV / "bin" / "backseat")
    serve = None
    try:
        step("backseat setup (migrate, admin, demo)")
        out = subprocess.run([backseat, "setup"], env=env, cwd=ROOT, capture_output=True, text=True)
        if out.returncode:
            raise RuntimeError(f"backseat setup failed:\n{out.stdout}\n{out.stderr}")
        found = re.search(r"password: (\S+)", out.stdout + out.stderr)
        if not found:
            raise RuntimeError(f"no admin password in setup's output:\n{out.stdout}{out.stderr}")
        step(f"backseat serve on port {port}")
        serve = subprocess.Popen(
            [backseat, "serve", "--host", "127.0.0.1", "--port", str(port)],
            env=env,
            cwd=ROOT,
            start_new_session=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        c = Client(f"http://127.0.0.1:{port}")

        def healthy() -> object:
            status, doc = c.call("GET", "/api/health")
            if serve.poll() is not None:
                raise SystemExit(f"backseat serve exited with {serve.returncode}")
            return doc if status == 200 and isinstance(doc, dict) and doc.get("status") == "ok" else None

        health = wait("health ok (database, broker, workers)", healthy, 180)
        step(f"health: {json.dumps(health)[:300]}")
        c.ok("POST", "/api/auth/login", {"username": "admin", "password": found.group(1)})
        project = next(p for p in c.ok("GET", "/api/projects")["items"] if p["name"] == "Demo")
        snap = c.ok(
            "POST",
            f"/api/projects/{project['id']}/datasets",
            # the demo's labels are the synthetic driver's, which a snapshot takes only when asked
            {"name": "runtime smoke", "labels": {"include_synthetic": True}},
        )
        job = c.ok(
            "POST", "/api/jobs", {"preset": "smoke", "config": {"snapshot_id": snap["id"]}, "evaluate": [{}]}
        )
        step(f"job {job['id']} queued on Redis; waiting for the leaderboard")

        def on_leaderboard() -> object:
            j = c.ok("GET", f"/api/jobs/{job['id']}")
            if j["status"] in ("failed", "cancelled"):
                raise SystemExit(f"job {j['status']}: {j.get('error')}")
            rows = c.ok("GET", "/api/leaderboard")["rows"]
            return [r for r in rows if r["job_id"] == job["id"]]

        rows = wait("the job's model on the leaderboard", on_leaderboard, TIMEOUT_S)
        step(f"on the leaderboard: {json.dumps(rows)[:300]}")
        step(f"passed in {time.monotonic() - t0:.0f} s")
        return 0
    except (RuntimeError, SystemExit, subprocess.CalledProcessError) as e:
        step(f"FAILED: {e}")
        for log in sorted((DATA / "log").glob("*.log")):
            step(f"--- {log.name} (last 40 lines)")
            print("\n".join(log.read_text(errors="replace").splitlines()[-40:]), flush=True)
        return 1
    finally:
        if serve is not None and serve.poll() is None:
            os.killpg(serve.pid, signal.SIGTERM)
            try:
                serve.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(serve.pid, signal.SIGKILL)
        psql(f"DROP DATABASE IF EXISTS {DB} WITH (FORCE)")
        redis_flush()


if __name__ == "__main__":
    sys.exit(main())
