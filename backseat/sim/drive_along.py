"""A person driving along with a model: the model steers the built-in simulator, the person
watches with the stick in hand and takes the wheel when it goes wrong.

One :class:`DriveAlong` wraps a :class:`backseat.sim.live.LiveDrive`; call :meth:`DriveAlong.step`
once per simulator step with the model's steering and the person's input (the stick after the
input settings' dead zone, and the takeover button). Who steers this step:

- **person** when the stick is past ``threshold`` (|stick| > threshold) or the button is held:
  the person's stick is applied on that very step; and for ``hold_s`` after the stick is back
  within the threshold with the button released (the stick, whatever it is, still steers), so a
  hand that lets go for an instant does not throw the car back to the model;
- **model** otherwise.

What is saved (:meth:`DriveAlong.to_drive`), in the core drive format:

- θ is the **model's** steering on every frame, also where the person steered: the drive is the
  model's driving being critiqued, as in ReNeg (labels say how θ should have been);
- poses and speeds are what the car really did (under the applied steering);
- ``meta["drive_along"]`` keeps the applied steering per frame (``applied_theta``, fractions of
  θ_max like θ), the counts and the settings; ``meta["interventions"]`` is
  :func:`backseat.interventions.from_engaged` with engaged = the model steered, so a drive-along
  reads like a car drive with a pilot everywhere else (timeline strip, Rounds table counts).

Labels (:meth:`DriveAlong.labels`, degrees per frame, + = steer more to the right) and their
kinds (:meth:`DriveAlong.kinds`):

- ``takeover`` frames: c = (θ_person − θ_model) · θ_max, so θ + c is what the person steered;
- ``nudge`` frames (the model steered, the stick within the threshold but not at rest):
  c = stick · ``nudge_range_deg``, the correction a labeler's stick at that position gives on a
  replay; recorded, never applied;
- ``approved`` frames (the model steered, the stick at rest): c = 0 and an explicit approved
  mark, the implicit positive feedback of EIL / PVP.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any, Literal

import numpy as np

from backseat import interventions
from backseat.drive import Drive, LazyFrames
from backseat.feedback import DEFAULT_DEVICE_RANGE_DEG
from backseat.sim.live import LiveDrive

NUDGE_RANGE_DEG = DEFAULT_DEVICE_RANGE_DEG
"""Degrees a full-stick correction stands for: the labeling page's device range (the authors'
wheel). The frontend's copy is ``rangeDeg`` in frontend/src/lib/labeling/mapping.ts."""

Who = Literal["model", "person"]
Kind = Literal["takeover", "nudge", "approved"]


@dataclass(frozen=True)
class TakeoverSettings:
    """How a person's input takes the wheel from the model (a person's input settings)."""

    threshold: float = 0.3
    """|stick| (fraction of full deflection) past which the person takes over at once."""
    hold_s: float = 0.5
    """Seconds the person keeps control after the stick is back within the threshold and the
    button released; then the model steers again."""
    nudge_range_deg: float = NUDGE_RANGE_DEG
    """Degrees a full-stick nudge stands for (a stick within the threshold records
    stick · this as a correction, not applied)."""

    def __post_init__(self) -> None:
        for name in ("threshold", "hold_s", "nudge_range_deg"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"{name} must be a finite number, got {value!r}")
        if not 0.0 < self.threshold <= 1.0:
            raise ValueError(f"threshold must be in (0, 1] (a fraction of the stick), got {self.threshold}")
        if not 0.0 <= self.hold_s <= 10.0:
            raise ValueError(f"hold_s must be between 0 and 10 seconds, got {self.hold_s}")
        if not 0.0 < self.nudge_range_deg <= 90.0:
            raise ValueError(f"nudge_range_deg must be in (0, 90] degrees, got {self.nudge_range_deg}")

    def to_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}


@dataclass(frozen=True)
class StepRecord:
    """One simulator step of a drive-along (steering in fractions of θ_max, + right)."""

    k: int
    """The step: frame k of the saved drive."""
    model_theta: float
    """What the model asked for (the drive's θ)."""
    applied_theta: float
    """What the car was given: the person's stick when ``who`` is person, else the model's."""
    who: Who
    correction_deg: float
    """The label in degrees (see the module docstring)."""
    approved: bool
    """The model steered and the person let it be (stick at rest)."""

    @property
    def kind(self) -> Kind:
        if self.who == "person":
            return "takeover"
        return "approved" if self.approved else "nudge"


