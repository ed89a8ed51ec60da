from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Request
from sqlalchemy import text

from backend.schemas.health import ComponentHealth, HealthPublic

router = APIRouter(tags=["health"])


def _check(fn) -> ComponentHealth:
    try:
        return ComponentHealth(ok=True, detail=str(fn()))
    except Exception as exc:  # health reports every failure instead of raising
        return ComponentHealth(ok=False, detail=f"{type(exc).__name__}: {exc}"[:300])


@router.get("/health", response_model=HealthPublic)
def health(request: Request) -> HealthPublic:
    """Database, broker, storage and Celery workers, each ok or not. The reasons (hosts,
    paths, errors) are shown to logged-in users only; anyone may see the ok flags."""
    from backend.storage import Storage
    from backseat import __version__

    state = request.app.state

    def database() -> str:
        with state.engine.connect() as conn:
            conn.execute(text("SELECT 1"))
        return state.engine.dialect.name

    def broker() -> str:
        with state.celery.connection_for_write() as conn:
            conn.ensure_connection(max_retries=1, timeout=2)
            return conn.as_uri()

    def storage() -> str:
        return Storage.from_settings(state.settings).probe()

    def workers() -> str:
        # Which worker consumes each queue: a queue nobody consumes (its worker died and is
        # being restarted, or was never started) makes the component fail and is named.
        replies = state.celery.control.inspect(timeout=1.0).active_queues() or {}
        if not replies:
            raise RuntimeError("no worker answered within 1 s")
        consumers: dict[str, list[str]] = {q.name: [] for q in state.celery.conf.task_queues}
        for worker, queues in sorted(replies.items()):
            for queue in queues:
                consumers.setdefault(queue["name"], []).append(worker)
        missing = [queue for queue, names in consumers.items() if not names]
        if missing:
            raise RuntimeError(f"no worker on queue {', '.join(missing)} (up: {', '.join(sorted(replies))})")
        return ", ".join(sorted(replies))

    components = {
        "database": _check(database),
        "broker": _check(broker),
        "storage": _check(storage),
        "workers": _check(workers),
    }
    if not _is_logged_in(request):
        components = {name: ComponentHealth(ok=c.ok, detail="") for name, c in components.items()}
    status: Literal["ok", "degraded"] = "ok" if all(c.ok for c in components.values()) else "degraded"
    return HealthPublic(status=status, version=__version__, components=components)


def _is_logged_in(request: Request) -> bool:
    """Whether the request carries a valid session or API token (the same check as every
    other route; health itself stays public)."""
    from backend.api.deps import get_current_user
    from backend.db import session_factory

    try:
        with session_factory(request.app.state.engine, write=False)() as db:
            get_current_user(request, db)
        return True
    except Exception:  # not logged in, or the database is down: show no details
        return False
