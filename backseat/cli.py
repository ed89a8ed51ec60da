"""The ``backseat`` command. Each area adds its commands as a typer sub-app in
``backseat/commands/``; this module only wires them together, importing the
heavy ones lazily so ``backseat --help`` stays fast.

The server's commands (``serve``, ``setup``, ``admin``, ``db``, ...) are not part of the
core: another distribution adds them through an entry point of the :data:`COMMANDS_GROUP`
group (backseat-server, ``server/pyproject.toml``, installed by ``backseat[server]``). The core
never names the modules that provide them."""

from __future__ import annotations

import importlib
from importlib.metadata import EntryPoint, entry_points

import typer

app = typer.Typer(
    help="Backseat: learn to steer from demonstrations with continuous human feedback.",
    no_args_is_help=True,
)

# (module under backseat.commands, sub-command name); a module that is not there yet is skipped
_SUBAPPS = [
    ("train", None),
    ("evaluate", None),
    ("export", None),
    ("sim", "sim"),
]

COMMANDS_GROUP = "backseat.commands"
"""Entry-point group: each entry names a ``register(app: typer.Typer)`` function that adds
commands to this CLI."""

for _module, _name in _SUBAPPS:
    try:
        mod = importlib.import_module(f"backseat.commands.{_module}")
    except ModuleNotFoundError as exc:
        if exc.name != f"backseat.commands.{_module}":
            raise
        continue
    if _name is None:
        mod.register(app)
    else:
        app.add_typer(mod.app, name=_name)


def _missing_server() -> None:
    """Stands in for ``backseat serve`` where the server is not installed."""
    typer.echo("backseat serve needs the server: pip install 'backseat[server]'", err=True)
    raise typer.Exit(1)


def _left_out(entry: EntryPoint, exc: ModuleNotFoundError) -> bool:
    """Whether an entry point that failed to import is absent rather than broken: its package
    or a third-party package it needs is not installed (an entry left behind, a stack not
    installed). A module missing inside its own package is a bug, and is raised."""
    package = entry.module.split(".")[0]
    missing = exc.name or ""
    return not (missing.startswith(package + ".") and not entry.module.startswith(missing))


def load_plugins(cli: typer.Typer) -> list[str]:
    """Register every installed entry point of :data:`COMMANDS_GROUP` on ``cli``; returns the
    names of those registered (one left out is not an error: the core works without it)."""
    loaded = []
    for entry in entry_points(group=COMMANDS_GROUP):
        try:
            register = entry.load()
        except ModuleNotFoundError as exc:
            if _left_out(entry, exc):
                continue
            raise
        register(cli)
        loaded.append(entry.name)
    return loaded


load_plugins(app)
if "serve" not in {command.name for command in app.registered_commands}:
    app.command("serve", hidden=True)(_missing_server)


if __name__ == "__main__":
    app()