def _finite(x: float) -> float:
    x = float(x)
    return float(np.clip(x, -1.0, 1.0)) if math.isfinite(x) else 0.0


class DriveAlong:
    """A person driving along with a model on ``live`` (see the module docstring)."""

    def __init__(self, live: LiveDrive, settings: TakeoverSettings | None = None) -> None:
        if live.n_frames:
            raise ValueError("the live drive has already been driven: a drive-along starts at its first step")
        self.live = live
        self.settings = settings or TakeoverSettings()
        self.records: list[StepRecord] = []
        self._hold_steps = int(round(self.settings.hold_s * live.fps))
        self._person = False
        self._released_at: int | None = None

    @property
    def ended(self) -> bool:
        return self.live.ended

    @property
    def person_steering(self) -> bool:
        """Whether the person has the wheel now (as of the last step)."""
        return self._person

    def step(self, model_steer: float, stick: float, button: bool) -> StepRecord:
        """Drive one step. ``model_steer``: the model's steering; ``stick``: the person's stick
        (fraction of full deflection, + right, after the dead zone); ``button``: the takeover
        button is held. A non-finite value counts as 0 (a broken input never poisons the drive)."""
        k = self.live.n_frames
        s = self.settings
        model, stick = _finite(model_steer), _finite(stick)
        if abs(stick) > s.threshold or button:
            self._person, self._released_at = True, None
        elif self._person:
            if self._released_at is None:
                self._released_at = k
            if k - self._released_at >= self._hold_steps:
                self._person, self._released_at = False, None
        theta_max = self.live.env.vehicle.theta_max_deg
        if self._person:
            rec = StepRecord(k, model, stick, "person", (stick - model) * theta_max, False)
        else:
            rec = StepRecord(k, model, model, "model", stick * s.nudge_range_deg, stick == 0.0)
        self.live.step(rec.applied_theta)
        self.records.append(rec)
        return rec

    # ---- what was driven -------------------------------------------------------------------
    def labels(self) -> np.ndarray:
        """(N,) float32 corrections in degrees, one per frame."""
        return np.asarray([r.correction_deg for r in self.records], np.float32)

    def kinds(self) -> list[Kind]:
        """Per frame: ``takeover``, ``nudge`` or ``approved``."""
        return [r.kind for r in self.records]

    def takeovers(self) -> int:
        """Times the person took the wheel."""
        return sum(
            1
            for i, r in enumerate(self.records)
            if r.who == "person" and (i == 0 or self.records[i - 1].who == "model")
        )

    def summary(self) -> dict[str, Any]:
        """``meta["drive_along"]`` of the saved drive."""
        n = len(self.records)
        return {
            "applied_theta": [round(r.applied_theta, 5) for r in self.records],
            "approved_frames": sum(r.approved for r in self.records),
            "nudge_frames": sum(r.kind == "nudge" for r in self.records),
            "takeover_frames": sum(r.who == "person" for r in self.records),
            "takeovers": self.takeovers(),
            "engaged_s": n / self.live.fps,
            "settings": self.settings.to_dict(),
        }

    def to_drive(self, frames: np.ndarray | LazyFrames | None, meta: dict[str, Any] | None = None) -> Drive:
        """The drive-along so far as a core drive (θ the model's steering; see the module
        docstring), with ``frames`` (one per step) and ``meta`` added to its meta."""
        drive = self.live.to_drive(frames, meta={"driver": "drive-along", **(meta or {})})
        engaged = np.asarray([r.who == "model" for r in self.records], bool)
        drive.meta[interventions.DRIVE_ALONG_KEY] = self.summary()
        entry = interventions.from_engaged(engaged)
        if entry is not None:
            drive.meta[interventions.KEY] = entry
        else:
            drive.meta.pop(interventions.KEY, None)
        return replace(drive, theta=np.asarray([r.model_theta for r in self.records], np.float32))
