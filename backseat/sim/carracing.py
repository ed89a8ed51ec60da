"""gymnasium ``CarRacing-v3`` behind the same interface as ``backseat/LaneFollow-v0``.

CarRacing ends an episode only when the car is far outside the playfield; this adapter adds
the paper's rule — the episode fails when **all four wheels are off the road**, read from
each wheel's road-tile contacts (``car.wheels[i].tiles``) — takes steering only (a speed
controller works gas and brake), and observes either a front view rendered by our camera
from CarRacing's own track (``observation="front"``, the default) or CarRacing's native
96×96 top-down image (``observation="topdown"``). With the front view, CarRacing's per-step
pygame drawing is skipped, so evaluation does not pay for it.

Box2D is an optional dependency (``pip install "gymnasium[box2d]"``); it is imported only
when an adapter is made.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from backseat.sim.camera import Camera, CameraParams, RoadMap
from backseat.sim.track import Track


def box2d_available() -> bool:
    try:
        import Box2D  # noqa: F401
    except ImportError:
        return False
    return True


class CarRacingFourWheel(gym.Wrapper):
    """CarRacing-v3 with steering-only actions, the four-wheel off-road rule and a front view."""

    def __init__(
        self,
        env: gym.Env,
        *,
        observation: str = "front",
        width: int = 160,
        height: int = 120,
        target_speed: float = 30.0,
    ) -> None:
        super().__init__(env)
        if observation not in ("front", "topdown"):
            raise ValueError(f"observation {observation!r} must be 'front' or 'topdown'")
        self.observation = observation
        self.target_speed = float(target_speed)
        self.camera_params = CameraParams(width=width, height=height, height_m=1.3, forward_m=0.0)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        if observation == "front":
            self.observation_space = spaces.Box(0, 255, (height, width, 3), np.uint8)
            base = env.unwrapped
            # the native state image is drawn with pygame every step; the front view does not
            # need it (CarRacing only stores it as the observation)
            base._render = lambda *a, **k: None  # type: ignore[attr-defined]
        else:
            self.observation_space = env.observation_space
        self.camera: Camera | None = None
        self.track: Track | None = None
        self.fps = float(env.metadata.get("render_fps", 50))
        self._t = 0.0
        self._distance = 0.0

    def _pose(self) -> tuple[float, float, float, float]:
        car = self.env.unwrapped.car  # type: ignore[attr-defined]
        x, y = car.hull.position
        v = car.hull.linearVelocity
        return float(x), float(y), float(car.hull.angle) + math.pi / 2, float(math.hypot(v[0], v[1]))

    def _observe(self, native: Any) -> np.ndarray:
        if self.observation == "topdown":
            return native
        assert self.camera is not None
        x, y, yaw, _ = self._pose()
        return self.camera.render(x, y, yaw)

    def _wheels_off(self) -> int:
        wheels = self.env.unwrapped.car.wheels  # type: ignore[attr-defined]
        return sum(int(len(w.tiles) == 0) for w in wheels)

    def _info(self, info: dict[str, Any]) -> dict[str, Any]:
        x, y, yaw, speed = self._pose()
        assert self.track is not None
        proj = self.track.project(np.array([[x, y]]))
        return {
            **info,
            "x": x,
            "y": y,
            "yaw": yaw,
            "speed": speed,
            "t": self._t,
            "lateral": float(proj.lateral[0]),
            "s": float(proj.s[0]),
            "distance": self._distance,
            "wheels_off": self._wheels_off(),
            "track": "carracing",
            "track_seed": None,
        }

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        native, info = self.env.reset(seed=seed, options=options)
        base: Any = self.env.unwrapped
        centre = np.array([[p[2], p[3]] for p in base.track], dtype=np.float64)
        from gymnasium.envs.box2d.car_racing import TRACK_WIDTH

        self.track = Track(centre, half_width=float(TRACK_WIDTH), name="carracing")
        self.camera = Camera(RoadMap(self.track, pixels_per_m=4.0), self.camera_params)
        self._t = 0.0
        self._distance = 0.0
        self._s = float(self.track.project(centre[:1]).s[0])
        return self._observe(native), self._info(info)

    def step(self, action):
        steer = float(np.clip(np.asarray(action, np.float64).reshape(-1)[0], -1, 1))
        _, _, _, speed = self._pose()
        err = self.target_speed - speed
        gas = float(np.clip(0.1 * err, 0.0, 1.0))
        brake = float(np.clip(-0.05 * err, 0.0, 0.8))
        native, reward, terminated, truncated, info = self.env.step(np.array([steer, gas, brake], np.float32))
        self._t += 1.0 / self.fps
        out = self._info(info)
        assert self.track is not None
        self._distance += self.track.ds(self._s, out["s"])
        self._s = out["s"]
        out["distance"] = self._distance
        out["reason"] = None
        if out["wheels_off"] == 4:
            terminated, out["reason"] = True, "off_road"
        elif terminated:
            out["reason"] = "off_road"
        elif truncated:
            out["reason"] = "time_limit"
        return self._observe(native), reward, terminated, truncated, out


def make_carracing(
    *,
    observation: str = "front",
    width: int = 160,
    height: int = 120,
    target_speed: float = 30.0,
    max_episode_steps: int = 15_000,
    render_mode: str | None = None,
    **kwargs: Any,
) -> CarRacingFourWheel:
    """``CarRacing-v3`` (continuous) wrapped with the four-wheel rule; needs Box2D."""
    if not box2d_available():
        raise ImportError('CarRacing needs Box2D: pip install "gymnasium[box2d]"')
    env = gym.make(
        "CarRacing-v3",
        continuous=True,
        render_mode=render_mode,
        max_episode_steps=max_episode_steps,
        **kwargs,
    )
    return CarRacingFourWheel(
        env, observation=observation, width=width, height=height, target_speed=target_speed
    )
