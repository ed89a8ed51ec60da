"""``backseat drives ...``: import drives into a project from the command line.

The import's options are not listed here: they come from the core's declaration
(:data:`backseat.formats.OPTION_FIELDS`) and are validated by the same model as the REST
form (:mod:`backend.importers.options`), with messages naming the CLI's options."""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any, Optional

import typer

from backend.cli.errors import cli_message, cli_name
from backseat.formats import DEFAULT_FORMAT, FORMAT_NAMES, OPTION_FIELDS

app = typer.Typer(help="Import and list drives.", no_args_is_help=True)


_TYPES: dict[str, Any] = {"choice": Optional[str], "sign": int, "text": str, "flag": bool}  # noqa: UP045 - typer


def _option_parameters() -> list[inspect.Parameter]:
    kw = inspect.Parameter.KEYWORD_ONLY
    params = [
        inspect.Parameter(
            "path",
            kw,
            default=typer.Argument(..., exists=True, help="a drive folder, an archive (zip/tar) or a CSV"),
            annotation=Path,
        ),
        inspect.Parameter(
            "project",
            kw,
            default=typer.Option("Demo", help="project name (created if missing)"),
            annotation=str,
        ),
        inspect.Parameter(
            "format", kw, default=typer.Option(DEFAULT_FORMAT, help=" | ".join(FORMAT_NAMES)), annotation=str
        ),
        inspect.Parameter(
            "name", kw, default=typer.Option("", help="drive name (default: from the source)"), annotation=str
        ),
    ]
    for f in OPTION_FIELDS:
        kind = f.kind
        if kind == "number":
            typ: Any = Optional[float] if f.default is None else float  # noqa: UP045 - typer
        else:
            typ = _TYPES[kind]
        params.append(
            inspect.Parameter(
                f.name,
                kw,
                default=typer.Option(f.default, cli_name(f.name), help=f.setting.help),
                annotation=typ,
            )
        )
    return params


def import_drive(**given: Any) -> None:
    """Import one drive atomically, with a progress bar; errors name the file, row and field."""
    from sqlalchemy import select
    from tqdm import tqdm

    from backend.core.config import get_settings
    from backend.db import get_engine, read_session, write_session
    from backend.domain_errors import DomainError
    from backend.importers import ImportFailed, OptionRefused, check_options
    from backend.importers.options import InvalidOptions, to_core, validate
    from backend.models import Drive, Project
    from backend.services.drives import ingest_in_steps
    from backend.storage import Storage

    path: Path = given.pop("path")
    project: str = given.pop("project")
    try:
        form = validate({k: v for k, v in given.items() if v is not None}, name=lambda f: cli_name(f))
    except InvalidOptions as e:
        typer.secho(f"invalid options: {e}", fg="red", err=True)
        raise typer.Exit(2) from None
    settings = get_settings()
    opts = to_core(form, default_theta_max_deg=settings.theta_max_deg)
    try:
        check_options(opts)
    except OptionRefused as e:
        typer.secho(
            "refused: " + "; ".join(f"{cli_name(k)}: {why}" for k, why in e.refused), fg="red", err=True
        )
        raise typer.Exit(2) from None
    except ImportFailed as e:
        typer.secho(f"import failed: {e}", fg="red", err=True)
        raise typer.Exit(2) from None
    storage = Storage.from_settings(settings)
    bars: dict[str, Any] = {}

    def progress(stage: str, done: int, total: int) -> None:
        bar = bars.get(stage)
        if bar is None:
            bar = bars[stage] = tqdm(total=total, desc=stage, unit="frame" if stage == "frames" else "it")
        bar.update(done - bar.n)

    try:
        with write_session() as db:
            proj = db.scalar(select(Project).where(Project.name == project))
            made = proj is None
            if proj is None:
                proj = Project(name=project)
                db.add(proj)
                db.flush()
            project_id = proj.id
        try:
            # short transactions of its own: a running server's writes go ahead meanwhile
            drive_id = ingest_in_steps(
                get_engine(), storage, project_id=project_id, source=path, options=opts, progress=progress
            )
        except BaseException:
            if made:  # nothing of a failed import stays, the project it made included
                with write_session() as db:
                    db.delete(db.get(Project, project_id))
            raise
        with read_session() as db:
            drive = db.get(Drive, drive_id)
            assert drive is not None
            summary = f"drive {drive.id} {drive.name!r}: {drive.n_frames} frames, {drive.duration_s:.1f} s"
    except DomainError as e:
        for bar in bars.values():
            bar.close()
        typer.secho(f"import failed: {cli_message(e)}", fg="red", err=True)
        raise typer.Exit(1) from None
    for bar in bars.values():
        bar.close()
    typer.secho(f"imported {summary} into project {project!r}", fg="green")


import_drive.__signature__ = inspect.Signature(_option_parameters())  # type: ignore[attr-defined]
import_drive.__annotations__ = {p.name: p.annotation for p in _option_parameters()} | {"return": None}
app.command("import")(import_drive)


@app.command("list")
def list_drives(project: str = typer.Option("", help="only this project")) -> None:
    """List drives (id, project, name, frames, duration)."""
    from sqlalchemy import select

    from backend.db import read_session
    from backend.models import Drive, Project

    with read_session() as db:
        q = select(Drive, Project.name).join(Project).where(Drive.deleted_at.is_(None)).order_by(Drive.id)
        if project:
            q = q.where(Project.name == project)
        for d, pname in db.execute(q):
            typer.echo(
                f"{d.id:5d}  {pname:20.20}  {d.name:40.40}  {d.n_frames:7d} frames  {d.duration_s:8.1f} s"
            )


def register(cli: typer.Typer) -> None:
    cli.add_typer(app, name="drives")
