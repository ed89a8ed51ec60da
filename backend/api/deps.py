"""Request dependencies: the database session, the current user and role checks."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Callable, Iterator
from typing import Annotated, Any, TypeVar

import anyio.from_thread
from fastapi import Depends, Request
from fastapi.concurrency import run_in_threadpool
from sqlalchemy.orm import Session

from backend.core.config import Settings

# Re-exported: routes and tests name the cookies from here.
from backend.core.security import CSRF_COOKIE as CSRF_COOKIE
from backend.core.security import CSRF_HEADER as CSRF_HEADER
from backend.core.security import SESSION_COOKIE as SESSION_COOKIE
from backend.db import session_factory
from backend.domain_errors import DomainError
from backend.errors import ApiError
from backend.models import Role, User
from backend.services import users

SAFE_METHODS = {"GET", "HEAD", "OPTIONS"}
T = TypeVar("T")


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
    lock = _writer_lock(request)
    if lock is None or request.method in SAFE_METHODS:
        yield
        return
    await lock.acquire()
    held = [True]

    def release() -> None:  # on the event loop
        if held[0]:
            held[0] = False
            lock.release()

    request.state.release_writer_turn = release
    try:
        yield
    finally:
        release()


def _writer_lock(request: Request) -> asyncio.Lock | None:
    """The process's SQLite writer turn; None on PostgreSQL."""
    locks = getattr(request.app.state, "sqlite_write_locks", None)
    if locks is None:
        return None
    # One lock per event loop (uvicorn runs one per process; a TestClient may run several).
    loop = asyncio.get_running_loop()
    lock = locks.get(loop)
    if lock is None:
        lock = locks[loop] = asyncio.Lock()
    return lock


async def write_step(request: Request, work: Callable[[Session], T]) -> T:
    """``work(db)`` in a short writing transaction of its own, in the process's writer turn,
    on the threadpool: for an async route whose slow part (a password check) must hold
    neither the turn nor SQLite's write lock (a route with SessionDep holds both from its
    first query to its end, so such a route must not call this). An ApiError or domain error commits what
    ``work`` wrote before it propagates (a login's throttle counts are kept); any other error
    rolls back."""

    def run() -> T:
        with session_factory(request.app.state.engine, write=True)() as db:
            try:
                result = work(db)
            except (ApiError, DomainError):
                db.commit()
                raise
            except BaseException:
                db.rollback()
                raise
            db.commit()
            return result

    lock = _writer_lock(request)
    if lock is None:
        return await run_in_threadpool(run)
    async with lock:
        return await run_in_threadpool(run)


def end_write_turn(request: Request, db: Session) -> None:
    """For long work (an import, a snapshot) that commits in short transactions of its own:
    commit the request's transaction and let the process's next writing request go ahead
    (:func:`sqlite_writer_turn`), so neither is held for the work's whole duration. Called
    from a route running in the threadpool."""
    db.commit()
    release = getattr(request.state, "release_writer_turn", None)
    if release is not None:
        anyio.from_thread.run_sync(release)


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


def credentials_of(request: Request) -> dict[str, Any]:
    """What a request presents to log in, as ``users.user_for_credentials`` takes it."""
    auth = request.headers.get("Authorization", "")
    return {
        "bearer": auth[7:].strip() if auth.lower().startswith("bearer ") else None,
        "session_cookie": request.cookies.get(SESSION_COOKIE),
        "csrf_header": request.headers.get(CSRF_HEADER, "") if request.method not in SAFE_METHODS else None,
    }


def get_current_user(request: Request, db: SessionDep) -> User:
    settings: Settings = request.app.state.settings
    user, session = users.user_for_credentials(db, **credentials_of(request), settings=settings)
    if session is not None:
        request.state.browser_session = session
    return user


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
