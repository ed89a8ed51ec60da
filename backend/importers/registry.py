"""The format registry as the API serves it (GET /api/drive-formats): the import options
(declared once in :mod:`backseat.formats.options`) and, per format, its file patterns and
which options it refuses and why. The upload form is built from this answer."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field

from backseat.formats import FORMATS, OPTION_FIELDS


class ImportOptionPublic(BaseModel):
    name: str = Field(description="the form field (and, with dashes, the CLI option)")
    label: str
    help: str
    kind: str = Field(description="number | choice | sign | text | flag: the input a form shows")
    default: Any = Field(description="the neutral value: an option at it is never refused")
    choices: list[Any] | None = None
    minimum: float | None = None
    exclusive_minimum: float | None = None
    maximum: float | None = None
    max_length: int | None = None


class DriveFormatPublic(BaseModel):
    name: str
    label: str = Field(description="one line for a menu")
    description: str = Field(description="what to upload")
    accept: list[str] = Field(description="file patterns of an upload (extensions, MIME types)")
    multiple: bool = Field(description="an upload may be several files (sent with their relative paths)")
    folder_only: bool = Field(description="the drive is a folder: a single file must be an archive of it")
    refuses: dict[str, str] = Field(description="option -> why this format refuses it (a 422 if given)")
    notes: dict[str, str] = Field(description="honoured option -> when it applies")


class DriveFormatsPublic(BaseModel):
    options: list[ImportOptionPublic]
    items: list[DriveFormatPublic]


def served() -> DriveFormatsPublic:
    options = []
    for f in OPTION_FIELDS:
        s = f.setting
        options.append(
            ImportOptionPublic(
                name=f.name,
                label=s.label,
                help=s.help,
                kind=f.kind,
                default=f.default,
                choices=list(f.choices) if f.choices is not None else None,
                minimum=s.ge,
                exclusive_minimum=s.gt,
                maximum=s.le,
                max_length=s.max_length,
            )
        )
    items = [
        DriveFormatPublic(
            name=fmt.name,
            label=fmt.label,
            description=fmt.description,
            accept=list(fmt.accept),
            multiple=fmt.multiple,
            folder_only=fmt.folder_only,
            refuses=dict(fmt.refuses),
            notes=dict(fmt.notes),
        )
        for fmt in FORMATS.values()
    ]
    return DriveFormatsPublic(options=options, items=items)
