"""The FastAPI application: ``create_app()`` for tests and embedding, ``app`` for uvicorn."""

from __future__ import annotations

import logging
import weakref
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.responses import FileResponse, JSONResponse
from fastapi.routing import APIRoute
from fastapi.staticfiles import StaticFiles

from backend.api.main import api_router
from backend.core.config import Settings, get_settings
from backend.core.request_guard import RequestGuard
from backend.db import make_engine
from backend.errors import error_body, install_error_handlers


def _operation_id(route: APIRoute) -> str:
    # Stable ids like "auth-login" so the generated frontend client reads well.
    return f"{route.tags[0]}-{route.name}" if route.tags else route.name


def create_app(settings: Settings | None = None) -> FastAPI:
    from backseat import __version__
    from worker.celery_app import make_celery

    settings = settings or get_settings()
    logging.basicConfig(level=settings.log_level.upper())
    app = FastAPI(
        title="Backseat",
        version=__version__,
        docs_url="/api/docs",
        redoc_url=None,
        openapi_url="/api/openapi.json",
        generate_unique_id_function=_operation_id,
    )
    app.state.settings = settings
    app.state.engine = make_engine(settings.database_url)
    # Writing requests queue for SQLite's single writer (backend.api.deps.sqlite_writer_turn).
    sqlite = settings.database_url.startswith("sqlite")
    app.state.sqlite_write_locks = weakref.WeakKeyDictionary() if sqlite else None
    app.state.celery = make_celery(settings)
    install_error_handlers(app)
    # Outside the routes: checks a body's credentials and size before any of it is read.
    app.add_middleware(RequestGuard)
    app.include_router(api_router)
    _mount_frontend(app, settings.frontend_dir)
    return app


def _mount_frontend(app: FastAPI, dist: Path) -> None:
    """Serve the built Preact app; unknown non-API paths fall back to index.html (client routing)."""
    index = dist / "index.html"
    if (dist / "assets").is_dir():
        app.mount("/assets", StaticFiles(directory=dist / "assets"), name="assets")

    @app.get("/{path:path}", include_in_schema=False)
    def spa(path: str, request: Request):
        if path.startswith("api/") or path == "api":
            return JSONResponse(error_body("not_found", f"no API route {request.url.path}"), 404)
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
