"""The FastAPI application: ``create_app()`` for tests and embedding, ``app`` for uvicorn."""

from __future__ import annotations

import logging
import weakref
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request
from fastapi.responses import FileResponse, JSONResponse
from fastapi.routing import APIRoute, iter_route_contexts
from fastapi.staticfiles import StaticFiles
from starlette.convertors import Convertor, register_url_convertor
from starlette.exceptions import HTTPException as StarletteHTTPException

from backend.api.main import api_router
from backend.core.config import Settings, get_settings
from backend.core.request_guard import RequestGuard
from backend.db import make_engine
from backend.errors import error_body, install_error_handlers


def _operation_id(route: APIRoute) -> str:
    # Stable ids like "auth-login" so the generated frontend client reads well.
    return f"{route.tags[0]}-{route.name}" if route.tags else route.name


API_DESCRIPTION = """Every error has one JSON body (`ErrorResponse`). Besides the statuses each
operation lists, any path under `/api` answers:

- **404** when no route has that path (never the web app's page);
- **405** when the path exists but does not take the method; its `Allow` header lists every
  method the path takes (e.g. `PUT /api/jobs` → `Allow: GET, POST`). `OPTIONS` and `HEAD` are
  answered the same way unless the path lists them."""


class _NotApiPath(Convertor[str]):
    """A path of the web app: anything but ``api`` and what lies under it, so no API request,
    whatever its method, reaches the web app's catch-all."""

    regex = r"(?!api(?:/|$)).*"

    def convert(self, value: str) -> str:
        return value

    def to_string(self, value: str) -> str:
        return value


register_url_convertor("not_api", _NotApiPath())


def allowed_methods(app: FastAPI, path: str) -> list[str]:
    """Every method some route of ``app`` takes at ``path``, sorted (for ``Allow``)."""
    methods: set[str] = set()
    for route in iter_route_contexts(app.router.routes):
        regex, route_methods = getattr(route, "path_regex", None), route.methods
        if regex is not None and route_methods and regex.match(path):
            methods |= set(route_methods)
    return sorted(methods)


def _install_routing_errors(app: FastAPI) -> None:
    # Starlette answers a method the path does not take with the methods of the first route
    # that has the path only (PUT /api/jobs gave "Allow: POST" though GET is served too).
    @app.exception_handler(405)
    async def _method_not_allowed(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        allow = allowed_methods(app, request.url.path)
        message = f"{request.method} is not allowed on {request.url.path}; it takes {', '.join(allow)}"
        return JSONResponse(
            error_body("method_not_allowed", message), 405, headers={"Allow": ", ".join(allow)}
        )

    @app.exception_handler(404)
    async def _no_route(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        detail = str(exc.detail)
        if detail == "Not Found":  # the router's own: no route has this path
            detail = f"no route {request.url.path}"
        return JSONResponse(error_body("not_found", detail), 404, headers=getattr(exc, "headers", None))


def create_app(settings: Settings | None = None) -> FastAPI:
    from backend.queue import make_celery
    from backseat import __version__

    settings = settings or get_settings()
    logging.basicConfig(level=settings.log_level.upper())
    app = FastAPI(
        title="Backseat",
        version=__version__,
        docs_url="/api/docs",
        redoc_url=None,
        openapi_url="/api/openapi.json",
        generate_unique_id_function=_operation_id,
        description=API_DESCRIPTION,
    )
    app.state.settings = settings
    app.state.engine = make_engine(settings.database_url)
    # Writing requests queue for SQLite's single writer (backend.api.deps.sqlite_writer_turn).
    sqlite = settings.database_url.startswith("sqlite")
    app.state.sqlite_write_locks = weakref.WeakKeyDictionary() if sqlite else None
    app.state.celery = make_celery(settings)
    install_error_handlers(app)
    _install_routing_errors(app)
    # Outside the routes: checks a body's credentials and size before any of it is read.
    app.add_middleware(RequestGuard)
    app.include_router(api_router)
    _mount_frontend(app, settings.frontend_dir)
    _finish_openapi(app, settings)
    return app


def _finish_openapi(app: FastAPI, settings: Settings) -> None:
    """The OpenAPI says what the server enforces: bounds that are server settings are this
    server's (the committed file has the defaults), and integer bounds are exact integers."""
    generate = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = generate()
            _exact_integer_bounds(schema)
            token = schema["components"]["schemas"]["ApiTokenCreate"]["properties"]["expires_in_days"]
            token["maximum"] = settings.api_token_max_days
        return app.openapi_schema  # type: ignore[return-value]

    app.openapi = openapi  # type: ignore[method-assign]


_BOUNDS = ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum")


def _exact_integer_bounds(node: Any) -> None:
    # FastAPI's OpenAPI models keep a body field's bounds as floats, and 2**63 - 1 as a float
    # is 2**63, one past what the database holds: put back the integers pydantic declared.
    from backend.schemas.base import INT64_MAX, INT64_MIN

    if isinstance(node, dict):
        if node.get("type") == "integer":
            for key in _BOUNDS:
                value = node.get(key)
                if isinstance(value, float) and value.is_integer():
                    if abs(value) < 2**53:
                        node[key] = int(value)
                    else:
                        node[key] = INT64_MAX if value > 0 else INT64_MIN
        for child in node.values():
            _exact_integer_bounds(child)
    elif isinstance(node, list):
        for child in node:
            _exact_integer_bounds(child)


def _mount_frontend(app: FastAPI, dist: Path) -> None:
    """Serve the built Preact app; unknown non-API paths fall back to index.html (client routing).
    The catch-all never matches under /api (``not_api``): there the router answers 404 or 405."""
    index = dist / "index.html"
    if (dist / "assets").is_dir():
        app.mount("/assets", StaticFiles(directory=dist / "assets"), name="assets")

    @app.get("/{path:not_api}", include_in_schema=False)
    def spa(path: str, request: Request):
        target = (dist / path).resolve()
        if path and target.is_file() and target.is_relative_to(dist.resolve()):
            return FileResponse(target)
        if index.is_file():
            return FileResponse(index, headers={"Cache-Control": "no-cache"})
        return JSONResponse(
            error_body(
                "not_found",
                "frontend not built: run `make run` or `npm --prefix frontend run build`",
            ),
            404,
        )


app: FastAPI  # created lazily by __getattr__ below


def __getattr__(name: str) -> FastAPI:
    # ``uvicorn backend.main:app`` builds the app on first access, so importing this module is cheap.
    if name == "app":
        global app
        app = create_app()
        return app
    raise AttributeError(name)
