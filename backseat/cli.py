"""The ``backseat`` command. Each area adds its commands as a typer sub-app in
``backseat/commands/``; this module only wires them together, importing the
heavy ones lazily so ``backseat --help`` stays fast.

The server's commands (``serve``, ``setup``, ``admin``, ``db``, ...) are not part of the
core: they live in the modules named in :data:`EXTENSIONS` and are added only where they
can be imported, i.e. where ``backseat[server]`` is installed."""

from __future__ import annotations

import importlib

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

EXTENSIONS = ("backend.cli",)
"""Modules outside the core, each with ``register(app)``, loaded by name (the core never
imports them); one whose package or third-party stack is missing is left out."""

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


def _load_extensions(cli: typer.Typer) -> list[str]:
    """Register every importable extension; returns the ones left out."""
    left_out = []
    for name in EXTENSIONS:
        try:
            ext = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            # Not installed (the package or a third-party dependency) means left out; a module
            # missing inside the extension's own package is a bug and is raised.
            package = name.split(".")[0]
            missing = exc.name or ""
            if missing.startswith(package + ".") and not name.startswith(missing):
                raise
            left_out.append(name)
            continue
        ext.register(cli)
    return left_out


if _load_extensions(app):
    app.command("serve", hidden=True)(_missing_server)


if __name__ == "__main__":
    app()
