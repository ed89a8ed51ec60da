"""Passwords (argon2id), random tokens and their hashes.

Session cookies and API tokens are random 256-bit values; only their SHA-256 is
stored, so a leaked database does not log anyone in. Passwords use argon2id."""

from __future__ import annotations

import hashlib
import hmac
import secrets

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError

_hasher = PasswordHasher()
# Verified against when the username does not exist, so both paths cost the same time.
_DUMMY_HASH = _hasher.hash("not-a-real-password")

API_TOKEN_PREFIX = "bst_"
SESSION_COOKIE = "backseat_session"
CSRF_COOKIE = "backseat_csrf"
CSRF_HEADER = "X-CSRF-Token"


def hash_password(password: str) -> str:
    return _hasher.hash(password)


def verify_password(password_hash: str | None, password: str) -> bool:
    """Costs one argon2 verification whether the account exists, has no usable hash (an
    account for imported labels) or not, so the time does not tell them apart."""
    real = password_hash is not None and password_hash.startswith("$argon2")
    try:
        ok = _hasher.verify(password_hash if real and password_hash else _DUMMY_HASH, password)
    except (VerificationError, InvalidHashError):
        return False
    return ok and real


def new_token(prefix: str = "") -> str:
    return prefix + secrets.token_urlsafe(32)


def token_hash(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


def same(a: str, b: str) -> bool:
    return hmac.compare_digest(a.encode(), b.encode())


def generate_password() -> str:
    return secrets.token_urlsafe(12)
