"""The ping task round-trips through a real worker process, on both brokers."""

from __future__ import annotations

import pytest

from backend.core.config import Settings
from worker.celery_app import make_celery


def _settings(tmp_path, broker_url: str = "") -> Settings:
    return Settings(
        env="test",
        data_dir=tmp_path / "var",
        broker_url=broker_url,
        database_url=f"sqlite:///{tmp_path / 'db.sqlite'}",
    )


def _round_trip(settings: Settings, start_worker) -> None:
    start_worker(settings)
    app = make_celery(settings)
    result = app.send_task("backseat.ping", args=["hello"])
    reply = result.get(timeout=60)
    assert reply["pong"] == "hello"
    # The worker also answers control pings (what /api/health uses).
    from tests.conftest import wait_until

    replies = wait_until(lambda: app.control.ping(timeout=1.0), timeout=20)
    assert any(name.startswith("w1@") for r in replies for name in r)


def test_ping_on_filesystem_broker(tmp_path, start_worker):
    _round_trip(_settings(tmp_path), start_worker)


@pytest.mark.redis
def test_ping_on_redis(tmp_path, start_worker, redis_url):
    _round_trip(_settings(tmp_path, redis_url), start_worker)
