"""A pure ASGI middleware in front of the app: a request body is bounded and, on a route that
needs a login, authenticated before the app reads a byte of it.

Without it FastAPI parses (and Starlette spools to temporary files) a whole multipart body
before the route's dependencies run, so an anonymous 200 MB POST was written to disk before
its 401. Here, per request with a body:

1. the route is found the way the router will find it; its policy says whether it needs a
   login (its dependencies include ``get_current_user``) and its limit (``max_upload_bytes``
   for routes that take files, ``max_body_bytes`` for the others, both in Settings);
2. a route that needs a login gets its credentials checked with the same function the route's
   dependency uses (``backend.services.users.user_for_credentials``): 401 (or 403 for a missing
   CSRF header) is answered without reading the body. Small JSON bodies (a declared length up
   to ``PRECHECK_ABOVE_BYTES``, e.g. label batches) skip this early check, which cost ~2 ms a
   request here: they are held in memory, never written, and the route's dependency answers
   the same 401 once they are read. Uploads and bodies without a length are always checked;
3. a Content-Length over the limit is a 413 at once; a body without one (chunked) is counted
   as it arrives and stopped with a 413 at the limit.

Requests without a body (GET and the like) pass untouched, so they cost nothing extra. The
route's own dependency still authenticates every request: this is a gate, not the source of
truth. Errors use the API's one JSON shape (backend.errors)."""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import anyio.to_thread
from fastapi import params
from sqlalchemy.exc import OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeout
from starlette.datastructures import Headers
from starlette.exceptions import HTTPException
from starlette.routing import Match
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from backend.domain_errors import DomainError
from backend.errors import ApiError, api_error, database_unavailable, error_body


@dataclass(frozen=True)
class RoutePolicy:
    needs_login: bool
    takes_files: bool


PUBLIC = RoutePolicy(needs_login=False, takes_files=False)
# Below this declared size a JSON body is simply read (in memory) and the route authenticates.
PRECHECK_ABOVE_BYTES = 64 * 1024


class BodyTooLarge(HTTPException):
    """Raised from ``receive`` once a streamed body passes its limit. An HTTPException, so
    FastAPI's body parsing re-raises it and the app's handler renders the 413."""

    def __init__(self, limit: int) -> None:
        super().__init__(413, f"the request body is over this route's limit of {_size(limit)}")


def _size(n: int) -> str:
    for unit, scale in (("GiB", 1024**3), ("MiB", 1024**2), ("KiB", 1024)):
        if n >= scale and n % scale == 0:
            return f"{n // scale} {unit}"
    return f"{n} bytes"


def _leaves(routes: Iterable[Any]) -> Iterator[Any]:
    # FastAPI keeps an included router as one nested entry (effective_candidates); older
    # versions copy its routes into the parent. Walk both, in the router's own order.
    for r in routes:
        if hasattr(r, "effective_candidates"):
            yield from _leaves(r.effective_candidates())
        else:
            yield r


def _depends_on(dependant: Any, target: Any) -> bool:
    return any(d.call is target or _depends_on(d, target) for d in dependant.dependencies)


def policy_of(route: Any) -> RoutePolicy:
    """The policy of one route: its dependencies and body parameters say it."""
    from backend.api.deps import get_current_user

    dependant = getattr(route, "dependant", None)
    if dependant is None:
        return PUBLIC
    files = any(isinstance(p.field_info, (params.File, params.Form)) for p in _body_params(dependant))
    return RoutePolicy(needs_login=_depends_on(dependant, get_current_user), takes_files=files)


def _body_params(dependant: Any) -> Iterator[Any]:
    yield from dependant.body_params
    for d in dependant.dependencies:
        yield from _body_params(d)


def route_policies(app: Any) -> list[tuple[Any, RoutePolicy]]:
    """(route, policy) for every route of ``app``, in matching order."""
    return [(r, policy_of(r)) for r in _leaves(app.router.routes)]


class RequestGuard:
    def __init__(self, app: ASGIApp) -> None:
        self.app = app
        self._policies: list[tuple[Any, RoutePolicy]] | None = None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = Headers(scope=scope)
        declared = headers.get("content-length")
        chunked = "transfer-encoding" in headers
        if not chunked and (declared is None or declared.strip() in ("", "0")):
            await self.app(scope, receive, send)  # no body: nothing to guard
            return
        fastapi_app = scope["app"]
        settings = fastapi_app.state.settings
        policy = self._policy_for(fastapi_app, scope)
        limit = settings.max_upload_bytes if policy.takes_files else settings.max_body_bytes
        small = not chunked and not policy.takes_files and _int(declared) <= PRECHECK_ABOVE_BYTES
        if policy.needs_login and not small:
            refusal = await anyio.to_thread.run_sync(_check_credentials, fastapi_app, scope)
            if refusal is not None:
                await _respond(
                    send, refusal.status, error_body(refusal.code, refusal.message), refusal.headers
                )
                return
        if declared is not None and not chunked:
            try:
                length = int(declared)
            except ValueError:
                await _respond(send, 400, error_body("bad_request", "Content-Length is not a number"))
                return
            if length > limit:
                too_large = BodyTooLarge(limit)
                await _respond(send, 413, error_body("too_large", str(too_large.detail)))
                return
        await self._call_counting(scope, receive, send, limit)

    def _policy_for(self, app: Any, scope: Scope) -> RoutePolicy:
        if self._policies is None:  # routes are fixed once the app serves
            self._policies = route_policies(app)
        for route, policy in self._policies:
            match, _ = route.matches(scope)
            if match is Match.FULL:
                return policy
        # No route takes this method at this path: the router answers 404 or 405 without
        # reading the body, so there is nothing to guard (and a 405 must not become a 401).
        return PUBLIC

    async def _call_counting(self, scope: Scope, receive: Receive, send: Send, limit: int) -> None:
        seen = 0
        started = False

        async def counted_receive() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    raise BodyTooLarge(limit)
            return message

        async def tracked_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, counted_receive, tracked_send)
        except BodyTooLarge as e:
            # Read outside FastAPI's body parsing (a route reading the stream itself).
            if started:
                raise
            await _respond(send, 413, error_body("too_large", str(e.detail)))


def _int(value: str | None) -> int:
    try:
        return int(value or "")
    except ValueError:
        return -1


def _check_credentials(app: Any, scope: Scope) -> ApiError | None:
    """The refusal the route's own dependency would give these credentials, or None."""
    from starlette.requests import Request

    from backend.api.deps import credentials_of
    from backend.db import session_factory
    from backend.services import users

    request = Request(scope)
    try:
        with session_factory(app.state.engine, write=False)() as db:
            users.user_for_credentials(db, **credentials_of(request), settings=app.state.settings)
    except ApiError as e:
        return e
    except DomainError as e:
        return api_error(e)
    except (OperationalError, PoolTimeout):
        # Outside the app's exception handlers here: answer what they would.
        return database_unavailable()
    return None


async def _respond(
    send: Send, status: int, body: dict[str, Any], headers: dict[str, str] | None = None
) -> None:
    payload = json.dumps(body).encode()
    raw = [(b"content-type", b"application/json"), (b"content-length", str(len(payload)).encode())]
    # The body was not read: tell the client this connection is done with.
    raw.append((b"connection", b"close"))
    raw += [(k.lower().encode(), v.encode()) for k, v in (headers or {}).items()]
    await send({"type": "http.response.start", "status": status, "headers": raw})
    await send({"type": "http.response.body", "body": payload})
