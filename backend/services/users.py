"""Users, logins, browser sessions and API tokens. Plain functions over a Session;
they raise ApiError and know nothing of HTTP requests."""

from __future__ import annotations

from datetime import timedelta

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from backend.core import security
from backend.core.config import Settings
from backend.errors import ApiError
from backend.models import ApiToken, BrowserSession, Role, User, utcnow


def create_user(db: Session, *, username: str, password: str, role: Role = Role.annotator) -> User:
    if db.scalar(select(User).where(User.username == username)) is not None:
        raise ApiError(
            409,
            "conflict",
            f"user {username!r} already exists",
            details=[{"field": "username", "message": "already taken"}],
        )
    user = User(username=username, password_hash=security.hash_password(password), role=role)
    db.add(user)
    db.flush()
    return user


def set_password(db: Session, *, user: User, password: str) -> None:
    user.password_hash = security.hash_password(password)
    user.failed_logins = 0
    user.locked_until = None
    # A new password logs every browser out.
    db.execute(delete(BrowserSession).where(BrowserSession.user_id == user.id))


def authenticate(db: Session, *, username: str, password: str, settings: Settings) -> User:
    """The user for these credentials. Locks the account for a while after repeated failures."""
    user = db.scalar(select(User).where(User.username == username))
    now = utcnow()
    locked_until = user.locked_until if user else None
    if user is not None and locked_until is not None and locked_until > now:
        wait = int((locked_until - now).total_seconds()) + 1
        raise ApiError(
            429,
            "rate_limited",
            f"too many failed logins; try again in {wait} s",
            headers={"Retry-After": str(wait)},
        )
    if not security.verify_password(user.password_hash if user else None, password) or user is None:
        if user is not None:
            user.failed_logins += 1
            if user.failed_logins >= settings.login_max_failures:
                user.locked_until = now + timedelta(seconds=settings.login_lock_seconds)
                user.failed_logins = 0
        raise ApiError(401, "unauthorized", "wrong username or password")
    if not user.is_active:
        raise ApiError(403, "forbidden", "this account is disabled")
    user.failed_logins = 0
    user.locked_until = None
    return user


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


def end_session(db: Session, token: str) -> None:
    db.execute(delete(BrowserSession).where(BrowserSession.token_hash == security.token_hash(token)))


def create_api_token(
    db: Session, *, user: User, name: str, expires_in_days: float | None
) -> tuple[str, ApiToken]:
    token = security.new_token(security.API_TOKEN_PREFIX)
    expires = utcnow() + timedelta(days=expires_in_days) if expires_in_days else None
    row = ApiToken(
        user_id=user.id,
        name=name,
        token_hash=security.token_hash(token),
        prefix=token[:10],
        expires_at=expires,
    )
    db.add(row)
    db.flush()
    return token, row


def user_for_api_token(db: Session, token: str) -> User | None:
    row = db.scalar(select(ApiToken).where(ApiToken.token_hash == security.token_hash(token)))
    if row is None or row.revoked_at is not None:
        return None
    expires = row.expires_at
    if expires is not None and expires <= utcnow():
        return None
    if not row.user.is_active:
        return None
    return row.user


def revoke_api_token(db: Session, *, user: User, token_id: int) -> ApiToken:
    row = db.get(ApiToken, token_id)
    if row is None or (row.user_id != user.id and user.role != Role.admin):
        raise ApiError(404, "not_found", f"API token {token_id} not found")
    if row.revoked_at is None:
        row.revoked_at = utcnow()
    return row
