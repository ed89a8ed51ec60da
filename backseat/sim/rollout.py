"""A policy's rollout with interventions: the policy drives, and each time the car leaves the
road a safety driver puts it back (``LaneFollowEnv.intervene``) and the drive goes on, as
``backseat.evaluate.evaluate(interventions=True)`` tests and on-policy rounds record."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from backseat.drive import Drive
from backseat.sim.env import LaneFollowEnv

Row = tuple[float, float, float, tuple[float, float, float]]
"""One logged frame: θ driven, time (s), speed (m/s), pose (x, y, yaw) before the step."""


@dataclass
class Rollout:
    drives: list[Drive]
    """The rollout cut at its interventions (pieces shorter than 2 frames left out)."""
    interventions: int
    """How often the car left the road."""


def _drive(rows: list[Row], env: LaneFollowEnv) -> Drive:
    theta, t, speed, pose = zip(*rows, strict=True)
    return Drive(
        theta=np.asarray(theta),
        t=np.asarray(t),
        speed=np.asarray(speed),
        pose=np.asarray(pose),
        theta_max_deg=env.vehicle.theta_max_deg,
        meta={**env.config(), "driver": "policy"},
    )


def rollout(policy: Any, env: LaneFollowEnv, seconds: float, seed: int, name: str = "rollout") -> Rollout:
    """Drive ``policy`` (observation -> steering in [-1, 1]) for ``seconds`` from
    ``env.reset(seed=seed)``, putting the car back on the road after each failure. A drive's θ
    is the steering the car drove with (the command after the steering-rate limit, as
    ``backseat.sim.record`` logs it); drive ``k`` is named ``{name}-{k}``."""
    obs, info = env.reset(seed=seed)
    drives: list[Drive] = []
    rows: list[Row] = []
    failures = 0
    for _ in range(int(round(seconds * env.fps))):
        car = env.car
        pose, speed, t = (car.x, car.y, car.yaw), car.speed, env.time_s
        action = float(np.clip(policy(obs), -1.0, 1.0))
        obs, _, terminated, _, info = env.step(np.array([action], np.float32))
        rows.append((info["theta"], t, speed, pose))
        if terminated:
            failures += 1
            if len(rows) >= 2:
                drives.append(_drive(rows, env))
            rows = []
            obs = env.intervene()
    if len(rows) >= 2:
        drives.append(_drive(rows, env))
    for k, d in enumerate(drives):
        d.meta["name"] = f"{name}-{k}"
    return Rollout(drives, failures)
