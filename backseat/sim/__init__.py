"""Simulators: the built-in headless lane-following environment ``backseat/LaneFollow-v0``
(kinematic bicycle, procedural tracks, homography front camera), the paper's scripted
demonstrators, a synthetic backseat driver, and an adapter for gymnasium's CarRacing-v3.

Importing this package registers the environments with gymnasium."""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from backseat.sim.dynamics import CarState, VehicleParams
from backseat.sim.env import Disturbances, LaneFollowEnv
from backseat.sim.track import PRESETS, Difficulty, Track, generate_track

ENV_ID = "backseat/LaneFollow-v0"
CARRACING_ID = "backseat/CarRacingFourWheel-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="backseat.sim.env:LaneFollowEnv", max_episode_steps=None)
if CARRACING_ID not in registry:
    register(id=CARRACING_ID, entry_point="backseat.sim.carracing:CarRacingFourWheel", max_episode_steps=None)

__all__ = [
    "ENV_ID",
    "CARRACING_ID",
    "CarState",
    "Difficulty",
    "Disturbances",
    "LaneFollowEnv",
    "PRESETS",
    "Track",
    "VehicleParams",
    "generate_track",
]
