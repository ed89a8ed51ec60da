"""``backseat setup``, ``backseat serve``, ``backseat worker`` and ``backseat openapi``.

``serve`` starts the API (uvicorn) and one Celery worker per queue as child processes and
keeps them running (:mod:`backend.cli.supervisor`): one that dies is restarted, so a killed
worker never takes the API down. Only Ctrl-C, or the API failing to start, stops them all.
Their output goes to ``<data dir>/log/<name>.log`` unless ``--verbose``."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    app.command("setup")(setup)
    app.command("serve")(serve)
    app.command("openapi")(openapi)
    app.command("worker")(worker)


def setup(demo: bool = typer.Option(True, help="seed the demo project")) -> None:
    """Migrate the database, create the admin account (printing its password once) and seed the demo."""
    from backend.core.config import get_settings
    from backend.db import write_session
    from backend.migrate import upgrade
    from backend.services.setup import ensure_admin, seed_demo

    settings = get_settings()
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    upgrade(settings.database_url)
    with write_session() as db:
        password = ensure_admin(db)
        if demo:
            seed_demo(db)
    if password:
        typer.secho(
            f"Admin account created: user 'admin', password: {password}  "
            "(shown once; `backseat admin reset-password` sets a new one)",
            fg="green",
            bold=True,
        )


def openapi(path: Path = typer.Argument(None, help="output file; default stdout")) -> None:
    """Write the OpenAPI document (the frontend's typed client is generated from it)."""
    os.environ.setdefault("BACKSEAT_ENV", "development")
    from backend.main import create_app

    doc = json.dumps(create_app().openapi(), indent=2, sort_keys=True) + "\n"
    if path is None:
        sys.stdout.write(doc)
    else:
        path.write_text(doc)


def _worker_cmd(queue: str, concurrency: int) -> list[str]:
    return [
        sys.executable,
        "-m",
        "celery",
        "-A",
        "worker.celery_app",
        "--quiet",  # no ASCII-art banner; the worker's log says what it serves
        "worker",
        "-Q",
        queue,
        "-n",
        f"{queue}@%h",
        "-c",
        str(concurrency),
        "--pool",
        "prefork",
        "--loglevel",
        "INFO",
    ]


def worker(
    queue: str = typer.Option("train,eval,celery", help="comma-separated queues"),
    concurrency: int = 1,
) -> None:
    """Run one Celery worker in the foreground."""
    os.execv(sys.executable, _worker_cmd(queue, concurrency))


def _discard_abandoned_imports() -> None:
    """Remove the hidden drives that imports killed mid-way left (services.drives)."""
    import logging

    from backend.core.config import get_settings
    from backend.db import get_engine
    from backend.services.drives import ABANDONED_AFTER, discard_abandoned_imports
    from backend.storage import Storage

    try:
        n = discard_abandoned_imports(get_engine(), Storage.from_settings(get_settings()))
    except Exception:  # noqa: BLE001 - not migrated yet, database down: the API reports it
        logging.getLogger(__name__).warning("could not look for abandoned imports", exc_info=True)
        return
    if n:
        typer.secho(f"removed {n} drive import(s) abandoned over {ABANDONED_AFTER} ago", fg="yellow")


def serve(
    host: str = "127.0.0.1",
    port: int = 8000,
    workers: bool = typer.Option(True, help="start Celery workers"),
    api_workers: int = typer.Option(1, help="uvicorn worker processes"),
    verbose: bool = typer.Option(False, "--verbose", "-v", help="show every process's log here"),
) -> None:
    """Start the API and the workers and keep them running; Ctrl-C stops every process started here."""
    from backend.cli.supervisor import Child, Supervisor
    from backend.core.config import get_settings

    _discard_abandoned_imports()
    log_dir = None if verbose else get_settings().data_dir / "log"
    children = [
        Child(
            "api",
            [
                sys.executable,
                "-m",
                "uvicorn",
                "backend.main:app",
                "--host",
                host,
                "--port",
                str(port),
                "--workers",
                str(api_workers),
                "--proxy-headers",
            ],
            ready_port=(host, port),
        )
    ]
    if workers:
        children.append(Child("worker-train", _worker_cmd("train,celery", 1)))
        children.append(Child("worker-eval", _worker_cmd("eval", 1)))
    url = f"http://{host}:{port}"
    supervisor = Supervisor(
        children,
        log_dir=log_dir,
        on_ready=lambda: typer.secho(
            f"Backseat is serving on {url}  (API docs: {url}/api/docs; Ctrl-C stops)", fg="green"
        ),
    )
    raise typer.Exit(supervisor.run())
