"""The server's commands (``serve``, ``setup``, ``worker``, ``openapi``, ``db``, ``admin``),
added to the core's ``backseat`` CLI where ``backseat[server]`` is installed.

Each module named in :data:`MODULES` has ``register(app)``; a new command set is one module
here plus its name in that tuple. Importing this package fails with ``ModuleNotFoundError``
when the server's stack is missing, which is how ``backseat.cli`` knows to leave these out;
the check is by spec only, so ``backseat --help`` stays fast."""

from __future__ import annotations

import importlib
from importlib.util import find_spec

import typer

MODULES = ("serve", "admin", "drives")
"""Modules under ``backend.cli``, each with ``register(app: typer.Typer)``."""

SERVER_STACK = ("fastapi", "uvicorn", "sqlalchemy", "alembic", "celery")
"""Top-level packages of the ``server`` extra that every command here needs."""

for _package in SERVER_STACK:
    if find_spec(_package) is None:
        raise ModuleNotFoundError(
            f"{_package} is not installed: pip install 'backseat[server]'", name=_package
        )


def register(app: typer.Typer) -> None:
    """Add every server command to ``app``."""
    for name in MODULES:
        importlib.import_module(f"{__name__}.{name}").register(app)
