"""The ``backseat`` command. Each area adds its commands as a typer sub-app in
``backseat/commands/``; this module only wires them together, importing the
heavy ones lazily so ``backseat --help`` stays fast."""

from __future__ import annotations

import importlib

import typer

app = typer.Typer(
    help="Backseat: learn to steer from demonstrations with continuous human feedback.",
    no_args_is_help=True,
)

# (module under backseat.commands, sub-command name); a module that is not there yet is skipped
_SUBAPPS = [
    ("serve", None),
    ("admin", "admin"),
    ("train", None),
    ("evaluate", None),
    ("sim", "sim"),
    ("drives", "drives"),
]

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


if __name__ == "__main__":
    app()
