from __future__ import annotations

from fastapi import APIRouter, Request, Response
from fastapi.concurrency import run_in_threadpool

from backend.api.deps import CSRF_COOKIE, SESSION_COOKIE, CurrentUser, SessionDep, SettingsDep, write_step
from backend.schemas.auth import LoginRequest
from backend.schemas.errors import ErrorResponse
from backend.schemas.users import UserPublic
from backend.services import users

router = APIRouter(prefix="/auth", tags=["auth"])


@router.post(
    "/login",
    response_model=UserPublic,
    responses={
        429: {
            "model": ErrorResponse,
            "description": "too many failed logins from this client; see Retry-After",
        }
    },
)
async def login(
    body: LoginRequest, request: Request, response: Response, settings: SettingsDep
) -> UserPublic:
    """Log in a browser: sets an http-only session cookie and a readable CSRF cookie whose
    value must come back in the ``X-CSRF-Token`` header of unsafe requests.

    Failures are throttled per (username, client address) and per address: 429 with
    Retry-After, the same for a username that does not exist."""
    # The password is checked between two short transactions, with none open: argon2 takes
    # ~0.1-1 s, and on SQLite an open writing transaction holds every other write back.
    host = request.client.host if request.client else None
    check = await write_step(
        request,
        lambda db: users.begin_login(db, username=body.username, client_host=host, settings=settings),
    )
    await run_in_threadpool(users.check_password, check, body.password)
    user, token, session = await write_step(
        request, lambda db: users.finish_login(db, check, settings=settings)
    )
    max_age = int(settings.session_hours * 3600)
    response.set_cookie(
        SESSION_COOKIE,
        token,
        max_age=max_age,
        httponly=True,
        secure=settings.cookie_secure,
        samesite="strict",
        path="/",
    )
    response.set_cookie(
        CSRF_COOKIE,
        session.csrf_token,
        max_age=max_age,
        httponly=False,
        secure=settings.cookie_secure,
        samesite="strict",
        path="/",
    )
    return UserPublic.model_validate(user)


@router.post("/logout", status_code=204)
def logout(request: Request, response: Response, db: SessionDep, _user: CurrentUser) -> Response:
    cookie = request.cookies.get(SESSION_COOKIE)
    if cookie:
        users.end_session(db, cookie)
    db.commit()
    response = Response(status_code=204)
    response.delete_cookie(SESSION_COOKIE, path="/")
    response.delete_cookie(CSRF_COOKIE, path="/")
    return response


@router.get("/me", response_model=UserPublic)
def me(user: CurrentUser) -> UserPublic:
    return UserPublic.model_validate(user)
