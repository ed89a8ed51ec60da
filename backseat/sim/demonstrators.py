"""Scripted drivers that reproduce the paper's demonstrations.

All of them are pure pursuit (Coulter 1992) toward a reference path that is the road's
centreline shifted by a scripted lateral offset over time:

- ``optimal``: offset 0 (the middle of the road, as the paper's lane changes return to).
- ``swerve``: a sine wave on one side of the road (``side="left"`` or ``"right"``), between
  ``inner_m`` and ``outer_m`` from the centre, never leaving the road.
- ``lane_change``: drift to one side, straighten and hold there, return to the middle,
  drive in the middle, repeat.

A driver is bound to an environment (it reads the car's true pose, not the camera) and is
then called like a policy: ``driver(obs) -> θ``. :func:`optimal_theta` is the optimal
controller's steering at any pose, which the synthetic backseat driver compares against.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from backseat.sim.dynamics import VehicleParams
from backseat.sim.track import Track

LOOKAHEAD_S = 0.6
"""Pure-pursuit look-ahead in seconds of travel."""
MIN_LOOKAHEAD_M = 4.0


def pure_pursuit(
    track: Track,
    x: float,
    y: float,
    yaw: float,
    speed: float,
    vehicle: VehicleParams,
    *,
    lateral: float | Callable[[float], float] = 0.0,
    lookahead_s: float = LOOKAHEAD_S,
    min_lookahead_m: float = MIN_LOOKAHEAD_M,
    hint: int | None = None,
) -> float:
    """Normalized steering (+ right, clipped to [-1, 1]) that arcs the rear axle through the
    reference point ``lookahead`` metres ahead along the track at ``lateral`` metres right of
    the centre (a number, or a function of the look-ahead distance in metres)."""
    s = float(track.project(np.array([[x, y]]), hint).s[0])
    ld = max(min_lookahead_m, lookahead_s * speed)
    lat = lateral(ld) if callable(lateral) else lateral
    tx, ty, _ = track.point_at(s + ld, lat)
    dx, dy = tx - x, ty - y
    alpha = math.atan2(dy, dx) - yaw
    alpha = (alpha + math.pi) % (2 * math.pi) - math.pi
    kappa = 2.0 * math.sin(alpha) / max(math.hypot(dx, dy), 1e-6)
    return float(np.clip(vehicle.theta_for_curvature(kappa), -1.0, 1.0))


def optimal_theta(
    track: Track,
    x: float,
    y: float,
    yaw: float,
    speed: float,
    vehicle: VehicleParams | None = None,
    hint: int | None = None,
) -> float:
    """The optimal controller's steering at a pose: pure pursuit to the middle of the road."""
    return pure_pursuit(track, x, y, yaw, speed, vehicle or VehicleParams(), hint=hint)


def _smoothstep(u: float) -> float:
    u = min(1.0, max(0.0, u))
    return u * u * (3 - 2 * u)


def _side_sign(side: str) -> float:
    if side not in ("left", "right"):
        raise ValueError(f"side {side!r} must be 'left' or 'right'")
    return -1.0 if side == "left" else 1.0  # lateral offsets are positive to the right


@dataclass
class Driver:
    """Base scripted driver: pure pursuit to the centreline shifted by :meth:`offset`."""

    lookahead_s: float = LOOKAHEAD_S
    """Pure-pursuit look-ahead (seconds of travel)."""

    name = "optimal"

    def offset(self, t: float) -> float:
        """Target lateral offset (m, + right) at time ``t`` seconds after reset."""
        return 0.0

    def bind(self, env: Any) -> Driver:
        """Drive ``env`` (a LaneFollowEnv or a wrapper of one) from now on."""
        self.env = env.unwrapped
        return self

    def __call__(self, obs: np.ndarray | None = None) -> float:
        e = self.env
        car = e.car
        t = e.time_s
        v = max(car.speed, 0.5)
        return pure_pursuit(
            e.track,
            car.x,
            car.y,
            car.yaw,
            car.speed,
            e.vehicle,
            lateral=lambda ahead: self.offset(t + ahead / v),
            lookahead_s=self.lookahead_s,
            hint=e.hint,
        )

    def describe(self) -> dict[str, Any]:
        """Name and parameters, for a drive's meta."""
        return {"driver": self.name, **asdict(self)}


@dataclass
class OptimalDriver(Driver):
    """Pure pursuit to the middle of the road."""

    name = "optimal"


@dataclass
class SwerveDriver(Driver):
    """A sine wave on one side of the road: offset from ``inner_m`` to ``outer_m`` and back
    every ``period_s`` seconds, starting by drifting from the middle."""

    side: str = "left"
    inner_m: float = 0.3
    """Closest approach to the middle of the road."""
    outer_m: float = 2.2
    """Farthest excursion from the middle (the default keeps the outer wheels 0.7 m inside the
    road edge)."""
    period_s: float = 5.0

    name = "swerve"

    def __post_init__(self) -> None:
        self._sign = _side_sign(self.side)

    def offset(self, t: float) -> float:
        ramp = _smoothstep(t / (0.5 * self.period_s))  # ease out of the middle at the start
        wave = 0.5 * (1 - math.cos(2 * math.pi * t / self.period_s))
        return self._sign * ramp * (self.inner_m + (self.outer_m - self.inner_m) * wave)


@dataclass
class LaneChangeDriver(Driver):
    """Drift to one side, straighten and hold, return to the middle, stay there; repeat."""

    side: str = "left"
    offset_m: float = 2.0
    """How far from the middle the car holds (the middle of the left or right lane is 1.75 m)."""
    drift_s: float = 3.0
    hold_s: float = 4.0
    return_s: float = 3.0
    centre_s: float = 4.0
    """Time driven in the middle between lane changes."""

    name = "lane_change"

    def __post_init__(self) -> None:
        self._sign = _side_sign(self.side)

    def offset(self, t: float) -> float:
        cycle = self.drift_s + self.hold_s + self.return_s + self.centre_s
        u = t % cycle
        if u < self.drift_s:
            frac = _smoothstep(u / self.drift_s)
        elif u < self.drift_s + self.hold_s:
            frac = 1.0
        elif u < self.drift_s + self.hold_s + self.return_s:
            frac = 1.0 - _smoothstep((u - self.drift_s - self.hold_s) / self.return_s)
        else:
            frac = 0.0
        return self._sign * self.offset_m * frac


DRIVERS: dict[str, type[Driver]] = {
    "optimal": OptimalDriver,
    "swerve": SwerveDriver,
    "lane_change": LaneChangeDriver,
}


def make_driver(name: str, side: str | None = None, **params: Any) -> Driver:
    """A scripted driver by name (``optimal``, ``swerve``, ``lane_change``; ``lane-change`` too)."""
    key = name.replace("-", "_")
    if key not in DRIVERS:
        raise ValueError(f"driver {name!r} is not one of {sorted(DRIVERS)}")
    if key != "optimal":
        params["side"] = side or "left"
    elif side is not None:
        raise ValueError("the optimal driver has no side")
    return DRIVERS[key](**params)
