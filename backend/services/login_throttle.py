"""Login throttling that an attacker cannot turn against a user.

Failures are counted under two keys per attempt, in the database so every API process and
restart sees the same counts:

- the (username, client address) pair: ``login_max_failures`` failures lock that pair out
  for ``login_lock_seconds``, and each further failure doubles the wait up to
  ``login_max_lock_seconds``. A success from the pair clears it. Someone hammering an
  account from one address locks out only themselves: the owner logging in from another
  address is not affected;
- the client address alone, over every username: ``login_address_max_failures`` failures
  lock the address out the same way, so one address cannot guess many accounts slowly each.
  A success does not clear it (or an attacker would log in to their own account between
  guesses). The lock-out refuses every user of the address, the right password too, so it is
  configurable and 0 turns it off (see the setting's note).

The username is taken as typed and never looked up here: a username nobody has is counted,
locked and answered exactly like a real one. A locked-out attempt is refused before its
password is checked, for both. An attempt is counted as failed *before* its password is
checked, in a short transaction, and the password is checked with no transaction open (an
argon2 verification inside one held SQLite's write lock for its whole duration, ~1 s on a
busy machine, and every other write waited): concurrent guesses from one pair still each
take a try, one after another, and a right password then takes its failure back
(:func:`forgive`). Counts are forgotten ``login_forget_after_s`` after their
last failure. Client addresses are what the ASGI server reports (behind the production
proxy, uvicorn's ``--proxy-headers`` makes that the X-Forwarded-For client); an IPv6
address counts as its /64, the block one subscriber usually holds.
"""

from __future__ import annotations

import ipaddress
import math
from dataclasses import dataclass
from datetime import datetime, timedelta

from sqlalchemy import delete, select
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.orm import Session

from backend.core.config import Settings
from backend.domain_errors import RateLimited
from backend.models import LoginThrottle, utcnow


def client_address(host: str | None) -> str:
    """The address failures are counted under: IPv4 as is, IPv6 by its /64."""
    if not host:
        return "unknown"
    try:
        ip = ipaddress.ip_address(host)
    except ValueError:
        return host[:100]
    if isinstance(ip, ipaddress.IPv6Address):
        if ip.ipv4_mapped is not None:
            return str(ip.ipv4_mapped)
        return str(ipaddress.ip_network(f"{ip}/64", strict=False))
    return str(ip)


@dataclass(frozen=True)
class Counted:
    """A login attempt counted as failed while its password is checked: what
    :func:`forgive` takes back if it was right."""

    pair_key: str
    address_key: str | None
    """None when the per-address ceiling was off (nothing was counted there)."""
    address_threshold: int


class Attempt:
    """One login attempt's throttle rows, locked while it is refused or counted (PostgreSQL:
    FOR UPDATE, so concurrent guesses from one pair are counted one after another; SQLite:
    the transaction's write lock)."""

    def __init__(self, db: Session, *, username: str, host: str | None, settings: Settings) -> None:
        address = client_address(host)
        self.db, self.settings, self.now = db, settings, utcnow()
        self.pair_key = f"pair:{address}|{username}"[:200]
        self.address_key = f"addr:{address}"[:200]
        keys = sorted((self.pair_key, self.address_key))  # one lock order: no deadlocks
        for key in keys:
            db.execute(_insert_missing(db, key, self.now))
        rows = db.scalars(
            select(LoginThrottle)
            .where(LoginThrottle.key.in_(keys))
            .order_by(LoginThrottle.key)
            .with_for_update()
        ).all()
        by_key = {r.key: r for r in rows}
        self.pair, self.address = by_key[self.pair_key], by_key[self.address_key]

    def refuse_if_locked(self) -> None:
        """429 with Retry-After while either key is locked out."""
        until = max((r.blocked_until for r in (self.pair, self.address) if r.blocked_until), default=None)
        if until is not None and until > self.now:
            wait = math.ceil((until - self.now).total_seconds())
            raise RateLimited(f"too many failed logins; try again in {wait} s", retry_after_s=wait)

    def count_failure(self) -> Counted:
        """Count the attempt as failed, before its password is checked."""
        s = self.settings
        self._count(self.pair, s.login_max_failures)
        if s.login_address_max_failures:  # 0: no per-address ceiling
            self._count(self.address, s.login_address_max_failures)
        # Housekeeping: forget keys whose last failure is long past.
        old = self.now - timedelta(seconds=s.login_forget_after_s)
        self.db.execute(
            delete(LoginThrottle).where(
                LoginThrottle.last_failure_at < old,
                (LoginThrottle.blocked_until.is_(None)) | (LoginThrottle.blocked_until < self.now),
            )
        )
        return Counted(
            pair_key=self.pair_key,
            address_key=self.address_key if s.login_address_max_failures else None,
            address_threshold=s.login_address_max_failures,
        )

    def _count(self, row: LoginThrottle, threshold: int) -> None:
        s = self.settings
        if row.last_failure_at < self.now - timedelta(seconds=s.login_forget_after_s):
            row.failures = 0
        row.failures += 1
        row.last_failure_at = self.now
        if row.failures >= threshold:
            doublings = min(row.failures - threshold, 32)
            wait = min(s.login_lock_seconds * 2**doublings, s.login_max_lock_seconds)
            row.blocked_until = self.now + timedelta(seconds=wait)


def forgive(db: Session, counted: Counted) -> None:
    """The attempt's password was right: its pair's count is cleared, and the address's loses
    the failure the attempt was counted with (a success never clears the address: see the
    module's note). A lock-out that failure set is lifted once the count is back under the
    ceiling; one that other failures set stays."""
    db.execute(delete(LoginThrottle).where(LoginThrottle.key == counted.pair_key))
    if counted.address_key is None:
        return
    row = db.scalar(select(LoginThrottle).where(LoginThrottle.key == counted.address_key).with_for_update())
    if row is None:  # forgotten meanwhile
        return
    row.failures = max(row.failures - 1, 0)
    if row.failures < counted.address_threshold:
        row.blocked_until = None


def _insert_missing(db: Session, key: str, now: datetime):
    dialect = postgresql if db.get_bind().dialect.name == "postgresql" else sqlite
    return (
        dialect.insert(LoginThrottle)
        .values(key=key, failures=0, last_failure_at=now)
        .on_conflict_do_nothing(index_elements=["key"])
    )
