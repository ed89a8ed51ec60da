"""``backseat setup``, ``backseat serve`` and ``backseat openapi``.

``serve`` starts the API (uvicorn) and one Celery worker per queue as child
processes and stops them all on Ctrl-C or when any of them dies."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    from backseat.commands.admin import db_app

    app.add_typer(db_app, name="db")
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
            f"\n  Admin account created: user 'admin', password: {password}\n"
            "  (shown once; `backseat admin reset-password` sets a new one)\n",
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


def serve(
    host: str = "127.0.0.1",
    port: int = 8000,
    workers: bool = typer.Option(True, help="start Celery workers"),
    api_workers: int = typer.Option(1, help="uvicorn worker processes"),
) -> None:
    """Start the API and the workers; Ctrl-C stops every process started here."""
    cmds = {
        "api": [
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
        ]
    }
    if workers:
        cmds["worker-train"] = _worker_cmd("train,celery", 1)
        cmds["worker-eval"] = _worker_cmd("eval", 1)
    procs = {name: subprocess.Popen(cmd, start_new_session=True) for name, cmd in cmds.items()}
    typer.secho(
        f"Backseat is serving on http://{host}:{port}  (API docs: /api/docs; Ctrl-C stops)",
        fg="green",
    )

    stopping = False

    def stop(*_: object) -> None:
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    exit_code = 0
    try:
        while not stopping:
            for name, proc in procs.items():
                if proc.poll() is not None:
                    typer.secho(
                        f"{name} exited with code {proc.returncode}; stopping the rest",
                        fg="red",
                        err=True,
                    )
                    exit_code = proc.returncode or 1
                    stopping = True
            time.sleep(0.3)
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                # SIGTERM to the leader only: uvicorn and Celery then shut their own children down
                # cleanly (a warm Celery shutdown); the whole group is killed only if that hangs.
                proc.terminate()
        deadline = time.time() + 10
        for proc in procs.values():
            try:
                proc.wait(timeout=max(0.1, deadline - time.time()))
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
    raise typer.Exit(exit_code)
