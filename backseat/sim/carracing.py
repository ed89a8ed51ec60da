"""gymnasium ``CarRacing-v3`` behind the same interface as ``backseat/LaneFollow-v0``.

CarRacing ends an episode only when the car is far outside the playfield (or has finished a
lap); this adapter ends it when **all four wheels are off the road**, read from each wheel's
road-tile contacts (``car.wheels[i].tiles``, kept by CarRacing's contact listener), or when
the car makes no progress along the track for a few seconds, and drives on past the end of
a lap. It takes steering only — a speed controller works gas and brake — with the sign of
``backseat/LaneFollow-v0`` (positive steers left), and observes either a front view rendered
by our camera from CarRacing's own track (``observation="front"``, the default) or
CarRacing's native 96×96 top-down image (``observation="topdown"``). With the front view,
CarRacing's per-step pygame drawing is skipped, so evaluation does not pay for it.

Box2D is an optional dependency (``pip install "gymnasium[box2d]"``); it is imported only
when an adapter is made.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from backseat.sim.camera import Camera, CameraParams, RoadMap
from backseat.sim.env import TIME_LIMIT_S, ProgressWindow
from backseat.sim.track import Track

OFF_ROAD_REWARD = -100.0
"""Added to the reward on a failure (CarRacing's own penalty for leaving the playfield)."""


def box2d_available() -> bool:
    """Whether CarRacing can run here (Box2D and pygame importable)."""
    try:
        import Box2D  # noqa: F401
        import pygame  # noqa: F401
    except ImportError:
        return False
    return True


class CarRacingFourWheel(gym.Env):
    """CarRacing-v3 with steering-only actions, the four-wheel off-road rule and a front view.

    ## Action space
    ``Box(-1, 1, (1,), float32)``: steering as a fraction of CarRacing's full lock, positive
    to the left (CarRacing's own sign is the opposite). Gas and brake come from a
    proportional controller holding ``target_speed`` (CarRacing units/s, about m/s).

    ## Observation space
    ``observation="front"``: ``Box(0, 255, (height, width, 3), uint8)``, our camera's view of
    CarRacing's road (same width, drawn with our road markings). ``observation="topdown"``:
    CarRacing's native ``Box(0, 255, (96, 96, 3), uint8)`` image.

    ## Episode end
    Terminated when all four wheels touch no road tile (``info["reason"] == "off_road"``), the
    car leaves CarRacing's playfield (``"off_road"``), or it gains less than
    ``NO_PROGRESS_M`` along the track in ``NO_PROGRESS_S`` (``"no_progress"``); truncated at
    ``time_limit_s`` of simulated time (``"time_limit"``). Finishing a lap does not end it.

    ## Reward
    CarRacing's (+1000/N per new tile, -0.1 per step) plus ``OFF_ROAD_REWARD`` on a failure.

    ## Info
    ``x, y, yaw, speed, t, lateral`` (metres right of the centreline), ``heading_error``,
    ``s, distance, laps, wheels_off, reason, track, track_seed`` (the reset seed).

    ## Arguments
    ``observation``, ``width``, ``height`` (front view size), ``target_speed``,
    ``time_limit_s``, ``camera`` (:class:`CameraParams`, overrides width/height),
    ``render_mode`` (``"rgb_array"``: the last observation), and keyword arguments passed to
    ``CarRacing`` (``domain_randomize``, ``lap_complete_percent``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        *,
        observation: str = "front",
        width: int = 160,
        height: int = 120,
        target_speed: float = 20.0,
        time_limit_s: float = TIME_LIMIT_S,
        camera: CameraParams | None = None,
        render_mode: str | None = None,
        **carracing_kwargs: Any,
    ) -> None:
        if not box2d_available():
            raise ImportError('CarRacing needs Box2D and pygame: pip install "gymnasium[box2d]"')
        if observation not in ("front", "topdown"):
            raise ValueError(f"observation {observation!r} must be 'front' or 'topdown'")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}")
        from gymnasium.envs.box2d import car_racing

        self._cr_module = car_racing
        self.carracing = car_racing.CarRacing(render_mode=None, continuous=True, **carracing_kwargs)
        self.observation = observation
        self.render_mode = render_mode
        self.target_speed = float(target_speed)
        self.time_limit_s = float(time_limit_s)
        self.fps = float(car_racing.FPS)
        # CarRacing's road is 13.3 m wide for a 2.2 m car: a wider, steeper view than
        # LaneFollow's keeps both edges in sight
        self.camera_params = camera or CameraParams(
            width=width, height=height, hfov_deg=90.0, pitch_deg=10.0, height_m=1.6, forward_m=0.5
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        if observation == "front":
            p = self.camera_params
            self.observation_space = spaces.Box(0, 255, (p.height, p.width, 3), np.uint8)
            # CarRacing draws its 96x96 state image with pygame every step only to return it;
            # the front view does not need it
            self.carracing._render = lambda *a, **k: None  # type: ignore[method-assign]
        else:
            self.observation_space = self.carracing.observation_space
        self.camera: Camera | None = None
        self.track: Track | None = None
        self._obs: np.ndarray | None = None
        self._seed: int | None = None
        self._t = 0.0
        self._steps = 0
        self._distance = 0.0
        self._s = 0.0
        self._hint = 0
        self._reason: str | None = None
        self._progress = ProgressWindow()

    # ---- state ------------------------------------------------------------------------------
    @property
    def car(self) -> Any:
        """CarRacing's Box2D car (``hull``, ``wheels``)."""
        return self.carracing.car

    def pose(self) -> tuple[float, float, float, float]:
        """``(x, y, yaw, speed)``: hull centre, heading (radians from +x, counterclockwise)."""
        car: Any = self.carracing.car
        hull = car.hull
        x, y = hull.position
        v = hull.linearVelocity
        return float(x), float(y), float(hull.angle) + math.pi / 2, float(math.hypot(v[0], v[1]))

    def wheels_off(self) -> int:
        """How many wheels touch no road tile."""
        car: Any = self.carracing.car
        return sum(1 for w in car.wheels if not w.tiles)

    def _observe(self, native: Any) -> np.ndarray:
        if self.observation == "topdown":
            obs = np.asarray(native, dtype=np.uint8)
        else:
            assert self.camera is not None
            x, y, yaw, _ = self.pose()
            obs = self.camera.render(x, y, yaw)
        self._obs = obs
        return obs

    def _project(self) -> tuple[float, float, float]:
        assert self.track is not None
        x, y, yaw, _ = self.pose()
        proj = self.track.project(np.array([[x, y]]), hint=self._hint)
        self._hint = int(proj.index[0])
        heading_error = math.remainder(yaw - float(self.track.heading[self._hint]), math.tau)
        return float(proj.s[0]), float(proj.lateral[0]), heading_error

    def _info(self, lateral: float, heading_error: float, extra: dict[str, Any]) -> dict[str, Any]:
        assert self.track is not None
        x, y, yaw, speed = self.pose()
        return {
            **extra,
            "x": x,
            "y": y,
            "yaw": yaw,
            "speed": speed,
            "t": self._t,
            "lateral": lateral,
            "heading_error": heading_error,
            "s": self._s,
            "distance": self._distance,
            "laps": int(self._distance // self.track.length),
            "wheels_off": self.wheels_off(),
            "reason": self._reason,
            "track": "carracing",
            "track_seed": self._seed,
        }

    # ---- gymnasium ----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        native, extra = self.carracing.reset(seed=seed, options=options)
        self._seed = seed
        cr: Any = self.carracing
        centre = np.array([[p[2], p[3]] for p in cr.track], dtype=np.float64)
        self.track = Track(centre, half_width=float(self._cr_module.TRACK_WIDTH), name="carracing")
        self.camera = Camera(RoadMap(self.track, pixels_per_m=6.0), self.camera_params)
        self._t = 0.0
        self._steps = 0
        self._distance = 0.0
        self._hint = int(self.track.project(centre[:1]).index[0])
        self._s, lateral, heading_error = self._project()
        self._reason = None
        self._progress = ProgressWindow()
        return self._observe(native), self._info(lateral, heading_error, extra)

    def step(self, action):
        assert self.track is not None, "call reset() first"
        steer = float(np.clip(np.asarray(action, np.float64).reshape(-1)[0], -1.0, 1.0))
        speed = self.pose()[3]
        err = self.target_speed - speed
        gas = float(np.clip(0.1 * err, 0.0, 1.0))
        brake = float(np.clip(-0.05 * err, 0.0, 0.8))
        native, reward, _, _, extra = self.carracing.step(np.array([-steer, gas, brake], np.float64))
        extra.pop("lap_finished", None)
        self._steps += 1
        self._t = self._steps / self.fps
        s_prev = self._s
        self._s, lateral, heading_error = self._project()
        self._distance += self.track.ds(s_prev, self._s)
        stalled = self._progress.stalled(self._t, self._distance)

        x, y, _, _ = self.pose()
        playfield = float(self._cr_module.PLAYFIELD)
        terminated = truncated = False
        if self.wheels_off() == 4 or abs(x) > playfield or abs(y) > playfield:
            terminated, self._reason = True, "off_road"
        elif stalled:
            terminated, self._reason = True, "no_progress"
        elif self._t >= self.time_limit_s - 1e-9:
            truncated, self._reason = True, "time_limit"
        reward = float(reward) + (OFF_ROAD_REWARD if terminated else 0.0)
        return self._observe(native), reward, terminated, truncated, self._info(lateral, heading_error, extra)

    def render(self):
        if self.render_mode == "rgb_array":
            return None if self._obs is None else self._obs.copy()
        return None

    def close(self) -> None:
        self.carracing.close()

    # ---- beyond gymnasium: for evaluation and tests ---------------------------------------------
    @property
    def time_s(self) -> float:
        """Simulated seconds since reset."""
        return self._t

    def intervene(self) -> np.ndarray:
        """Put the car back on the centreline where it is, pointing along the road, at rest
        (a safety driver taking over); the episode clock and distance go on. Returns the
        observation from the new pose."""
        assert self.track is not None
        from gymnasium.envs.box2d.car_dynamics import Car

        x, y, h = self.track.point_at(self._s, 0.0)
        cr: Any = self.carracing
        cr.car.destroy()
        cr.car = Car(cr.world, h - math.pi / 2, x, y)
        cr.world.Step(0.0, 6 * 30, 2 * 30)  # a zero-length step: only finds the tile contacts
        self._s, _, _ = self._project()
        self._reason = None
        self._progress = ProgressWindow(self._t, self._distance)
        if self.observation == "front":
            return self._observe(None)
        return self._observe(cr._render("state_pixels"))

    def render_pose(self, x: float, y: float, yaw: float) -> np.ndarray:
        """The front camera's frame at an arbitrary pose on the current track."""
        assert self.camera is not None, "call reset() first"
        return self.camera.render(x, y, yaw)

    def config(self) -> dict[str, Any]:
        """The parameters that define this environment's behaviour (for a drive's meta)."""
        return {
            "env_id": "backseat/CarRacingFourWheel-v0",
            "observation": self.observation,
            "track_seed": self._seed,
            "fps": self.fps,
            "target_speed": self.target_speed,
            "time_limit_s": self.time_limit_s,
            "camera": asdict(self.camera_params),
        }


def make_carracing(**kwargs: Any) -> CarRacingFourWheel:
    """``CarRacingFourWheel(**kwargs)``; needs Box2D."""
    return CarRacingFourWheel(**kwargs)
