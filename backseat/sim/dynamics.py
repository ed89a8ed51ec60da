"""Kinematic bicycle model and the car's footprint.

Conventions used throughout ``backseat.sim``: world x/y in metres with y up (math
convention), yaw in radians counter-clockwise from +x, and steering θ normalized to
[-1, 1] by ``theta_max_deg`` with **positive θ = steer right** (the drive format's
convention), i.e. a positive θ turns the car clockwise.

The reference point of the car is the centre of the rear axle, which is where the
kinematic bicycle model is exact (no side slip at the rear wheels).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from backseat.feedback import DEFAULT_THETA_MAX_DEG

WHEELBASE_M = 2.6
"""Distance between the axles (a mid-size car)."""
TRACK_WIDTH_M = 1.6
"""Distance between the left and right wheels' contact patches."""
THETA_MAX_DEG = DEFAULT_THETA_MAX_DEG
"""Steering angle at θ = ±1 (the paper's Unity setting)."""
STEER_RATE_DEG_S = 120.0
"""Fastest change of the road-wheel angle; full lock in ~0.4 s."""


@dataclass(frozen=True)
class VehicleParams:
    """Geometry and actuator limits of the simulated car."""

    wheelbase_m: float = WHEELBASE_M
    """Distance between the axles."""
    track_width_m: float = TRACK_WIDTH_M
    """Distance between the left and right wheels."""
    theta_max_deg: float = THETA_MAX_DEG
    """Road-wheel angle at θ = ±1."""
    steer_rate_deg_s: float = STEER_RATE_DEG_S
    """Steering rate limit of the road-wheel angle (degrees per second); <= 0 disables it."""

    @property
    def min_turn_radius_m(self) -> float:
        """Radius of the tightest circle the rear axle can drive (at full lock)."""
        return self.wheelbase_m / math.tan(math.radians(self.theta_max_deg))

    def curvature(self, theta: float) -> float:
        """Signed path curvature (1/m, positive = left turn) for a normalized steering θ."""
        return -math.tan(math.radians(theta * self.theta_max_deg)) / self.wheelbase_m

    def theta_for_curvature(self, kappa: float) -> float:
        """Normalized steering that drives a path of curvature ``kappa`` (unclipped)."""
        return -math.degrees(math.atan(kappa * self.wheelbase_m)) / self.theta_max_deg


@dataclass
class CarState:
    """Mutable state of the car; ``theta`` is the actual (rate-limited) steering."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    speed: float = 10.0
    theta: float = 0.0

    def copy(self) -> CarState:
        return CarState(self.x, self.y, self.yaw, self.speed, self.theta)


def limit_steering(theta_now: float, theta_cmd: float, params: VehicleParams, dt: float) -> float:
    """Move the steering toward ``theta_cmd`` no faster than the rate limit; clip to [-1, 1]."""
    theta_cmd = min(1.0, max(-1.0, theta_cmd))
    if params.steer_rate_deg_s <= 0:
        return theta_cmd
    max_step = params.steer_rate_deg_s * dt / params.theta_max_deg
    return theta_now + min(max_step, max(-max_step, theta_cmd - theta_now))


def step_bicycle(state: CarState, params: VehicleParams, dt: float, lateral_velocity: float = 0.0) -> None:
    """Advance ``state`` by ``dt`` seconds along the exact arc of its current curvature.

    ``lateral_velocity`` (m/s, positive = to the car's left) is an external disturbance such
    as a side gust; it moves the car sideways without turning it.
    """
    v = state.speed
    kappa = params.curvature(state.theta)
    yaw0 = state.yaw
    if abs(kappa) < 1e-9:
        state.x += v * dt * math.cos(yaw0)
        state.y += v * dt * math.sin(yaw0)
    else:
        yaw1 = yaw0 + kappa * v * dt
        state.x += (math.sin(yaw1) - math.sin(yaw0)) / kappa
        state.y -= (math.cos(yaw1) - math.cos(yaw0)) / kappa
        state.yaw = yaw1
    if lateral_velocity:
        state.x -= lateral_velocity * dt * math.sin(yaw0)
        state.y += lateral_velocity * dt * math.cos(yaw0)
    # keep yaw bounded so float precision does not drift over long episodes
    state.yaw = (state.yaw + math.pi) % (2 * math.pi) - math.pi


def wheel_positions(state: CarState, params: VehicleParams) -> np.ndarray:
    """(4, 2) world positions of the wheels: rear-left, rear-right, front-left, front-right."""
    c, s = math.cos(state.yaw), math.sin(state.yaw)
    half, wb, x, y = params.track_width_m / 2, params.wheelbase_m, state.x, state.y
    # plain floats: this runs on every step, and 4x2 numpy arithmetic costs more in overhead
    return np.array(
        [
            [x + fwd * c - left * s, y + fwd * s + left * c]
            for fwd, left in ((0.0, half), (0.0, -half), (wb, half), (wb, -half))
        ]
    )
