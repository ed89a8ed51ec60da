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
from tests.conftest import need
from tests.reliability.services import ApiProcess, PrivatePostgres, private_postgres_available

pytestmark = [pytest.mark.postgres, pytest.mark.slow]


def _request(base: str, token: str, write: bool) -> tuple[int, dict[str, str]]:
    headers = {"Authorization": f"Bearer {token}", "Content-Type": "application/json"}
    if write:
        req = urllib.request.Request(
            base + "/api/tokens", data=json.dumps({"name": "load"}).encode(), headers=headers, method="POST"
        )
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
        time.sleep(2)
        phase["name"] = "down"
        pg.stop("immediate")
        time.sleep(4)
        pg.start()
        time.sleep(0.5)
        phase["name"] = "after"
        time.sleep(3)
        stop.set()
        for t in threads:
            t.join(30)
        api.kill()

        assert set(seen["before"]) <= {200, 201} and seen["before"].total() > 10
        down = seen["down"]
        assert down[503] > 0, f"no 503 while the database was down: {down}"
        assert set(down) <= {200, 201, 503}, f"unclean failures while the database was down: {down}"
        assert not retry_after_missing
        after = seen["after"]
        assert after[200] + after[201] > 10, f"did not recover: {after}"
    finally:
        pg.destroy()
