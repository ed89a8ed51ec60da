"""One way to declare a setting: its type (the dataclass annotation), default, bounds, help
and grouping, as dataclass field metadata. The training config, the import options, the
evaluation spec and the feedback parameters are declared with :func:`setting`; the edges read
them through the adapters here (JSON for the web's forms, typer options for the CLI) and in
``backend/schemas/fields.py`` (pydantic models for the API), so no edge restates a default or
a bound. ``tests/core/test_field_parity.py`` fails when the CLI, the API and the core disagree.

    @dataclass
    class Example:
        rate: float = setting(0.1, help="step size", gt=0, le=1, group="optimizer")
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import types
import typing
from collections.abc import Callable, Iterable
from dataclasses import MISSING, dataclass
from typing import Any, Literal


@dataclass(frozen=True)
class Setting:
    """A setting's declaration besides its type and default."""

    help: str
    label: str = ""
    group: str = ""
    """Where a form or ``--help`` shows it (e.g. 'optimizer', a loss's name)."""
    kind: str = ""
    """A form's input when the type alone does not say (e.g. 'sign', 'flag'); empty: from the
    type (number, integer, boolean, text, list, choice)."""
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    choices: tuple[Any, ...] | None = None
    max_length: int | None = None
    pattern: str | None = None
    """A regular expression a text value must match (checked by the API)."""

    def bounds(self) -> dict[str, Any]:
        return {k: v for k, v in (("ge", self.ge), ("gt", self.gt), ("le", self.le)) if v is not None}


def setting(
    default: Any = MISSING,
    *,
    help: str,
    default_factory: Callable[[], Any] | Any = MISSING,
    **declared: Any,
) -> Any:
    """A dataclass field that is a setting (see :class:`Setting` for ``declared``)."""
    meta = {"setting": Setting(help=help, **declared)}
    if default_factory is not MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


@dataclass(frozen=True)
class SettingField:
    """A declared setting as the adapters read it."""

    name: str
    type: Any
    """The resolved annotation (``float | None``, ``Literal[...]``, ``list[float]``)."""
    setting: Setting
    default: Any
    """The default value (a fresh one from the factory)."""
    has_factory: bool

    @property
    def optional(self) -> bool:
        """``None`` is a valid value (the help says what it means)."""
        return types.NoneType in typing.get_args(self.type)

    @property
    def base_type(self) -> Any:
        """The type without ``None``."""
        args = [a for a in typing.get_args(self.type) if a is not types.NoneType]
        if typing.get_origin(self.type) in (types.UnionType, typing.Union) and len(args) == 1:
            return args[0]
        return self.type

    @property
    def choices(self) -> tuple[Any, ...] | None:
        if self.setting.choices is not None:
            return self.setting.choices
        if typing.get_origin(self.base_type) is Literal:
            return typing.get_args(self.base_type)
        return None

    @property
    def kind(self) -> str:
        if self.setting.kind:
            return self.setting.kind
        t = self.base_type
        if typing.get_origin(t) is Literal or self.setting.choices is not None:
            return "choice"
        if typing.get_origin(t) is list:
            return "list"
        return {bool: "boolean", int: "integer", float: "number"}.get(t, "text")

    @property
    def cli_name(self) -> str:
        return "--" + self.name.replace("_", "-")


_SETTINGS: dict[type, tuple[SettingField, ...]] = {}


def settings(cls: type) -> tuple[SettingField, ...]:
    """The settings a dataclass declares, in declaration order (fields without
    :func:`setting` metadata belong to the process, not to the user, and are left out)."""
    if cls not in _SETTINGS:
        _SETTINGS[cls] = _read(cls)
    return _SETTINGS[cls]


def _read(cls: type) -> tuple[SettingField, ...]:
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        s = f.metadata.get("setting")
        if s is None:
            continue
        factory = f.default_factory is not MISSING
        default = f.default_factory() if factory else f.default  # type: ignore[operator]
        out.append(SettingField(f.name, hints[f.name], s, default, factory))
    return tuple(out)


def setting_names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in settings(cls))


