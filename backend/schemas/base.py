"""Bases and types shared by the schemas: ``Public`` for response bodies read from ORM rows,
``Input`` for request bodies, and integer types bounded as the database stores them."""

from __future__ import annotations

import numbers
import types
import typing
from enum import Enum
from typing import Annotated, Any, Literal

from annotated_types import Ge, Le
from pydantic import BaseModel, ConfigDict, ValidationInfo, field_validator

INT64_MAX = 2**63 - 1
"""The largest integer a database column holds (BIGINT): the bound of every id and count."""
INT64_MIN = -(2**63)

Id = Annotated[int, Ge(1), Le(INT64_MAX)]
"""A row id, in a path, a query or a body: 1 to 2^63 - 1, as the OpenAPI states."""
INT32_MAX = 2**31 - 1
"""The largest integer an INTEGER column holds (frame indexes, sequence and round numbers)."""
Index = Annotated[int, Ge(0), Le(INT32_MAX)]
"""A position or number from 0 kept in an INTEGER column (a frame, a seq, a chunk, a trial, a
round, a version, an evaluation's seed)."""
Int64 = Annotated[int, Ge(INT64_MIN), Le(INT64_MAX)]
"""Any integer a BIGINT holds."""


class Public(BaseModel):
    model_config = ConfigDict(from_attributes=True)


class Input(BaseModel):
    """The base of request bodies: values have the JSON type the OpenAPI gives them.

    Pydantic would otherwise take ``false`` for an integer (0), ``0`` or ``"yes"`` for a
    boolean and ``"12"`` for a number: a client that sends those has a bug the server should
    name (422 on the field), not guess around. An integral float (``3.0``) is still an integer,
    as JSON Schema says."""

    @field_validator("*", mode="before")
    @classmethod
    def _json_types(cls, value: Any, info: ValidationInfo) -> Any:
        field = cls.model_fields.get(info.field_name or "")
        if field is not None:
            problem = json_type_problem(field.annotation, value)
            if problem:
                raise ValueError(problem)
        return value


def _describe(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return "a string"
    return type(value).__name__


def json_type_problem(annotation: Any, value: Any) -> str | None:
    """Why ``value`` (parsed JSON) does not have the JSON type of ``annotation``, or None.
    Types this does not know (enums, strings, models, datetimes) are left to pydantic."""
    origin = typing.get_origin(annotation)
    if origin is Annotated:
        return json_type_problem(typing.get_args(annotation)[0], value)
    if origin in (typing.Union, types.UnionType):
        problems = [json_type_problem(a, value) for a in typing.get_args(annotation)]
        return None if any(p is None for p in problems) else problems[0]
    if annotation is type(None):
        return None if value is None else "must be null"
    if value is None:
        return None  # pydantic names a missing or null value itself
    if annotation is bool:
        return None if isinstance(value, bool) else f"must be true or false, not {_describe(value)}"
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            return f"must be an integer, not {_describe(value)}"
        return None
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            return f"must be a number, not {_describe(value)}"
        return None
    if origin is Literal:
        choices = typing.get_args(annotation)
        if isinstance(value, bool) and not any(isinstance(c, bool) for c in choices):
            return f"must be one of {', '.join(map(repr, choices))}, not {_describe(value)}"
        return None
    if origin in (list, tuple, set, frozenset) and isinstance(value, list):
        items = [a for a in typing.get_args(annotation) if a is not Ellipsis]
        if len(items) == 1:
            for k, item in enumerate(value):
                problem = json_type_problem(items[0], item)
                if problem:
                    return f"item {k} {problem}"
        return None
    if origin is dict and isinstance(value, dict):
        args = typing.get_args(annotation)
        if len(args) == 2:
            for key, item in value.items():
                problem = json_type_problem(args[1], item)
                if problem:
                    return f"{key!r} {problem}"
        return None
    if isinstance(annotation, type) and issubclass(annotation, Enum):
        return None
    return None
