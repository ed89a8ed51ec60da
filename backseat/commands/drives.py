"""``backseat drives ...``: import drives into a project from the command line."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

app = typer.Typer(help="Import and list drives.", no_args_is_help=True)


@app.command("import")
def import_drive(
    path: Path = typer.Argument(..., exists=True, help="a drive folder, an archive (zip/tar) or a CSV"),
    project: str = typer.Option("Demo", help="project name (created if missing)"),
    format: str = typer.Option("backseat", help="backseat | udacity | authors | donkey | video"),
    name: str = typer.Option("", help="drive name (default: from the source)"),
    theta_max_deg: float = typer.Option(50.0, help="the vehicle's maximum steering angle"),
    steering_units: str = typer.Option("", help="normalized | degrees | radians (default: the format's)"),
    steering_sign: int = typer.Option(1, help="-1 when the source's positive steering means left"),
    fps: float = typer.Option(0.0, help="frame rate for sources without timestamps"),
    annotator: str = typer.Option("", help="annotator name for labels the source carries"),
) -> None:
    """Import one drive atomically, with a progress bar; errors name the file, row and field."""
    from sqlalchemy import select
    from tqdm import tqdm

    from backend.core.config import get_settings
    from backend.db import write_session
    from backend.errors import ApiError
    from backend.importers import ImportOptions
    from backend.models import Project
    from backend.services.drives import ingest
    from backend.storage import Storage

    settings = get_settings()
    storage = Storage.from_settings(settings)
    opts = ImportOptions(
        format=format,  # type: ignore[arg-type]
        name=name,
        theta_max_deg=theta_max_deg,
        steering_units=steering_units or None,  # type: ignore[arg-type]
        steering_sign=1 if steering_sign >= 0 else -1,
        fps=fps,
        annotator=annotator,
    )
    bars: dict[str, Any] = {}

    def progress(stage: str, done: int, total: int) -> None:
        bar = bars.get(stage)
        if bar is None:
            bar = bars[stage] = tqdm(total=total, desc=stage, unit="frame" if stage == "frames" else "it")
        bar.update(done - bar.n)

    try:
        with write_session() as db:
            proj = db.scalar(select(Project).where(Project.name == project))
            if proj is None:
                proj = Project(name=project)
                db.add(proj)
                db.flush()
            drive = ingest(db, storage, project=proj, source=path, options=opts, progress=progress)
            summary = f"drive {drive.id} {drive.name!r}: {drive.n_frames} frames, {drive.duration_s:.1f} s"
    except ApiError as e:
        for bar in bars.values():
            bar.close()
        typer.secho(f"import failed: {e.message}", fg="red", err=True)
        raise typer.Exit(1) from None
    for bar in bars.values():
        bar.close()
    typer.secho(f"imported {summary} into project {project!r}", fg="green")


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
