"""A real Backseat in a temporary data directory, and Debian's Chromium driving it.

The server is the one users run: migrations and the account come from the
``backseat`` CLI, uvicorn serves the API and the built frontend, and one Celery
worker on the filesystem broker answers the health check's ping. Nothing is
mocked."""

from __future__ import annotations

import json
import os
import secrets
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from tests.conftest import ROOT, free_port, need

FRONTEND = ROOT / "frontend"
DIST = FRONTEND / "dist"
SCREENSHOTS = ROOT / "docs" / "screenshots"

# Without the background-networking flags Chromium keeps calling the closed network (DESIGN.md).
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def _stale(dist_index: Path) -> bool:
    if not dist_index.is_file():
        return True
    built = dist_index.stat().st_mtime
    sources = [FRONTEND / "index.html", *(p for p in (FRONTEND / "src").rglob("*") if p.is_file())]
    return any(p.stat().st_mtime > built for p in sources)


@pytest.fixture(scope="session")
def frontend_dist() -> Path:
    """frontend/dist, rebuilt first when a source is newer and node_modules is there."""
    index = DIST / "index.html"
    if _stale(index) and (FRONTEND / "node_modules").is_dir():
        subprocess.run(["npm", "run", "build"], cwd=FRONTEND, check=True, capture_output=True)
    need(
        index.is_file(),
        "frontend/dist is not built (npm --prefix frontend ci && npm --prefix frontend run build)",
    )
    return DIST


@dataclass
class LiveServer:
    url: str
    username: str
    password: str
    data_dir: Path
    logs: list[Path] = field(default_factory=list)

    def get_json(self, path: str) -> tuple[int, Any]:
        try:
            with urllib.request.urlopen(self.url + path, timeout=10) as resp:
                return resp.status, json.load(resp)
        except urllib.error.HTTPError as exc:
            return exc.code, json.load(exc)

    def log_tail(self, chars: int = 3000) -> str:
        return "\n".join(f"--- {log.name}\n{log.read_text(errors='replace')[-chars:]}" for log in self.logs)


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is not None:
        return
    os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(5)


def server_env(data: Path, frontend_dist: Path) -> dict[str, str]:
    """The environment of a real Backseat whose every file lives under ``data``."""
    env = dict(os.environ)
    env.update(
        {
            "BACKSEAT_ENV": "test",
            "BACKSEAT_DATA_DIR": str(data),
            "BACKSEAT_DATABASE_URL": f"sqlite:///{data / 'db.sqlite'}",
            "BACKSEAT_BROKER_URL": "filesystem://",
            "BACKSEAT_RESULT_BACKEND": f"file://{data / 'celery-results'}",
            "BACKSEAT_STORAGE_URL": str(data / "storage"),
            "BACKSEAT_FRONTEND_DIR": str(frontend_dist),
            "BACKSEAT_LOG_LEVEL": "WARNING",
            "BACKSEAT_WORKER_THREADS": "1",  # the machine is shared
        }
    )
    return env


def migrate_and_create_admin(env: dict[str, str], username: str) -> str:
    """Migrations and an admin account through the CLI, as ``make run`` does; returns the password."""
    cli = [sys.executable, "-m", "backseat.cli"]
    subprocess.run(cli + ["db", "upgrade"], cwd=ROOT, env=env, check=True, capture_output=True)
    password = secrets.token_urlsafe(12)
    subprocess.run(
        cli + ["admin", "create-user", username, "--role", "admin", "--password", password],
        cwd=ROOT,
        env=env,
        check=True,
        capture_output=True,
    )
    return password


@pytest.fixture(scope="session")
def live_server(tmp_path_factory: pytest.TempPathFactory, frontend_dist: Path) -> Iterator[LiveServer]:
    data = tmp_path_factory.mktemp("backseat-e2e")
    env = server_env(data, frontend_dist)
    username, password = "e2e-admin", migrate_and_create_admin(env, "e2e-admin")

    port = free_port()
    server = LiveServer(url=f"http://127.0.0.1:{port}", username=username, password=password, data_dir=data)
    commands = {
        "api": [
            sys.executable,
            "-m",
            "uvicorn",
            "backend.main:app",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--log-level",
            "warning",
        ],
        "worker": [
            sys.executable,
            "-m",
            "celery",
            "-A",
            "worker.celery_app",
            "worker",
            "-Q",
            "celery,train,eval",  # the dashboard's e2e trains and evaluates on it
            "-n",
            "e2e-worker@%h",
            "-c",
            "1",
            "--pool",
            "solo",
            "--loglevel",
            "WARNING",
        ],
    }
    procs = []
    try:
        for name, cmd in commands.items():
            log = data / f"{name}.log"
            server.logs.append(log)
            with open(log, "wb") as out:
                procs.append(
                    subprocess.Popen(
                        cmd,
                        cwd=ROOT,
                        env=env,
                        stdout=out,
                        stderr=subprocess.STDOUT,
                        start_new_session=True,
                    )
                )
        # Up means /api/health answers; ok means the worker has also answered a ping.
        deadline, health = time.time() + 90, None
        while time.time() < deadline:
            if any(p.poll() is not None for p in procs):
                raise AssertionError(f"a server process exited early\n{server.log_tail()}")
            try:
                status, health = server.get_json("/api/health")
                if status == 200 and health["status"] == "ok":
                    break
            except (urllib.error.URLError, ConnectionError):
                pass
            time.sleep(0.5)
        else:
            raise AssertionError(f"/api/health not ok after 90 s: {health}\n{server.log_tail()}")
        yield server
    finally:
        for proc in procs:
            _stop(proc)


