"""/api/health names a queue that no worker consumes (``backseat serve`` restarting a dead
train worker, or a deployment that forgot one), though other workers answer."""

from __future__ import annotations

import os
import signal

from fastapi.testclient import TestClient

from backend.core.config import Settings
from backend.main import create_app
from backend.migrate import upgrade
from tests.conftest import wait_until
from tests.worker.test_health import _token


def test_health_is_degraded_while_a_queue_has_no_worker(tmp_path, start_worker):
    settings = Settings(
        env="test", data_dir=tmp_path / "var", database_url=f"sqlite:///{tmp_path / 'db.sqlite'}"
    )
    upgrade(settings.database_url)
    app = create_app(settings)
    auth = _token(app)
    with TestClient(app) as client:
        eval_only = start_worker(settings, queues="eval", name="evaluator")

        def workers() -> dict[str, object]:
            return client.get("/api/health", headers=auth).json()["components"]["workers"]

        body = wait_until(lambda: "evaluator@" in (w := workers())["detail"] and w, timeout=60)
        assert body == {"ok": False, "detail": body["detail"]}  # type: ignore[index]
        assert body["detail"].startswith("RuntimeError: no worker on queue train, celery (up: evaluator@")  # type: ignore[index]
        assert client.get("/api/health").json()["status"] == "degraded"

        start_worker(settings, queues="train,celery", name="trainer")
        body = wait_until(lambda: (w := workers())["ok"] and w, timeout=60)
        assert "evaluator@" in body["detail"] and "trainer@" in body["detail"]  # type: ignore[index]
        os.killpg(eval_only.pid, signal.SIGKILL)
        body = wait_until(lambda: not (w := workers())["ok"] and w, timeout=30)
        assert body["detail"].startswith("RuntimeError: no worker on queue eval (up: trainer@")  # type: ignore[index]
    app.state.engine.dispose()
