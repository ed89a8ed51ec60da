"""The pydantic adapter of the core's settings (:mod:`backseat.fields`): the API's models are
made from the core's declarations (type, default, help, bounds, choices), never restated.

Integers are bounded to int64 in the OpenAPI, as in the database; declared choices become a
``Literal``; a union's bounds apply to its number member (``'max' | degrees > 0``)."""

from __future__ import annotations

import types
import typing
from collections.abc import Iterable
from typing import Annotated, Any, Literal

from annotated_types import Ge, Le
from pydantic import Field

from backend.schemas.base import INT64_MAX, INT64_MIN
from backseat.fields import SettingField, settings


def field_kwargs(f: SettingField, *, bounds: bool = True) -> dict[str, Any]:
    """``pydantic.Field`` arguments for a setting: its default, help, bounds and length."""
    s = f.setting
    kw: dict[str, Any] = {"description": s.help}
    if bounds:
        kw.update(s.bounds())
    if s.max_length is not None:
        kw["max_length"] = s.max_length
    if s.pattern is not None:
        kw["pattern"] = s.pattern
    kw["default"] = f.default  # a list too: pydantic copies a mutable default per model, and
    return kw  # the OpenAPI shows it


def annotation(f: SettingField, *, stored: bool = False) -> tuple[Any, bool]:
    """The pydantic type of a setting, and whether its bounds are inside it (ints bounded to
    int64, a union's number member) rather than for the ``Field``. ``stored``: the plain type,
    without choices or bounds, for reading rows written under older declarations."""
    s = f.setting
    base = f.base_type
    inside = False
    if stored:
        base = _plain(base)
        inside = True  # no bounds at all
    elif s.choices is not None and typing.get_origin(base) is not Literal and f.kind == "choice":
        base = Literal[tuple(s.choices)]
    elif base is int:
        lo = s.ge if s.ge is not None else (int(s.gt) + 1 if s.gt is not None else INT64_MIN)
        base = Annotated[int, Ge(int(lo)), Le(int(s.le) if s.le is not None else INT64_MAX)]
        inside = True
    elif typing.get_origin(base) in (types.UnionType, typing.Union):
        members = [
            Annotated[float, Field(strict=True, **s.bounds())] if m is float else m
            for m in typing.get_args(base)
        ]
        base = typing.Union[tuple(members)]  # noqa: UP007 (built at run time)
        inside = True
    return (base | None if f.optional else base), inside


def _plain(t: Any) -> Any:
    """``Literal['a', 'b']`` as ``str``, in unions too."""
    if typing.get_origin(t) is Literal:
        return type(typing.get_args(t)[0])
    if typing.get_origin(t) in (types.UnionType, typing.Union):
        return typing.Union[tuple(dict.fromkeys(_plain(m) for m in typing.get_args(t)))]  # noqa: UP007
    return t


def model_fields(cls: type, names: Iterable[str] | None = None, *, stored: bool = False) -> dict[str, Any]:
    """``create_model`` fields for the settings of ``cls`` (all, or ``names``). ``stored``: for
    a response model of stored rows, typed but without choices and bounds, so a row written
    before a bound or a choice changed still reads."""
    keep = None if names is None else set(names)
    out: dict[str, Any] = {}
    for f in settings(cls):
        if keep is not None and f.name not in keep:
            continue
        typ, inside = annotation(f, stored=stored)
        out[f.name] = (typ, Field(**field_kwargs(f, bounds=not inside)))
    return out
