"""Closed-loop evaluation on recorded drives (DAVE-2's autonomy, Bojarski et al. 2016).

A recorded drive is a path the car drove and the frames its camera took. To see how a policy
would have driven *there*, the car is put back on that path and steered by the policy: each
step the view at the car's current lateral offset ``d`` and heading error ``psi`` from the
recorded pose is synthesized from the recorded frame, the policy steers, and a kinematic
bicycle at the recorded speed moves the car relative to the path. When ``|d|`` passes a
bound (1 m), that is an intervention: the car is put back on the path and the count goes up.

    autonomy = (1 - interventions * 6 s / elapsed s) * 100 %

**View synthesis.** Every pixel of the displaced camera is a ray. A ray that meets the ground
is traced to its ground point and projected into the recorded camera (the ground-plane
homography); a ray above the horizon is taken as a direction at infinity (the rotation-only,
"infinite" homography). Both are exact for a flat road and a far background, and wrong for
anything that stands up close (a parked car, a wall). A pixel whose source falls outside the
recorded frame (or behind its camera) is *uncovered*: it takes the nearest edge pixel of the
frame (``cv2.BORDER_REPLICATE``) and is counted; ``ReplayResult.uncovered_share`` says how
much of the view was made up that way.

**Path.** The recorded path's curvature comes from the recorded steering θ through the same
bicycle model (``VehicleParams.curvature``), so a drive needs no poses: frames, θ, speed and
times are enough, as a Donkeycar tub has. The replayed car's steering is rate-limited like the
simulator's; other actuator dynamics of the real car are not modelled.

Conventions: ``d`` in metres, positive to the left of the recorded path; ``psi`` in radians,
positive when the car points left of it; θ normalized to [-1, 1], positive steers right
(``backseat.sim.dynamics``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import cv2
import numpy as np

from backseat.sim.camera import CameraParams
from backseat.sim.dynamics import VehicleParams, limit_steering

INTERVENTION_BOUND_M = 1.0
"""Lateral offset from the recorded path at which a safety driver would take over."""
INTERVENTION_PENALTY_S = 6.0
"""Seconds each intervention costs in the autonomy figure (DAVE-2's assumption)."""


def _rotation(yaw: float, pitch: float) -> np.ndarray:
    """World (x forward, y left, z up) to camera (right, down, forward) for a camera yawed by
    ``yaw`` and tilted down by ``pitch``: the same axes as ``backseat.sim.camera``."""
    c, s, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    return np.array([[s, -c, 0.0], [-sp * c, -sp * s, -cp], [cp * c, cp * s, -sp]])


class ViewSynthesizer:
    """Synthesizes the view of a camera displaced from where a frame was taken."""

    def __init__(self, camera: CameraParams) -> None:
        self.camera = camera
        w, h = camera.width, camera.height
        self.f = (w / 2) / math.tan(math.radians(camera.hfov_deg) / 2)
        self.cx, self.cy = (w - 1) / 2, (h - 1) / 2
        self.pitch = math.radians(camera.pitch_deg)
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        # camera-frame rays of every pixel, (3, H*W)
        self._rays = np.stack([(u - self.cx) / self.f, (v - self.cy) / self.f, np.ones_like(u)]).reshape(
            3, -1
        )
        self._r0 = _rotation(0.0, self.pitch)
        self._c0 = np.array([camera.forward_m, 0.0, camera.height_m])

    def source_pixels(self, lateral_m: float, yaw_rad: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For each pixel of the displaced view: (map_x, map_y) in the recorded frame, float32
        (H, W), and whether it is covered, bool (H, W)."""
        cam = self.camera
        r1 = _rotation(yaw_rad, self.pitch)
        c1 = np.array(
            [cam.forward_m * math.cos(yaw_rad), lateral_m + cam.forward_m * math.sin(yaw_rad), cam.height_m]
        )
        dirs = r1.T @ self._rays  # world directions of the displaced camera's rays
        ground = dirs[2] < -1e-9
        lam = np.where(ground, -cam.height_m / np.where(ground, dirs[2], -1.0), 0.0)
        # ground rays: the point they hit, relative to the recorded camera; sky rays: a direction
        rel = np.where(ground, c1[:, None] + lam * dirs - self._c0[:, None], dirs)
        p = self._r0 @ rel
        front = p[2] > 1e-9
        z = np.where(front, p[2], 1.0)
        mx = self.f * p[0] / z + self.cx
        my = self.f * p[1] / z + self.cy
        inside = front & (mx >= 0) & (mx <= cam.width - 1) & (my >= 0) & (my <= cam.height - 1)
        shape = (cam.height, cam.width)
        mx = np.where(front, mx, -1.0)
        my = np.where(front, my, -1.0)
        return (
            mx.reshape(shape).astype(np.float32),
            my.reshape(shape).astype(np.float32),
            inside.reshape(shape),
        )

    def render(self, frame: np.ndarray, lateral_m: float, yaw_rad: float) -> tuple[np.ndarray, float]:
        """The view at (``lateral_m``, ``yaw_rad``) from the recorded ``frame`` (H, W, 3) uint8,
        and the share of its pixels that the frame does not cover (filled by edge replication)."""
        if frame.shape[:2] != (self.camera.height, self.camera.width):
            raise ValueError(
                f"frame is {frame.shape[1]}x{frame.shape[0]}, "
                f"the camera {self.camera.width}x{self.camera.height}"
            )
        if lateral_m == 0.0 and yaw_rad == 0.0:
            return frame.copy(), 0.0
        mx, my, inside = self.source_pixels(lateral_m, yaw_rad)
        out = cv2.remap(frame, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return out, float(1.0 - inside.mean())


@dataclass
class ReplayResult:
    """One policy on one recorded drive."""

    frames: int
    elapsed_s: float
    distance_m: float
    interventions: int
    mean_abs_offset_m: float
    max_abs_offset_m: float
    uncovered_share: float
    """Mean share of the synthesized views' pixels that the recorded frames did not cover."""
    offset_m: list[float] = field(default_factory=list, repr=False)
    """Per step: the lateral offset from the recorded path before any intervention (m)."""
    steering: list[float] = field(default_factory=list, repr=False)
    """Per step: the policy's command (normalized θ)."""

    @property
    def autonomy(self) -> float:
        """DAVE-2's autonomy in percent: 1 - interventions * 6 s / elapsed s (floored at 0)."""
        if self.elapsed_s <= 0:
            return 100.0
        return max(0.0, 100.0 * (1.0 - self.interventions * INTERVENTION_PENALTY_S / self.elapsed_s))

    @property
    def interventions_per_km(self) -> float:
        return self.interventions / (self.distance_m / 1000.0) if self.distance_m > 0 else 0.0

    def summary(self) -> dict[str, Any]:
        d = {k: v for k, v in asdict(self).items() if k not in ("offset_m", "steering")}
        return {**d, "autonomy_pct": self.autonomy, "interventions_per_km": self.interventions_per_km}


def pool(results: list[ReplayResult]) -> dict[str, float]:
    """Autonomy and the rest over several drives, weighted by their time and distance."""
    elapsed = sum(r.elapsed_s for r in results)
    dist = sum(r.distance_m for r in results)
    n = sum(r.interventions for r in results)
    frames = sum(r.frames for r in results)
    return {
        "drives": len(results),
        "elapsed_s": elapsed,
        "distance_m": dist,
        "interventions": n,
        "autonomy_pct": max(0.0, 100.0 * (1.0 - n * INTERVENTION_PENALTY_S / elapsed))
        if elapsed > 0
        else 100.0,
        "interventions_per_km": n / (dist / 1000.0) if dist > 0 else 0.0,
        "mean_abs_offset_m": sum(r.mean_abs_offset_m * r.frames for r in results) / max(frames, 1),
        "uncovered_share": sum(r.uncovered_share * r.frames for r in results) / max(frames, 1),
    }


@dataclass(frozen=True)
class RecordedDrive:
    """What a replay needs of a drive: ``frames`` (N, H, W, 3) uint8, the recorded steering
    ``theta`` (normalized), ``speed`` (m/s) and times ``t`` (s), each of length N."""

    frames: np.ndarray
    theta: np.ndarray
    speed: np.ndarray
    t: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.frames)
        if not (len(self.theta) == len(self.speed) == len(self.t) == n):
            raise ValueError(f"frames, theta, speed and t must have one row per frame ({n})")
        if n < 2:
            raise ValueError("a replay needs at least two frames")
        bad = np.flatnonzero(np.diff(self.t) <= 0)
        if len(bad):
            raise ValueError(f"t must increase: row {bad[0] + 1} is not after row {bad[0]}")


@dataclass
class _Car:
    """A replayed car's state relative to its recorded path."""

    d: float = 0.0
    psi: float = 0.0
    applied: float = 0.0
    interventions: int = 0
    distance: float = 0.0
    offsets: list[float] = field(default_factory=list)
    commands: list[float] = field(default_factory=list)
    uncovered: list[float] = field(default_factory=list)

    def step(self, cmd: float, theta_path: float, v: float, dt: float, vehicle: VehicleParams) -> None:
        """Steer toward ``cmd`` for ``dt`` at speed ``v`` while the path turns by ``theta_path``:
        the Frenet frame of the recorded path, in a few sub-steps."""
        self.commands.append(cmd)
        self.applied = limit_steering(self.applied, cmd, vehicle, dt)
        k_car, k_path = vehicle.curvature(self.applied), vehicle.curvature(theta_path)
        sub = 4
        h = dt / sub
        for _ in range(sub):
            s_dot = v * math.cos(self.psi) / max(1e-6, 1.0 - k_path * self.d)
            self.d += v * math.sin(self.psi) * h
            self.psi += (v * k_car - k_path * s_dot) * h
        self.distance += v * dt
        self.offsets.append(self.d)


def replay(
    steer_batch: Callable[[np.ndarray], np.ndarray],
    drives: list[RecordedDrive],
    *,
    camera: CameraParams,
    vehicle: VehicleParams | None = None,
    bound_m: float = INTERVENTION_BOUND_M,
) -> list[ReplayResult]:
    """Drive a policy along each recorded drive. The drives go side by side, so each step is
    one batched forward pass: ``steer_batch`` takes (B, H, W, 3) uint8 views and returns (B,)
    normalized θ (``backseat.policy.Policy.steer_batch``)."""
    vehicle = vehicle or VehicleParams()
    synth = ViewSynthesizer(camera)
    cars = [_Car(applied=float(dr.theta[0])) for dr in drives]
    for i in range(max(len(dr.frames) for dr in drives) - 1):
        live = [k for k, dr in enumerate(drives) if i < len(dr.frames) - 1]
        views = []
        for k in live:
            view, miss = synth.render(drives[k].frames[i], cars[k].d, cars[k].psi)
            cars[k].uncovered.append(miss)
            views.append(view)
        cmds = np.asarray(steer_batch(np.stack(views)), dtype=np.float64).reshape(-1)
        for k, cmd in zip(live, cmds, strict=True):
            dr, car = drives[k], cars[k]
            car.step(
                float(cmd), float(dr.theta[i]), float(dr.speed[i]), float(dr.t[i + 1] - dr.t[i]), vehicle
            )
            if abs(car.d) > bound_m:
                car.interventions += 1
                car.d = car.psi = 0.0
                car.applied = float(dr.theta[i + 1])
    out = []
    for dr, car in zip(drives, cars, strict=True):
        absd = np.abs(np.asarray(car.offsets))
        out.append(
            ReplayResult(
                frames=len(dr.frames) - 1,
                elapsed_s=float(dr.t[-1] - dr.t[0]),
                distance_m=car.distance,
                interventions=car.interventions,
                mean_abs_offset_m=float(np.minimum(absd, bound_m).mean()),
                max_abs_offset_m=float(absd.max()),
                uncovered_share=float(np.mean(car.uncovered)),
                offset_m=[round(x, 4) for x in car.offsets],
                steering=[round(x, 5) for x in car.commands],
            )
        )
    return out
