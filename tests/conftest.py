"""Shared fixtures and the rule for missing services.

Tests that need PostgreSQL, Redis, Chromium or ../shared/data skip with a one-line
reason on a user's fresh clone, and FAIL when CI=true, so CI can never go green by
silently skipping them."""

from __future__ import annotations

import os
import shutil
import socket
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"
PG_ADMIN_URL = os.environ.get("BACKSEAT_TEST_PG", "postgresql+psycopg://postgres@127.0.0.1:5432/postgres")
REDIS_HOST, REDIS_PORT = "127.0.0.1", 6379
CHROMIUM = "/usr/bin/chromium"
IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")

os.environ.setdefault("BACKSEAT_ENV", "test")
# Under pytest-xdist (make test runs 2 workers) each worker process is gw0, gw1, ...
WORKER_INDEX = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw"))
# Tests that drive real browsers and kill real processes against wall-clock deadlines run
# one after another on one worker, so two of them never compete for the cores at once.
WALL_CLOCK_DIRS = ("e2e", "reliability")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if Path(item.path).relative_to(ROOT / "tests").parts[0] in WALL_CLOCK_DIRS:
            item.add_marker(pytest.mark.xdist_group("wall-clock"))


def need(available: bool, reason: str) -> None:
    """Skip (fresh clone) or fail (CI) when a required service is missing."""
    if available:
        return
    if IN_CI:
        pytest.fail(f"CI=true but {reason}", pytrace=False)
    pytest.skip(reason)


def wait_until(
    check: Callable[[], Any], timeout: float = 30.0, what: str = "the condition", every: float = 0.1
) -> Any:
    """`check()` once it is truthy; fails naming `what` after `timeout` seconds. Tests wait for
    an outcome this way, never for a fixed time, so a slow machine only makes them slower."""
    deadline = time.monotonic() + timeout
    while True:
        value = check()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"not within {timeout:.0f} s: {what}")
        time.sleep(every)


def port_open(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=0.5):
            return True
    except OSError:
        return False


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="session")
def postgres_admin_url() -> str:
    need(port_open("127.0.0.1", 5432), "PostgreSQL is not running on 127.0.0.1:5432")
    return PG_ADMIN_URL


@contextmanager
def postgres_database(admin_url: str, template: str | None = None) -> Iterator[str]:
    """A new PostgreSQL database (empty, or a copy of ``template``), dropped afterwards."""
    from sqlalchemy import create_engine, text

    name = f"backseat_test_{uuid.uuid4().hex[:10]}"
    admin = create_engine(admin_url, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"' + (f' TEMPLATE "{template}"' if template else "")))
    try:
        yield admin_url.rsplit("/", 1)[0] + f"/{name}"
    finally:
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


@pytest.fixture
def postgres_url(postgres_admin_url: str) -> Iterator[str]:
    """A fresh, empty PostgreSQL database of this test's own, dropped afterwards."""
    with postgres_database(postgres_admin_url) as url:
        yield url


@pytest.fixture
def redis_url() -> Iterator[str]:
    """A Redis db number of this test's own (flushed before and after): one per pytest worker."""
    need(port_open(REDIS_HOST, REDIS_PORT), "Redis is not running on 127.0.0.1:6379")
    import redis

    db = 13 - WORKER_INDEX
    client = redis.Redis(host=REDIS_HOST, port=REDIS_PORT, db=db)
    client.flushdb()
    yield f"redis://{REDIS_HOST}:{REDIS_PORT}/{db}"
    client.flushdb()
    client.close()


@pytest.fixture
def shared_data() -> Path:
    path = SHARED_DATA / "reneg-authors"
    need(path.is_dir(), f"{path} is missing (the authors' labels lie beside the checkout in CI only)")
    return path


@pytest.fixture(scope="session")
def chromium_path() -> str:
    need(
        Path(CHROMIUM).exists() and shutil.which(CHROMIUM) is not None,
        f"{CHROMIUM} is missing (install Debian's chromium package)",
    )
    return CHROMIUM
