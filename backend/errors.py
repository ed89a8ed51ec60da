"""One JSON shape for every error the API returns:

    {"error": {"code": "not_found", "message": "drive 7 not found", "details": [...]}}

``details`` lists field errors as {"field": "body.epochs", "message": "..."} so a
client can point at the exact input."""

from __future__ import annotations

import errno
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import DataError, OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeout
from starlette.exceptions import HTTPException as StarletteHTTPException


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