@pytest.fixture(scope="session")
def browser(chromium_path: str) -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium_path, headless=True, args=CHROMIUM_ARGS)
        yield browser
        browser.close()


@pytest.fixture
def page(browser: Any) -> Iterator[Any]:
    """A fresh browser profile per test: no cookies or storage carried over."""
    context = browser.new_context(viewport={"width": 1280, "height": 800})
    context.set_default_timeout(10_000)
    page = context.new_page()
    yield page
    context.close()


@pytest.fixture
def screenshot(tmp_path: Path) -> Any:
    """Saves a page screenshot. Into docs/screenshots only with BACKSEAT_SCREENSHOTS=1 (to
    refresh the README's pictures); otherwise into the test's tmp dir, so a test run leaves
    the working tree clean."""
    folder = SCREENSHOTS if os.environ.get("BACKSEAT_SCREENSHOTS") == "1" else tmp_path / "screenshots"

    def save(page: Any, name: str, **kwargs: Any) -> Path:
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{name}.png"
        page.screenshot(path=str(path), **kwargs)
        return path

    return save


class RestartableServer(LiveServer):
    """A live server whose API process a test can SIGKILL and start again on the same port,
    database and data dir (tests/e2e/test_faults.py). Only the API runs: labeling needs no
    Celery worker, and the machine is shared."""

    def __init__(
        self, *, url: str, username: str, password: str, data_dir: Path, env: dict[str, str]
    ) -> None:
        super().__init__(url=url, username=username, password=password, data_dir=data_dir)
        self.env = env
        self.port = int(url.rsplit(":", 1)[1])
        self.proc: subprocess.Popen[bytes] | None = None
        self.starts = 0
        self.logs.append(data_dir / "api.log")

    def start(self, timeout: float = 60.0) -> float:
        """Starts uvicorn and waits until it answers HTTP; returns the seconds that took."""
        assert self.proc is None or self.proc.poll() is not None, "already running"
        t0 = time.monotonic()
        self.starts += 1
        cmd = [sys.executable, "-m", "uvicorn", "backend.main:app", "--host", "127.0.0.1"]
        cmd += ["--port", str(self.port), "--log-level", "warning"]
        with open(self.logs[0], "ab") as out:
            out.write(f"=== start {self.starts}\n".encode())
            out.flush()
            self.proc = subprocess.Popen(
                cmd, cwd=ROOT, env=self.env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
            )
        while time.monotonic() - t0 < timeout:
            if self.proc.poll() is not None:
                raise AssertionError(f"the API exited early\n{self.log_tail()}")
            try:  # any HTTP answer (401 here) means it serves
                with urllib.request.urlopen(self.url + "/api/auth/me", timeout=5):
                    pass
                break
            except urllib.error.HTTPError:
                break
            except (urllib.error.URLError, ConnectionError, TimeoutError):
                time.sleep(0.2)
        else:
            raise AssertionError(f"the API did not answer within {timeout:.0f} s\n{self.log_tail()}")
        return time.monotonic() - t0

    def kill(self) -> None:
        """SIGKILL, no shutdown of any kind: in-flight requests die with the process."""
        assert self.proc is not None and self.proc.poll() is None, "not running"
        os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait(10)

    def sql(self, statement: str, *params: Any) -> int:
        """Runs one statement on the server's SQLite database (as an operator would); returns
        the rows it changed."""
        import sqlite3

        con = sqlite3.connect(self.data_dir / "db.sqlite", timeout=30)
        try:
            with con:
                return con.execute(statement, params).rowcount
        finally:
            con.close()

    def query(self, statement: str, *params: Any) -> list[tuple[Any, ...]]:
        import sqlite3

        con = sqlite3.connect(self.data_dir / "db.sqlite", timeout=30)
        try:
            return con.execute(statement, params).fetchall()
        finally:
            con.close()

    def stop(self) -> None:
        if self.proc is not None:
            _stop(self.proc)


@pytest.fixture(scope="module")
def restartable_server(
    tmp_path_factory: pytest.TempPathFactory, frontend_dist: Path
) -> Iterator[RestartableServer]:
    """Like live_server, in its own data dir, with kill() / start() on the same port and data."""
    data = tmp_path_factory.mktemp("backseat-faults")
    env = server_env(data, frontend_dist)
    username, password = "faults-admin", migrate_and_create_admin(env, "faults-admin")
    server = RestartableServer(
        url=f"http://127.0.0.1:{free_port()}", username=username, password=password, data_dir=data, env=env
    )
    try:
        server.start(timeout=90)
        yield server
    finally:
        server.stop()
