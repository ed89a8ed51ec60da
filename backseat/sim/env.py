"""``backseat/LaneFollow-v0``: follow the road with a front camera, headless."""

from __future__ import annotations

import math
from collections import OrderedDict, deque
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from backseat.sim.camera import Camera, CameraParams, RoadMap
from backseat.sim.dynamics import CarState, VehicleParams, limit_steering, step_bicycle, wheel_positions
from backseat.sim.track import PRESETS, Track
from backseat.sim.tracks import build_track

FPS = 20.0
"""Simulation and camera rate (steps per simulated second)."""
SPEED_MPS = 10.0
"""Default constant speed (36 km/h)."""
TIME_LIMIT_S = 300.0
"""Episodes are truncated after this much simulated time."""
NO_PROGRESS_S = 5.0
"""An episode fails when the car has not advanced ``NO_PROGRESS_M`` in this long."""
NO_PROGRESS_M = 2.0
OFF_ROAD_REWARD = -10.0
"""Reward on the step that ends the episode by leaving the road or stalling."""

TRAIN_SEEDS = (0, 1_000_000)
"""Track seeds ``[lo, hi)`` drawn for ``split="train"`` (recording demonstrations)."""
EVAL_SEEDS = (1_000_000, 2_000_000)
"""Track seeds drawn for ``split="eval"``: disjoint from training tracks."""


class ProgressWindow:
    """The no-progress rule: stalled when the car has advanced less than ``NO_PROGRESS_M``
    along the track in the last ``NO_PROGRESS_S``. The window starts at reset and again at
    each intervention, so a car just put back on the road has ``NO_PROGRESS_S`` to get going."""

    def __init__(self, t: float = 0.0, distance: float = 0.0) -> None:
        self._start = t
        self._log: deque[tuple[float, float]] = deque([(t, distance)])

    def stalled(self, t: float, distance: float) -> bool:
        """Log this step's ``(t, distance)``; whether the episode has stalled."""
        log = self._log
        log.append((t, distance))
        while log and log[0][0] < t - NO_PROGRESS_S - 1e-9:
            log.popleft()
        return t - self._start >= NO_PROGRESS_S - 1e-9 and distance - log[0][1] < NO_PROGRESS_M


@dataclass(frozen=True)
class Disturbances:
    """Seeded stochastic disturbances; all randomness comes from the env's ``np_random``."""

    steer_noise: float = 0.02
    """Std of white noise added to the commanded steering (fraction of θ_max) each step."""
    actuator_lag_s: float = 0.08
    """Time constant of a first-order lag between command and steering (0 = none)."""
    gust_mps: float = 0.35
    """Stationary std of a side gust's lateral velocity (Ornstein–Uhlenbeck), m/s."""
    gust_tau_s: float = 2.0
    """Correlation time of the gust."""
    speed_var: float = 0.05
    """Stationary relative std of the speed around its nominal value (Ornstein–Uhlenbeck)."""
    speed_tau_s: float = 5.0
    """Correlation time of the speed variation."""
    steer_bias: float = 0.0
    """Constant offset added to every steering command (fraction of θ_max): a misaligned rack."""
    command_delay_s: float = 0.0
    """Pure delay between the policy's command and the actuator (rounded to whole steps)."""
    start_lateral_m: float | None = None
    """Start this far off the centre line (side drawn per trial) instead of within ±0.5 m."""
    start_heading_deg: float | None = None
    """Start this many degrees off the road's direction (side drawn per trial) instead of ±3°."""

    @classmethod
    def none(cls) -> Disturbances:
        return cls(0.0, 0.0, 0.0, 2.0, 0.0, 5.0)


def _ou_step(x: float, tau: float, std: float, dt: float, rng: np.random.Generator) -> float:
    if std <= 0:
        return 0.0
    a = math.exp(-dt / tau)
    return a * x + std * math.sqrt(1 - a * a) * float(rng.standard_normal())


_CACHE: OrderedDict[tuple, tuple[Track, RoadMap]] = OrderedDict()
_CACHE_SIZE = 16
"""Tracks (and their ~12 MB road maps) kept built: an evaluation's trials reuse them."""