class SettingError(ValueError):
    """A setting's value is refused; ``field`` names it (the CLI says ``--field``, the API
    ``body.field``)."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


def bounds_text(s: Setting) -> str:
    """The bounds as ``--help`` shows them, e.g. ``> 0, <= 1``."""
    parts = [f"{op} {_num(v)}" for op, v in ((">=", s.ge), (">", s.gt), ("<=", s.le)) if v is not None]
    return ", ".join(parts)


def _num(v: float) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def check(obj: Any) -> None:
    """Refuse a value outside its declared bounds or choices (``SettingError``)."""
    for f in settings(type(obj)):
        v = getattr(obj, f.name)
        if v is None:
            if not f.optional:
                raise SettingError(f.name, "must be given")
            continue
        s = f.setting
        if f.choices is not None and v not in f.choices:
            raise SettingError(f.name, f"{v!r} is not one of {list(f.choices)}")
        if s.max_length is not None and isinstance(v, str) and len(v) > s.max_length:
            raise SettingError(f.name, f"at most {s.max_length} characters")
        if isinstance(v, bool) or not isinstance(v, int | float):
            continue
        if isinstance(v, float) and not math.isfinite(v):
            raise SettingError(f.name, f"{v}: expected a finite number")
        if (
            (s.ge is not None and v < s.ge)
            or (s.gt is not None and v <= s.gt)
            or (s.le is not None and v > s.le)
        ):
            raise SettingError(f.name, f"{v:g} is out of range: expected {bounds_text(s)}")


def to_json(value: Any) -> Any:
    """A default as JSON (tuples as lists)."""
    if isinstance(value, tuple | list):
        return [to_json(v) for v in value]
    return value


def describe(cls: type, names: Iterable[str] | None = None) -> list[dict[str, Any]]:
    """The settings as JSON for a form: name, label, help, group, kind, default, optional,
    and the bounds and choices that are declared (JSON Schema's names)."""
    keep = None if names is None else set(names)
    out = []
    for f in settings(cls):
        if keep is not None and f.name not in keep:
            continue
        s = f.setting
        doc: dict[str, Any] = {
            "name": f.name,
            "label": s.label,
            "description": s.help,
            "group": s.group,
            "kind": f.kind,
            "default": to_json(f.default),
            "optional": f.optional,
            "minimum": s.ge,
            "exclusive_minimum": s.gt,
            "maximum": s.le,
            "choices": to_json(f.choices) if f.choices is not None else None,
            "max_length": s.max_length,
        }
        out.append(doc)
    return out


# -- the CLI -------------------------------------------------------------------------------
def cli_help(f: SettingField) -> str:
    """An option's help: the setting's, its bounds and its choices."""
    text = f.setting.help
    if f.choices is not None:
        text += f" (one of: {', '.join(str(c) for c in f.choices)})"
    if f.setting.bounds():
        text += f" [{bounds_text(f.setting)}]"
    return text


def cli_parameters(cls: type, names: Iterable[str] | None = None) -> list[inspect.Parameter]:
    """Typer options (keyword parameters for a command's ``__signature__``), one per setting:
    ``--snake-name``, the setting's default, its help with bounds and choices. The values are
    checked by the core (:func:`check`), which the command maps to the option's name."""
    import typer

    keep = None if names is None else set(names)
    out = []
    for f in settings(cls):
        if keep is not None and f.name not in keep:
            continue
        annotation = _cli_type(f)
        decls = [f.cli_name] if f.kind != "boolean" else [f"{f.cli_name}/--no-{f.cli_name[2:]}"]
        option = typer.Option(f.default, *decls, help=cli_help(f), rich_help_panel=f.setting.group or None)
        out.append(
            inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=option, annotation=annotation)
        )
    return out


def _cli_type(f: SettingField) -> Any:
    t = f.base_type
    if typing.get_origin(t) is Literal:
        values = typing.get_args(t)
        t = type(values[0])
    elif typing.get_origin(t) is list:
        t = list[typing.get_args(t)[0]]  # type: ignore[misc]
    elif typing.get_origin(t) in (types.UnionType, typing.Union):  # e.g. Literal | float: text
        t = str
    return typing.Optional[t] if f.optional else t  # noqa: UP045 (typer reads Optional)
