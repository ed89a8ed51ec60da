"""The errors services raise, in the domain's words: what is missing, in conflict, invalid or
not allowed, and which of the service's inputs it concerns. They know nothing of HTTP; each
edge maps them once: the API (:mod:`backend.errors`: a status, the JSON error body, fields as
``body.<path>``), the CLI (:mod:`backend.cli.errors`: fields as ``--option`` names) and the
worker (which catches them by kind).

A field is a dotted path into the service's keyword arguments (``config.snapshot_id``,
``samples.3.c_deg``). A field that names something other than an argument (a path id, a
file's row, a socket message's key) is ``exact``: every edge shows it as it is."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import ClassVar


@dataclass(frozen=True)
class Problem:
    field: str
    message: str


def _same(field: str) -> str:
    return field


class DomainError(Exception):
    """``message`` is the first problem's message when ``field`` is given (the text then
    names each problem's field, as the edge spells it), else the whole text. ``code`` is the
    machine-readable kind clients switch on; each subclass has its default."""

    default_code: ClassVar[str] = "error"

    def __init__(
        self,
        message: str,
        *,
        field: str | None = None,
        more: Iterable[Problem | tuple[str, str]] = (),
        code: str | None = None,
        exact: bool = False,
        summary: str | None = None,
    ) -> None:
        first = [Problem(field, message)] if field is not None else []
        self.problems = first + [p if isinstance(p, Problem) else Problem(*p) for p in more]
        self.code = code or self.default_code
        self.exact = exact
        self._summary = summary if summary is not None else (None if self.problems else message)
        super().__init__(self.text())

    def field_name(self, name: Callable[[str], str]) -> Callable[[str], str]:
        """How an edge spells this error's fields: ``name`` unless they are exact."""
        return _same if self.exact else name

    def text(self, name: Callable[[str], str] = _same) -> str:
        """The message, each field spelled by ``name`` (``body.x`` for the API, ``--x`` for the CLI)."""
        if self._summary is not None:
            return self._summary
        spell = self.field_name(name)
        return "; ".join(f"{spell(p.field)}: {p.message}" for p in self.problems)

    def details(self, name: Callable[[str], str] = _same) -> list[dict[str, str]]:
        spell = self.field_name(name)
        return [{"field": spell(p.field), "message": p.message} for p in self.problems]


class NotFound(DomainError):
    """The thing asked for does not exist, or the caller may not know it does."""

    default_code = "not_found"


class Conflict(DomainError):
    """The request is valid but the current state refuses it (already done, changed meanwhile)."""

    default_code = "conflict"


class Invalid(DomainError):
    """An input is not acceptable: ``field`` names it (None: the inputs as a whole)."""

    default_code = "validation_error"

    def __init__(
        self,
        field: str | None,
        message: str,
        *,
        more: Iterable[Problem | tuple[str, str]] = (),
        code: str | None = None,
        exact: bool = False,
        summary: str | None = None,
    ) -> None:
        super().__init__(message, field=field, more=more, code=code, exact=exact, summary=summary)


class Forbidden(DomainError):
    """The caller is known but may not do this."""

    default_code = "forbidden"


class Unauthenticated(DomainError):
    """No, wrong or expired credentials. ``token``: they were an API token (the API then
    asks for a bearer token)."""

    default_code = "unauthorized"

    def __init__(self, message: str, *, token: bool = False) -> None:
        super().__init__(message)
        self.token = token


class Malformed(DomainError):
    """The input cannot be read safely at all (an archive escaping its folder, a bad encoding)."""

    default_code = "bad_request"


class TooLarge(DomainError):
    """The input is larger than the service takes."""

    default_code = "too_large"


class RateLimited(DomainError):
    """Too many attempts: try again after ``retry_after_s`` seconds."""

    default_code = "rate_limited"

    def __init__(self, message: str, *, retry_after_s: int) -> None:
        super().__init__(message)
        self.retry_after_s = retry_after_s
