"""Import options: declared once here (type, default, bounds, help; with
:func:`backseat.fields.setting`), read by the server's validator and the CLI. Each format
honours some and refuses the rest (its ``refuses``); an option is never dropped silently.
An option is *given* when its value is not the neutral default, so ``steering_sign=1`` or
``fps=0`` is always accepted."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from backseat.feedback import DEFAULT_THETA_MAX_DEG
from backseat.fields import SettingField, setting, settings

Units = Literal["normalized", "degrees", "radians"]
UNITS: tuple[str, ...] = ("normalized", "degrees", "radians")
DEFAULT_FORMAT = "backseat"


@dataclass
class ImportOptions:
    format: str = DEFAULT_FORMAT
    name: str = ""
    """The drive's name (empty: from the source)."""
    theta_max_deg: float | None = setting(
        None,
        label="θ max (degrees)",
        help="the vehicle's maximum steering angle: theta 1 means this many degrees "
        "(empty: the server's default)",
        kind="number",
        gt=0,
        le=90,
    )
    steering_units: Units | None = setting(
        None,
        label="Steering units",
        help="normalized | degrees | radians (empty: the format's own, normalized for every format)",
        kind="choice",
        choices=UNITS,
    )
    steering_sign: int = setting(
        1,
        label="Positive steering means left in this source (flip the sign)",
        help="1, or -1 when the source's positive steering means left",
        kind="sign",
        choices=(1, -1),
    )
    fps: float = setting(
        0.0,
        label="Frame rate (fps)",
        help="frame rate for a source without timestamps (0: the format's default)",
        kind="number",
        ge=0,
    )
    annotator: str = setting(
        "",
        label="Annotator of the correction column",
        help="name of the annotator the labels the source carries belong to",
        kind="text",
        max_length=64,
    )
    telemetry_only: bool = setting(
        False,
        label="Telemetry only (the upload has no images)",
        help="import the telemetry without the images its rows name; otherwise every named image "
        "must be in the upload",
        kind="flag",
    )
    resize_frames: bool = setting(
        False,
        label="Resize frames to the project's camera",
        help="resize every frame to the project's camera size (otherwise a frame of another size "
        "is refused; see backseat.cameras)",
        kind="flag",
    )
    model_id: int | None = setting(
        None,
        label="Driven by model (id)",
        help="the trained model that drove this drive on the car (empty: a person drove); with "
        "round, the drive joins that round's drives and labeling queue like a simulator rollout",
        kind="number",
        ge=1,
        le=2**63 - 1,
    )
    round: int | None = setting(
        None,
        label="Round",
        help="the round this drive belongs to (an existing round of the project; empty: the "
        "round that trained model_id, or round 0 when no model is named)",
        kind="number",
        ge=1,
        le=2**31 - 1,
    )
    default_theta_max_deg: float = DEFAULT_THETA_MAX_DEG
    """theta_max_deg when it is not given (the server's setting); not an option."""

    @property
    def theta_max(self) -> float:
        return self.default_theta_max_deg if self.theta_max_deg is None else self.theta_max_deg


OPTION_FIELDS: tuple[SettingField, ...] = settings(ImportOptions)
OPTION_NAMES: tuple[str, ...] = tuple(f.name for f in OPTION_FIELDS)


def options_given(opts: ImportOptions) -> list[str]:
    """The options whose value asks for something (not the neutral default)."""
    return [f.name for f in OPTION_FIELDS if getattr(opts, f.name) != f.default]
