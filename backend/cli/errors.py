"""Domain errors as the command line says them: the one place a service's field (an
argument's path, ``fps`` or ``config.snapshot_id``) becomes the CLI's option (``--fps``,
``--snapshot-id``: the last part of the path, as typer spells it)."""

from __future__ import annotations

from backend.domain_errors import DomainError


def cli_name(field: str) -> str:
    """A service's field as the CLI spells its option: ``steering_units`` -> ``--steering-units``."""
    return "--" + field.rsplit(".", 1)[-1].replace("_", "-")


def cli_message(e: DomainError) -> str:
    """The error's message with each field named as the CLI's option."""
    return e.text(cli_name)
