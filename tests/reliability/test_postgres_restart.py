"""PostgreSQL crashes and comes back under load: while it is down every request fails
cleanly (503 + Retry-After, never a bare 500 or a hang), and afterwards the same API
process serves again without being restarted. Runs against a private PostgreSQL cluster
so the machine's shared server is never touched."""

from __future__ import annotations

import json
import os
import threading
import time
import urllib.error
import urllib.request
from collections import Counter

import pytest

from backend.db import make_engine, write_session
from backend.migrate import upgrade
from backend.services import users
from tests.conftest import need, wait_until
from tests.reliability.services import ApiProcess, PrivatePostgres, private_postgres_available

pytestmark = [pytest.mark.postgres, pytest.mark.slow]


def _request(base: str, token: str, write: bool) -> tuple[int, dict[str, str]]:
    headers = {"Authorization": f"Bearer {token}", "Content-Type": "application/json"}
    if write:
        body = json.dumps({"settings": {"load": 1}}).encode()  # a token may not create tokens
        req = urllib.request.Request(base + "/api/me/settings", data=body, headers=headers, method="PUT")
    else:
        req = urllib.request.Request(base + "/api/auth/me", headers=headers)
    try:
        with urllib.request.urlopen(req, timeout=15) as r:
            return r.status, dict(r.headers)
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers)
    except OSError:
        return -1, {}  # connection-level failure: would count as not failing cleanly


def test_requests_fail_cleanly_during_a_postgres_crash_then_recover(tmp_path):
    need(private_postgres_available(), "PostgreSQL server binaries (initdb, pg_ctl) are not installed")
    pg = PrivatePostgres()
    pg.init()
    pg.start()
    try:
        upgrade(pg.url)
        engine = make_engine(pg.url)
        with write_session(engine) as db:
            user = users.create_user(db, username="load", password="long password")
            token, _ = users.create_api_token(db, user=user, name="t", expires_in_days=1)
        engine.dispose()
        env = dict(
            os.environ,
            BACKSEAT_ENV="test",
            BACKSEAT_DATABASE_URL=pg.url,
            BACKSEAT_DATA_DIR=str(tmp_path / "var"),
        )
        api = ApiProcess(env=env, log=tmp_path / "api.log", workers=2)
        api.start()

        phase = {"name": "before"}
        seen: dict[str, Counter[int]] = {"before": Counter(), "down": Counter(), "after": Counter()}
        retry_after_missing = []
        stop = threading.Event()

        def client(write: bool) -> None:
            while not stop.is_set():
                status, headers = _request(api.base, token, write)
                current = phase["name"]
                seen[current][status] += 1
                if status == 503 and "Retry-After" not in headers and "retry-after" not in headers:
                    retry_after_missing.append(headers)
                time.sleep(0.02)

        threads = [threading.Thread(target=client, args=(i % 2 == 0,)) for i in range(4)]
        for t in threads:
            t.start()

        def ok(phase_name: str) -> int:
            return seen[phase_name][200] + seen[phase_name][201]

        # Each phase lasts until its outcome is seen (a loaded machine serves fewer requests
        # a second): the API serves, the database goes down until requests fail with 503,
        # and it comes back until the API serves again.
        try:
            wait_until(lambda: ok("before") > 10, 60, "the API serving before the crash")
            phase["name"] = "down"
            pg.stop("immediate")
            wait_until(lambda: seen["down"][503] > 0, 60, "a 503 while the database is down")
            time.sleep(2)  # requests go on failing while it stays down
            pg.start()
            phase["name"] = "after"
            wait_until(lambda: ok("after") > 10, 90, "the API serving again after the restart")
        finally:
            stop.set()
            for t in threads:
                t.join(30)
            api.kill()

        assert set(seen["before"]) <= {200, 201}, f"failures before the crash: {seen['before']}"
        down = seen["down"]
        assert down[503] > 0, f"no 503 while the database was down: {down}"
        assert set(down) <= {200, 201, 503}, f"unclean failures while the database was down: {down}"
        assert not retry_after_missing
    finally:
        pg.destroy()
