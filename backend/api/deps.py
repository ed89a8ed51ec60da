"""Request dependencies: the database session, the current user and role checks."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Callable, Iterator
from typing import Annotated

from fastapi import Depends, Request
from sqlalchemy.orm import Session

from backend.core import security
from backend.core.config import Settings
from backend.db import session_factory
from backend.errors import ApiError
from backend.models import Role, User
from backend.services import users

SESSION_COOKIE = "backseat_session"
CSRF_COOKIE = "backseat_csrf"
CSRF_HEADER = "X-CSRF-Token"
SAFE_METHODS = {"GET", "HEAD", "OPTIONS"}


def get_settings_dep(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


SettingsDep = Annotated[Settings, Depends(get_settings_dep)]


async def sqlite_writer_turn(request: Request) -> AsyncIterator[None]:
    """On SQLite, one writing request per process at a time, queued in the event loop.

    A writing request takes SQLite's write lock with its first query (BEGIN IMMEDIATE) and
    holds it to the commit. Without this queue, dozens of writers each held a threadpool
    thread while they waited in SQLite's busy handler; once they held all of them, the
    request that had the lock got no thread to finish on, and every writer waited out the
    30 s busy timeout (50 annotators on one worker: p50 30 s). SQLite has one writer at a time
    anyway; other processes (more workers, Celery) still wait in the busy handler.
    """
    locks = getattr(request.app.state, "sqlite_write_locks", None)
    if locks is None or request.method in SAFE_METHODS:
        yield
        return
    # One lock per event loop (uvicorn runs one per process; a TestClient may run several).
    loop = asyncio.get_running_loop()
    lock = locks.get(loop)
    if lock is None:
        lock = locks[loop] = asyncio.Lock()
    async with lock:
        yield


def get_db(request: Request, _turn: Annotated[None, Depends(sqlite_writer_turn)]) -> Iterator[Session]:
    """A session per request; writing requests take the SQLite write lock up front."""
    factory = session_factory(request.app.state.engine, write=request.method not in SAFE_METHODS)
    with factory() as db:
        try:
            yield db
            db.commit()
        except BaseException:
            db.rollback()
            raise


SessionDep = Annotated[Session, Depends(get_db)]


def get_current_user(request: Request, db: SessionDep) -> User:
    auth = request.headers.get("Authorization", "")
    if auth.lower().startswith("bearer "):
        user = users.user_for_api_token(db, auth[7:].strip())
        if user is None:
            raise ApiError(
                401,
                "unauthorized",
                "invalid, expired or revoked API token",
                headers={"WWW-Authenticate": "Bearer"},
            )
        return user
    cookie = request.cookies.get(SESSION_COOKIE)
    if not cookie:
        raise ApiError(401, "unauthorized", "log in or send an API token")
    session = users.session_for(db, cookie)
    if session is None:
        raise ApiError(401, "unauthorized", "your session has expired; log in again")
    if request.method not in SAFE_METHODS:
        sent = request.headers.get(CSRF_HEADER, "")
        if not sent or not security.same(sent, session.csrf_token):
            raise ApiError(403, "csrf_failed", f"missing or wrong {CSRF_HEADER} header")
    request.state.browser_session = session
    return session.user


CurrentUser = Annotated[User, Depends(get_current_user)]

_RANK = {Role.viewer: 0, Role.annotator: 1, Role.admin: 2}


def require_role(minimum: Role) -> Callable[[User], User]:
    def check(user: CurrentUser) -> User:
        if _RANK[user.role] < _RANK[minimum]:
            raise ApiError(403, "forbidden", f"needs the {minimum.value} role (you are {user.role.value})")
        return user

    return check


AdminUser = Annotated[User, Depends(require_role(Role.admin))]
AnnotatorUser = Annotated[User, Depends(require_role(Role.annotator))]
