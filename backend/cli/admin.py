"""``backseat admin ...`` and ``backseat db ...``: accounts and the database."""

from __future__ import annotations

import typer

app = typer.Typer(help="Accounts: create users, reset passwords.", no_args_is_help=True)


def register(cli: typer.Typer) -> None:
    cli.add_typer(app, name="admin")
    cli.add_typer(db_app, name="db")


@app.command("create-user")
def create_user(
    username: str,
    role: str = typer.Option("annotator", help="admin, annotator or viewer"),
    password: str = typer.Option(None, help="default: generate and print one"),
) -> None:
    """Create a user."""
    from backend.cli.errors import cli_message
    from backend.core.security import generate_password
    from backend.db import write_session
    from backend.domain_errors import DomainError
    from backend.models import Role
    from backend.services import users

    try:
        role_value = Role(role)
    except ValueError:
        raise typer.BadParameter(f"--role must be one of {', '.join(r.value for r in Role)}") from None
    pw = password or generate_password()
    try:
        with write_session() as db:
            users.create_user(db, username=username, password=pw, role=role_value)
    except DomainError as exc:
        typer.echo(f"error: {cli_message(exc)}", err=True)
        raise typer.Exit(1) from None
    typer.echo(f"created {role_value.value} {username!r}" + ("" if password else f" with password: {pw}"))


@app.command("reset-password")
def reset_password(
    username: str = typer.Argument("admin"),
    password: str = typer.Option(None, help="default: generate and print one"),
) -> None:
    """Set a new password (and log out every browser and revoke every API token of that user)."""
    from sqlalchemy import select

    from backend.core.security import generate_password
    from backend.db import write_session
    from backend.models import User
    from backend.services import users

    pw = password or generate_password()
    with write_session() as db:
        user = db.scalar(select(User).where(User.username == username))
        if user is None:
            typer.echo(f"error: no user {username!r}", err=True)
            raise typer.Exit(1)
        users.set_password(db, user=user, password=pw)
    typer.echo(f"new password for {username!r}: {pw}" if not password else f"password for {username!r} set")


db_app = typer.Typer(help="Database migrations.", no_args_is_help=True)


@db_app.command("upgrade")
def db_upgrade(revision: str = "head") -> None:
    """Apply migrations (to the head revision by default)."""
    from backend.core.config import get_settings
    from backend.migrate import upgrade

    upgrade(get_settings().database_url, revision)


@db_app.command("downgrade")
def db_downgrade(revision: str) -> None:
    from backend.core.config import get_settings
    from backend.migrate import downgrade

    downgrade(get_settings().database_url, revision)
