"""Users, logins, browser sessions and API tokens. Plain functions over a Session;
they raise backend.domain_errors and know nothing of HTTP requests."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta

from sqlalchemy import delete, select, update
from sqlalchemy.orm import Session

from backend.core import security
from backend.core.config import Settings, get_settings
from backend.domain_errors import Conflict, Forbidden, Invalid, NotFound, Unauthenticated
from backend.models import ApiToken, BrowserSession, Role, User, utcnow
from backend.services import login_throttle


def create_user(db: Session, *, username: str, password: str, role: Role = Role.annotator) -> User:
    if db.scalar(select(User).where(User.username == username)) is not None:
        raise Conflict(
            "already taken", field="username", exact=True, summary=f"user {username!r} already exists"
        )
    user = User(username=username, password_hash=security.hash_password(password), role=role)
    db.add(user)
    db.flush()
    return user


def set_password(db: Session, *, user: User, password: str) -> None:
    """A new password; every browser session and API token of the user stops working (an
    admin resetting a password is usually locking someone out)."""
    user.password_hash = security.hash_password(password)
    revoke_credentials(db, user=user)


def set_active(db: Session, *, user: User, active: bool) -> None:
    """Deactivating revokes the user's sessions and tokens, so reactivating them later does
    not bring old credentials back."""
    if user.is_active and not active:
        revoke_credentials(db, user=user)
    user.is_active = active


def revoke_credentials(db: Session, *, user: User) -> None:
    db.execute(delete(BrowserSession).where(BrowserSession.user_id == user.id))
    db.execute(
        update(ApiToken)
        .where(ApiToken.user_id == user.id, ApiToken.revoked_at.is_(None))
        .values(revoked_at=utcnow())
    )


@dataclass(frozen=True)
class LoginCheck:
    """A login attempt between its two short transactions (:func:`begin_login`,
    :func:`finish_login`): counted as failed, with the hash its password is checked against
    while no transaction is open (:func:`check_password`)."""

    counted: login_throttle.Counted
    user_id: int | None
    password_hash: str | None


def begin_login(db: Session, *, username: str, client_host: str | None, settings: Settings) -> LoginCheck:
    """A login's first step: 429 if the throttle has locked the attempt out
    (backend.services.login_throttle), else it is counted as failed until its password proves
    right, and the user's hash is read. An unknown username takes the same path."""
    attempt = login_throttle.Attempt(db, username=username, host=client_host, settings=settings)
    attempt.refuse_if_locked()
    user = db.scalar(select(User).where(User.username == username))
    return LoginCheck(
        counted=attempt.count_failure(),
        user_id=user.id if user else None,
        password_hash=user.password_hash if user else None,
    )


def check_password(check: LoginCheck, password: str) -> None:
    """401 unless the password is right. No database: one argon2 verification, for an unknown
    username too (a dummy hash), so the time does not tell them apart."""
    if not security.verify_password(check.password_hash, password) or check.user_id is None:
        raise Unauthenticated("wrong username or password")


def finish_login(db: Session, check: LoginCheck, *, settings: Settings) -> tuple[User, str, BrowserSession]:
    """A login's last step, once its password proved right: the throttle forgives the attempt
    and a browser session starts. 401 if the password was changed meanwhile, 403 if the
    account is disabled (the attempt is still forgiven: the password was right)."""
    user = db.get(User, check.user_id)
    if user is None or user.password_hash != check.password_hash:
        raise Unauthenticated("wrong username or password")
    login_throttle.forgive(db, check.counted)
    if not user.is_active:
        raise Forbidden("this account is disabled")
    return (user, *start_session(db, user=user, settings=settings))


