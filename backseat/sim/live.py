"""A person driving the built-in simulator one step at a time, recorded in the core drive
format exactly as :func:`backseat.sim.record.record` records a scripted demonstrator:
frame i is the image the driver saw, θ_i the (rate-limited) steering the car then drove
with for one step, pose_i and speed_i the car's state when frame i was taken, t_i = i / fps.

Times are the simulator's, never a wall clock: however late a frame reached the driver's
screen, it is recorded at its own step. Frames themselves are the caller's to keep (a live
server spools the JPEGs it streamed); :meth:`LiveDrive.to_drive` takes them back.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from backseat.drive import Drive, LazyFrames
from backseat.sim.env import TIME_LIMIT_S, LaneFollowEnv
from backseat.sim.track import PRESETS

DRIVE_KINDS: dict[str, str] = {
    "optimal": "Optimal driving",
    "swerve-left": "Swerve (left)",
    "swerve-right": "Swerve (right)",
    "lane-change-left": "Lane change (left)",
    "lane-change-right": "Lane change (right)",
    "other": "Other",
}
"""The paper's kinds of demonstration (and "other"), by id: the tag a recorded drive carries
in ``meta["kind"]``."""

TRACKS: tuple[str, ...] = tuple(PRESETS)
"""Tracks a person can drive: the generated presets (``reneg-unity`` needs the authors' logs)."""


class LiveDrive:
    """One attempt at driving ``track`` (generated from ``seed``, the start drawn from ``seed``
    too, like :func:`record`): call :meth:`step` with the driver's steering once per
    simulator step. ``obs`` is the frame the driver is looking at now."""

    def __init__(self, *, track: str = "easy", seed: int = 0, time_limit_s: float = TIME_LIMIT_S) -> None:
        if track not in TRACKS:
            raise ValueError(f"track {track!r} is not one of {list(TRACKS)}")
        self.env = LaneFollowEnv(track=track, track_seed=seed, time_limit_s=time_limit_s)
        self.seed = int(seed)
        self.obs, self._info = self.env.reset(seed=seed)
        self._theta: list[float] = []
        self._t: list[float] = []
        self._speed: list[float] = []
        self._pose: list[tuple[float, float, float]] = []
        self.reason: str | None = None
        """Why the attempt ended (``off_road``, ``no_progress``, ``time_limit``), or None."""

    @property
    def fps(self) -> float:
        return self.env.fps

    @property
    def n_frames(self) -> int:
        """Steps driven: the frames a saved drive holds (the current ``obs`` is not one yet)."""
        return len(self._theta)

    @property
    def ended(self) -> bool:
        return self.reason is not None

    @property
    def info(self) -> dict[str, Any]:
        info: dict[str, Any] = self._info
        return info

    def step(self, steer: float) -> bool:
        """Drive one step with ``steer`` (fraction of θ_max, + right); records the frame the
        driver saw with the steering the car took. Returns whether the attempt has ended."""
        if self.ended:
            raise RuntimeError(f"the drive has ended ({self.reason})")
        info = self._info
        self._pose.append((info["x"], info["y"], info["yaw"]))
        self._speed.append(info["speed"])
        self._t.append(info["t"])
        a = float(np.clip(steer, -1.0, 1.0)) if np.isfinite(steer) else 0.0
        self.obs, _, terminated, truncated, self._info = self.env.step(np.array([a], np.float32))
        self._theta.append(self._info["theta"])
        if terminated or truncated:
            self.reason = self._info["reason"]
        return self.ended

    def to_drive(
        self, frames: np.ndarray | LazyFrames | None, *, meta: dict[str, Any] | None = None
    ) -> Drive:
        """The drive so far, with ``frames`` (one per step) and the simulator's config, the
        seed and why it ended in ``meta`` (plus ``meta``) so the synthetic backseat driver
        can rebuild its track (:func:`backseat.sim.labeler.track_for_drive`)."""
        n = self.n_frames
        return Drive(
            theta=np.asarray(self._theta),
            t=np.asarray(self._t),
            speed=np.asarray(self._speed),
            pose=np.asarray(self._pose).reshape(n, 3),
            frames=frames,
            theta_max_deg=self.env.vehicle.theta_max_deg,
            meta={
                **self.env.config(),
                "driver": "human",
                "seed": self.seed,
                "seconds": n / self.fps,
                "reason": self.reason,
                "simulator": "backseat/LaneFollow-v0",
                **(meta or {}),
            },
        )
