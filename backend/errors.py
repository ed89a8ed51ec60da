"""One JSON shape for every error the API returns:

    {"error": {"code": "not_found", "message": "drive 7 not found", "details": [...]}}

``details`` lists field errors as {"field": "body.epochs", "message": "..."} so a
client can point at the exact input.

Services raise :mod:`backend.domain_errors`; this module is the one place they become HTTP:
a status per kind, and their fields (paths into the service's arguments, which the routes
pass from the request body) named ``body.<path>``. Routes may still raise :class:`ApiError`
for what only HTTP knows (a path parameter, a header)."""

from __future__ import annotations

import errno
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import DataError, OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeout
from starlette.exceptions import HTTPException as StarletteHTTPException

from backend.domain_errors import (
    Conflict,
    DomainError,
    Forbidden,
    Invalid,
    Malformed,
    NotFound,
    RateLimited,
    TooLarge,
    Unauthenticated,
)


class ApiError(Exception):
    """Raised by services and routes; rendered as the standard error body."""

    def __init__(
        self,
        status: int,
        code: str,
        message: str,
        *,
        details: list[dict[str, Any]] | None = None,
        headers: dict[str, str] | None = None,
    ) -> None:
        super().__init__(message)
        self.status, self.code, self.message = status, code, message
        self.details = details or []
        self.headers = headers


def not_found(what: str) -> ApiError:
    return ApiError(404, "not_found", f"{what} not found")


def validation_error(field: str, message: str) -> ApiError:
    """A 422 naming ``field`` exactly as the client sent it (``query.seed``, a message's ``kind``)."""
    return ApiError(
        422, "validation_error", f"{field}: {message}", details=[{"field": field, "message": message}]
    )


STATUS_OF: dict[type[DomainError], int] = {
    Malformed: 400,
    Unauthenticated: 401,
    Forbidden: 403,
    NotFound: 404,
    Conflict: 409,
    TooLarge: 413,
    Invalid: 422,
    RateLimited: 429,
}
"""The HTTP status of each kind of domain error (the nearest listed base class decides)."""


def status_of(e: DomainError) -> int:
    for cls in type(e).__mro__:
        if cls in STATUS_OF:
            return STATUS_OF[cls]
    return 500


def api_error(e: DomainError, *, prefix: str = "body.") -> ApiError:
    """The API's answer to a domain error. ``prefix``: where the service's arguments came
    from in the request (``body.`` for a JSON body, ``query.`` for a socket's query)."""

    def name(field: str) -> str:
        return prefix + field

    headers: dict[str, str] | None = None
    if isinstance(e, RateLimited):
        headers = {"Retry-After": str(e.retry_after_s)}
    elif isinstance(e, Unauthenticated) and e.token:
        headers = {"WWW-Authenticate": "Bearer"}
    return ApiError(status_of(e), e.code, e.text(name), details=e.details(name), headers=headers)


def disk_full(exc: BaseException) -> ApiError | None:
    """The ApiError for a full disk or exhausted quota (local storage, the upload's temp
    files), or None when ``exc`` is something else."""
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return ApiError(
            507,
            "insufficient_storage",
            "the server's storage is full; nothing was kept of this request. Free space and retry",
            headers={"Retry-After": "60"},
        )
    return None


def database_unavailable() -> ApiError:
    """The database is down or locked, or every pooled connection is busy: retry shortly."""
    return ApiError(
        503,
        "database_unavailable",
        "the database is unavailable; retry shortly",
        headers={"Retry-After": "5"},
    )


def error_body(code: str, message: str, details: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    return {"error": {"code": code, "message": message, "details": details or []}}


_STATUS_CODES = {
    400: "bad_request",
    401: "unauthorized",
    403: "forbidden",
    404: "not_found",
    405: "method_not_allowed",
    409: "conflict",
    413: "too_large",
    429: "rate_limited",
}


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(DomainError)
    async def _domain_error(_req: Request, exc: DomainError) -> JSONResponse:
        e = api_error(exc)
        return JSONResponse(error_body(e.code, e.message, e.details), e.status, headers=e.headers)

    @app.exception_handler(ApiError)
    async def _api_error(_req: Request, exc: ApiError) -> JSONResponse:
        return JSONResponse(error_body(exc.code, exc.message, exc.details), exc.status, headers=exc.headers)

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(_req: Request, exc: StarletteHTTPException) -> JSONResponse:
        code = _STATUS_CODES.get(exc.status_code, "error")
        return JSONResponse(
            error_body(code, str(exc.detail)),
            exc.status_code,
            headers=getattr(exc, "headers", None),
        )

    @app.exception_handler(RequestValidationError)
    async def _validation_error(_req: Request, exc: RequestValidationError) -> JSONResponse:
        details = [
            {"field": ".".join(str(p) for p in err["loc"]), "message": err["msg"]} for err in exc.errors()
        ]
        first = details[0] if details else {"field": "?", "message": "invalid"}
        return JSONResponse(
            error_body("validation_error", f"{first['field']}: {first['message']}", details), 422
        )

    # An id or number beyond what the database column holds (e.g. /drives/9223372036854775808):
    # SQLite raises OverflowError while binding, PostgreSQL a DataError. Both are bad input.
    @app.exception_handler(OverflowError)
    @app.exception_handler(DataError)
    async def _out_of_range(_req: Request, exc: Exception) -> JSONResponse:
        return JSONResponse(
            error_body("validation_error", "a number in the request is out of range for this field"), 422
        )

    @app.exception_handler(OSError)
    async def _os_error(_req: Request, exc: OSError) -> JSONResponse:
        full = disk_full(exc)
        if full is None:
            raise exc
        return JSONResponse(error_body(full.code, full.message), full.status, headers=full.headers)

    # The database is down or locked (OperationalError), or every pooled connection is busy
    # (PoolTimeout): tell the client to retry rather than a bare 500.
    @app.exception_handler(PoolTimeout)
    @app.exception_handler(OperationalError)
    async def _db_down(_req: Request, exc: Exception) -> JSONResponse:
        # The database is unreachable or locked: tell the client to retry rather than a bare 500.
        down = database_unavailable()
        return JSONResponse(error_body(down.code, down.message), down.status, headers=down.headers)
