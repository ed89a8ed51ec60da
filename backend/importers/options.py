"""The one validator of import options, for the REST form and the CLI: a pydantic model
built from the core's declaration (:data:`backseat.formats.OPTION_FIELDS`, the format
registry), so neither restates a list of formats or options. REST errors name form
fields (``body.fps``), the CLI's its options (``--fps``)."""

from __future__ import annotations

import typing
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Literal

from pydantic import BaseModel, Field, ValidationError, create_model, field_validator
from pydantic_core import PydanticCustomError

from backend.schemas.fields import field_kwargs
from backseat.formats import DEFAULT_FORMAT, FORMAT_NAMES, OPTION_FIELDS, ImportOptions

_HINTS = typing.get_type_hints(ImportOptions)


def _choices_validator(name: str, choices: tuple[Any, ...]) -> Any:
    def check(cls: Any, v: Any) -> Any:
        if v is not None and v not in choices:
            raise PydanticCustomError("choice", f"must be {' or '.join(str(c) for c in choices)}")
        return v

    return field_validator(name)(check)


def _build() -> type[BaseModel]:
    fields: dict[str, Any] = {
        "format": (
            Literal[FORMAT_NAMES],
            Field(DEFAULT_FORMAT, description="the drive's format (GET /api/drive-formats lists them)"),
        ),
        "name": (str, Field("", max_length=200, description="the drive's name (empty: from the source)")),
    }
    validators: dict[str, Any] = {}
    for f in OPTION_FIELDS:
        if f.kind == "sign":  # an int of a few values: checked here with a plain message
            validators[f"check_{f.name}"] = _choices_validator(f.name, f.choices or ())
        fields[f.name] = (_HINTS[f.name], Field(**field_kwargs(f)))
    return create_model("DriveImportForm", __validators__=validators, **fields)


if TYPE_CHECKING:
    DriveImportForm = BaseModel
else:
    DriveImportForm = _build()
    DriveImportForm.__doc__ = (
        "A drive upload's options. Each format honours some and refuses the others (GET "
        "/api/drive-formats says which and why); a refused option is a 422 naming it."
    )


def to_core(form: BaseModel, *, default_theta_max_deg: float) -> ImportOptions:
    return ImportOptions(**form.model_dump(), default_theta_max_deg=default_theta_max_deg)


class InvalidOptions(ValueError):
    """Options that fail validation; ``details`` is [(option as the caller names it, message)]."""

    def __init__(self, details: list[tuple[str, str]]) -> None:
        self.details = details
        super().__init__("; ".join(f"{k}: {m}" for k, m in details))


def validate(values: dict[str, Any], *, name: Callable[[str], str]) -> BaseModel:
    """``values`` through the same model the REST form uses; errors name each option
    with ``name(field)`` (the CLI passes ``--steering-units``)."""
    try:
        return DriveImportForm.model_validate(values)
    except ValidationError as e:
        raise InvalidOptions(
            [(name(".".join(str(p) for p in err["loc"])), err["msg"]) for err in e.errors()]
        ) from None
