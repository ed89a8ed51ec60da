"""Drive-along sessions by their token, so that a dropped connection can be resumed.

A drive-along (:mod:`backend.services.drive_along`) gets a token when it opens; the Drive page
reconnects with it (``&session=TOKEN``) when its socket drops. Until then the session is
*parked*: its clock stopped, its state (simulator, records, labels) kept, for at most
``drive_resume_s`` (a server setting); when that runs out, ``on_expiry`` saves it as a closed
connection always did. A session belongs to the person who opened it: a claim by anyone else
is refused (one person drives a session), and so is a second connection while one is open.

The registry is in-process (a session lives in the API process that steps it) and knows
nothing about sockets; its timers are threads, so the event loop a connection ran on may be
gone when a session expires (each test client connection has a loop of its own). Its refusals
name the field ``session`` (the token, as the socket's query takes it: ``query.session``).
"""

from __future__ import annotations

import secrets
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from backend.domain_errors import Conflict, Forbidden, NotFound

SESSION = "session"
"""The field a refused token is named by: the socket's ``session`` query parameter."""


@dataclass
class _Entry:
    owner_id: int
    project_id: int
    item: Any
    attached: bool = True
    timer: threading.Timer | None = None
    on_expiry: Callable[[], None] | None = field(default=None, repr=False)


class Parking:
    """Open drive-along sessions (attached to a connection or parked), by token."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._entries: dict[str, _Entry] = {}

    def add(self, item: Any, *, owner_id: int, project_id: int) -> str:
        """A new session, attached to the connection that opened it; its token."""
        token = secrets.token_urlsafe(16)
        with self._lock:
            self._entries[token] = _Entry(owner_id, project_id, item)
        return token

    def park(self, token: str, after_s: float, on_expiry: Callable[[], None]) -> bool:
        """The session's connection dropped: keep it for ``after_s`` seconds, then call
        ``on_expiry`` (on a thread of its own). False when it is not kept (``after_s`` 0 or
        unknown token): the caller ends it now."""
        with self._lock:
            entry = self._entries.get(token)
            if entry is None or after_s <= 0:
                self._entries.pop(token, None)
                return False
            entry.attached, entry.on_expiry = False, on_expiry
            entry.timer = threading.Timer(after_s, self._expire, args=(token, entry))
            entry.timer.daemon = True  # a server shutting down saves them first (expire_all)
            entry.timer.start()
        return True

    def _find(self, token: str, user_id: int, project_id: int) -> _Entry:
        entry = self._entries.get(token)
        if entry is None or entry.project_id != project_id:
            raise NotFound(
                "no drive-along session to resume: its time ran out (what was driven was saved)",
                field=SESSION,
            )
        if entry.owner_id != user_id:
            raise Forbidden(
                "this drive-along session is another person's: one person drives a session", field=SESSION
            )
        if entry.attached:
            raise Conflict("this drive-along session is open in another connection", field=SESSION)
        return entry

    def peek(self, token: str, *, user_id: int, project_id: int) -> Any:
        """The parked session ``token``, left parked (to check it before :meth:`claim`)."""
        with self._lock:
            return self._find(token, user_id, project_id).item

    def claim(self, token: str, *, user_id: int, project_id: int) -> Any:
        """The parked session ``token`` for its owner's new connection. 404 when there is no
        such session in this project (or its time ran out), 403 for anyone but the person who
        opened it, 409 while it is open in another connection."""
        with self._lock:
            entry = self._find(token, user_id, project_id)
            if entry.timer is not None:
                entry.timer.cancel()
            entry.attached, entry.timer, entry.on_expiry = True, None, None
            return entry.item

    def forget(self, token: str) -> None:
        """The session has ended (saved and closed by its connection)."""
        with self._lock:
            self._entries.pop(token, None)

    def _expire(self, token: str, entry: _Entry) -> None:
        with self._lock:
            if self._entries.get(token) is not entry or entry.attached:
                return  # claimed in the meantime
            del self._entries[token]
        if entry.on_expiry is not None:
            entry.on_expiry()

    def expire_all(self) -> None:
        """Ends every parked session now, as if its time had run out (server shutdown, tests)."""
        with self._lock:
            parked = [(t, e) for t, e in self._entries.items() if not e.attached]
        for token, entry in parked:
            if entry.timer is not None:
                entry.timer.cancel()
            self._expire(token, entry)

    def __contains__(self, token: str) -> bool:
        with self._lock:
            return token in self._entries


PARKING = Parking()
"""The API process's drive-along sessions."""