def start_session(db: Session, *, user: User, settings: Settings) -> tuple[str, BrowserSession]:
    token = security.new_token()
    row = BrowserSession(
        user_id=user.id,
        token_hash=security.token_hash(token),
        csrf_token=security.new_token(),
        expires_at=utcnow() + timedelta(hours=settings.session_hours),
    )
    db.add(row)
    # Housekeeping: drop this user's expired sessions.
    db.execute(
        delete(BrowserSession).where(BrowserSession.user_id == user.id, BrowserSession.expires_at < utcnow())
    )
    db.flush()
    return token, row


def session_for(db: Session, token: str) -> BrowserSession | None:
    row = db.scalar(select(BrowserSession).where(BrowserSession.token_hash == security.token_hash(token)))
    if row is None or row.expires_at <= utcnow() or not row.user.is_active:
        return None
    return row


def user_for_credentials(
    db: Session,
    *,
    bearer: str | None,
    session_cookie: str | None,
    csrf_header: str | None,
    settings: Settings,
) -> tuple[User, BrowserSession | None]:
    """The user a request's credentials log in, and its browser session if it used one.

    ``csrf_header`` is None for safe methods; for others a cookie login must echo the
    session's CSRF token in it. Raises 401 (no or bad credentials) or 403 (CSRF). Used by the
    route dependency and, before any body is read, by backend.core.request_guard."""
    if bearer is not None:
        user = user_for_api_token(db, bearer, settings=settings)
        if user is None:
            raise Unauthenticated("invalid, expired or revoked API token", token=True)
        return user, None
    if not session_cookie:
        raise Unauthenticated("log in or send an API token")
    session = session_for(db, session_cookie)
    if session is None:
        raise Unauthenticated("your session has expired; log in again")
    if csrf_header is not None and not (csrf_header and security.same(csrf_header, session.csrf_token)):
        raise Forbidden(f"missing or wrong {security.CSRF_HEADER} header", code="csrf_failed")
    return session.user, session


def end_session(db: Session, token: str) -> None:
    db.execute(delete(BrowserSession).where(BrowserSession.token_hash == security.token_hash(token)))


def create_api_token(
    db: Session,
    *,
    user: User,
    name: str,
    expires_in_days: float | None = None,
    settings: Settings | None = None,
) -> tuple[str, ApiToken]:
    """A new bearer token. Every token expires: ``expires_in_days`` defaults to, and may not
    exceed, ``settings.api_token_max_days`` (422 naming the field otherwise)."""
    max_days = (settings or get_settings()).api_token_max_days
    days = max_days if expires_in_days is None else expires_in_days
    if not 0 < days <= max_days:
        message = (
            f"must be more than 0 and at most {max_days:g} days (BACKSEAT_API_TOKEN_MAX_DAYS); "
            "every token expires"
        )
        raise Invalid("expires_in_days", message)
    token = security.new_token(security.API_TOKEN_PREFIX)
    row = ApiToken(
        user_id=user.id,
        name=name,
        token_hash=security.token_hash(token),
        prefix=token[:10],
        expires_at=utcnow() + timedelta(days=days),
    )
    db.add(row)
    db.flush()
    return token, row


def token_expires_at(row: ApiToken, *, settings: Settings) -> datetime:
    """When a token stops working. One made before every token had to expire (expires_at
    NULL) lasts the maximum lifetime from when it was made."""
    return row.expires_at or row.created_at + timedelta(days=settings.api_token_max_days)


def user_for_api_token(db: Session, token: str, *, settings: Settings) -> User | None:
    row = db.scalar(select(ApiToken).where(ApiToken.token_hash == security.token_hash(token)))
    if row is None or row.revoked_at is not None:
        return None
    if token_expires_at(row, settings=settings) <= utcnow():
        return None
    if not row.user.is_active:
        return None
    return row.user


def revoke_api_token(db: Session, *, user: User, token_id: int) -> ApiToken:
    row = db.get(ApiToken, token_id)
    if row is None or (row.user_id != user.id and user.role != Role.admin):
        raise NotFound(f"API token {token_id} not found")
    if row.revoked_at is None:
        row.revoked_at = utcnow()
    return row