def make_track(name: str, seed: int) -> Track:
    """A named track (``backseat.sim.tracks``): a difficulty preset with a seed, or a fixed one."""
    return build_track(name, seed)


def _track_and_map(name: str, seed: int) -> tuple[Track, RoadMap]:
    key = (name, seed)
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    track = make_track(name, seed)
    pair = (track, RoadMap(track, seed=seed))
    _CACHE[key] = pair
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return pair


class LaneFollowEnv(gym.Env):
    """
    ## Description
    A car drives at (nearly) constant speed around a closed two-lane road and must stay on it,
    steering from a front camera only. The car is a kinematic bicycle with a steering-rate
    limit; the camera view is the top-down road map warped by the ground-plane homography.
    Tracks are generated from a seed with a stated difficulty (see ``backseat.sim.track``).

    ## Action Space
    ``Box(-1, 1, (1,), float32)``: steering as a fraction of θ_max (default 50°); positive
    steers right. The wheels move toward the command no faster than the steering rate limit.

    ## Observation Space
    ``Box(0, 255, (height, width, 3), uint8)``: the RGB front-camera frame, 120×160 by default.

    ## Rewards
    Metres of progress along the centreline each step, minus ``0.1 · |lateral offset|``
    per second; ``-10`` on the step the car leaves the road or stalls.

    ## Starting State
    A uniformly random point of the track (or ``options["start_s"]``), within ±0.5 m of the
    centre and ±3° of its direction (or ``options["lateral"]``, ``options["heading"]``),
    wheels straight.

    ## Episode Termination
    Terminated when all four wheels are off the road (exact distance to the centreline
    polyline > half-width) or when the car has advanced less than 2 m in 5 s; both count as
    failures (``info["reason"]`` is ``"off_road"`` / ``"no_progress"``). Truncated at the time
    limit (``"time_limit"``).

    ## Arguments
    ``track`` preset name (``"easy"``, ``"paper-like"``, ``"hard"``);
    ``track_seed`` fixed seed, or ``None`` to draw one per reset from the ``split``'s seed range
    (``"train"`` or ``"eval"``, disjoint); ``width``, ``height``, ``supersample``, ``camera``
    (:class:`CameraParams`); ``fps``; ``speed`` (m/s); ``time_limit_s``; ``vehicle``
    (:class:`VehicleParams`, including ``theta_max_deg``); ``disturbances``
    (:class:`Disturbances` or ``None`` for none); ``render_mode`` (``"rgb_array"``).

    ``info``: ``lateral`` (m, + right), ``heading_error`` (rad, + car points left of the road),
    ``s`` (m along the lap), ``distance`` (m of progress), ``laps``, ``wheels_off`` (0–4),
    ``t`` (s), ``theta`` (actual steering), ``speed``, ``x``, ``y``, ``yaw``, ``reason``.

    ## Version History
    - v0: initial version.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(FPS)}

    def __init__(
        self,
        *,
        track: str = "easy",
        track_seed: int | None = None,
        split: str = "train",
        width: int = 160,
        height: int = 120,
        supersample: int = 1,
        camera: CameraParams | None = None,
        fps: float = FPS,
        speed: float = SPEED_MPS,
        time_limit_s: float = TIME_LIMIT_S,
        vehicle: VehicleParams | None = None,
        disturbances: Disturbances | None = Disturbances(),
        render_mode: str | None = None,
    ) -> None:
        if split not in ("train", "eval"):
            raise ValueError(f"split {split!r} must be 'train' or 'eval'")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}")
        self.track_name = track
        self.track_seed = track_seed
        self.split = split
        self.camera_params = camera or CameraParams(width=width, height=height, supersample=supersample)
        self.fps = float(fps)
        self.dt = 1.0 / self.fps
        self.nominal_speed = float(speed)
        self.time_limit_s = float(time_limit_s)
        self.vehicle = vehicle or VehicleParams()
        self.disturbances = disturbances or Disturbances.none()
        self.render_mode = render_mode
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        p = self.camera_params
        self.observation_space = spaces.Box(0, 255, shape=(p.height, p.width, 3), dtype=np.uint8)
        self.track: Track | None = None
        self.camera: Camera | None = None
        self.car = CarState(speed=self.nominal_speed)
        self._obs: np.ndarray | None = None
        # when a fixed track is given, build it now so construction errors show early
        if track_seed is not None or track not in PRESETS:
            self._load_track(track_seed if track_seed is not None else 0)

    # ---- helpers ---------------------------------------------------------------------------
    def _load_track(self, seed: int) -> None:
        track, roadmap = _track_and_map(self.track_name, seed)
        if self.track is not track:
            self.track = track
            self.camera = Camera(roadmap, self.camera_params)

    def _project_car(self) -> tuple[int, float, float, int]:
        assert self.track is not None
        pts = np.vstack([[self.car.x, self.car.y], wheel_positions(self.car, self.vehicle)])
        proj = self.track.project(pts, self._hint)
        wheels_off = int(np.sum(np.abs(proj.lateral[1:]) > self.track.half_width))
        return int(proj.index[0]), float(proj.s[0]), float(proj.lateral[0]), wheels_off

    def _info(self) -> dict[str, Any]:
        assert self.track is not None
        i = self._hint
        heading_error = (self.car.yaw - self.track.heading[i] + math.pi) % (2 * math.pi) - math.pi
        return {
            "lateral": self._lateral,
            "heading_error": float(heading_error),
            "s": self._s,
            "distance": self._distance,
            "laps": int(self._distance // self.track.length),
            "wheels_off": self._wheels_off,
            "t": self._t,
            "theta": float(self.car.theta),
            "speed": float(self.car.speed),
            "x": float(self.car.x),
            "y": float(self.car.y),
            "yaw": float(self.car.yaw),
            "reason": self._reason,
            "track": self.track.name,
            "track_seed": self.track.seed,
        }

    def _observe(self) -> np.ndarray:
        assert self.camera is not None
        self._obs = self.camera.render(self.car.x, self.car.y, self.car.yaw)
        return self._obs

    # ---- gymnasium API -------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        rng = self.np_random
        if self.track_seed is None and self.track_name in PRESETS:
            lo, hi = TRAIN_SEEDS if self.split == "train" else EVAL_SEEDS
            self._load_track(int(options.get("track_seed", rng.integers(lo, hi))))
        elif self.track is None:
            self._load_track(0)
        assert self.track is not None
        length = self.track.length
        s0 = float(options["start_s"]) if "start_s" in options else float(rng.uniform(0, length))
        d = self.disturbances
        # the same draws in every case, so a start option changes nothing else of the episode
        u_lat, u_head = float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-1, 1))
        lat = u_lat if d.start_lateral_m is None else math.copysign(d.start_lateral_m, u_lat)
        dh = (
            u_head * math.radians(3)
            if d.start_heading_deg is None
            else math.copysign(math.radians(d.start_heading_deg), u_head)
        )
        lat = float(options.get("lateral", lat))
        dh = float(options.get("heading", dh))
        x, y, h = self.track.point_at(s0, lat)
        self.car = CarState(x=x, y=y, yaw=h + dh, speed=self.nominal_speed, theta=0.0)
        self._cmd = 0.0
        self._delayed = deque([0.0] * int(round(d.command_delay_s * self.fps)))
        self._gust = 0.0
        self._speed_dev = 0.0
        self._t = 0.0
        self._steps = 0
        self._distance = 0.0
        self._hint = int(self.track.project(np.array([[x, y]])).index[0])
        self._hint, self._s, self._lateral, self._wheels_off = self._project_car()
        self._progress = ProgressWindow()
        self._reason: str | None = None
        return self._observe(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        assert self.track is not None, "call reset() first"
        a = min(max(float(np.asarray(action, dtype=np.float64).reshape(-1)[0]), -1.0), 1.0)
        d, dt, rng = self.disturbances, self.dt, self.np_random
        cmd = a + d.steer_bias + (d.steer_noise * float(rng.standard_normal()) if d.steer_noise > 0 else 0.0)
        if self._delayed:
            self._delayed.append(cmd)
            cmd = self._delayed.popleft()
        if d.actuator_lag_s > 0:
            self._cmd += (1 - math.exp(-dt / d.actuator_lag_s)) * (cmd - self._cmd)
        else:
            self._cmd = cmd
        self._gust = _ou_step(self._gust, d.gust_tau_s, d.gust_mps, dt, rng)
        self._speed_dev = _ou_step(self._speed_dev, d.speed_tau_s, d.speed_var, dt, rng)
        self.car.speed = self.nominal_speed * max(0.0, 1.0 + self._speed_dev)
        self.car.theta = limit_steering(self.car.theta, self._cmd, self.vehicle, dt)
        step_bicycle(self.car, self.vehicle, dt, lateral_velocity=self._gust)
        self._steps += 1
        self._t = self._steps * dt  # not a running sum: no drift over long episodes
        s_prev = self._s
        self._hint, self._s, self._lateral, self._wheels_off = self._project_car()
        progress = self.track.ds(s_prev, self._s)
        self._distance += progress
        reward = progress - 0.1 * abs(self._lateral) * dt

        terminated = truncated = False
        stalled = self._progress.stalled(self._t, self._distance)
        if self._wheels_off == 4:
            terminated, self._reason = True, "off_road"
        elif stalled:
            terminated, self._reason = True, "no_progress"
        elif self._t >= self.time_limit_s - 1e-9:
            truncated, self._reason = True, "time_limit"
        if terminated:
            reward += OFF_ROAD_REWARD
        return self._observe(), float(reward), terminated, truncated, self._info()

    def render(self):
        if self.render_mode == "rgb_array":
            return None if self._obs is None else self._obs.copy()
        return None

    # ---- beyond gymnasium: for demonstrators, evaluation and replay ------------------------
    @property
    def time_s(self) -> float:
        """Simulated seconds since reset."""
        return self._t

    @property
    def hint(self) -> int:
        """Index of the centreline segment nearest the car (a search hint for projections)."""
        return self._hint

    def intervene(self) -> np.ndarray:
        """Put the car back on the centreline where it is, pointing along the road (a safety
        driver taking over); the episode clock and distance go on. Returns the observation
        from the new pose (the next ``step``'s input)."""
        assert self.track is not None
        x, y, h = self.track.point_at(self._s, 0.0)
        self.car = CarState(x=x, y=y, yaw=h, speed=self.car.speed, theta=0.0)
        self._cmd = 0.0
        self._delayed = deque([0.0] * int(round(self.disturbances.command_delay_s * self.fps)))
        self._gust = 0.0
        self._hint, self._s, self._lateral, self._wheels_off = self._project_car()
        self._reason = None
        self._progress = ProgressWindow(self._t, self._distance)
        return self._observe()

    def render_pose(self, x: float, y: float, yaw: float) -> np.ndarray:
        """The camera frame at an arbitrary pose (to give logged drives images)."""
        assert self.camera is not None, "call reset() first"
        return self.camera.render(x, y, yaw)

    def render_poses(self, poses: np.ndarray) -> np.ndarray:
        """The camera frames at these ``(N, 3)`` poses ``(x, y, yaw)``: images for a drive
        logged without them (``drive.pose[idx]``)."""
        p = self.camera_params
        out = np.empty((len(poses), p.height, p.width, 3), np.uint8)
        for k, (x, y, yaw) in enumerate(poses):
            out[k] = self.render_pose(float(x), float(y), float(yaw))
        return out

    def config(self) -> dict[str, Any]:
        """The parameters that define this environment's behaviour (for a drive's meta)."""
        return {
            "env_id": "backseat/LaneFollow-v0",
            "track": self.track_name,
            "track_seed": None if self.track is None else self.track.seed,
            "fps": self.fps,
            "speed": self.nominal_speed,
            "time_limit_s": self.time_limit_s,
            "vehicle": asdict(self.vehicle),
            "disturbances": asdict(self.disturbances),
            "camera": asdict(self.camera_params),
        }
