"""Top-down road map and the front camera rendered from it.

The road is drawn once per track into a top-down RGB image (grass, gravel shoulder,
asphalt, solid edge lines, dashed centre line). Every frame, the camera's view of
the ground plane is a projective image of that map, so one ``cv2.warpPerspective``
with the ground-plane homography ``K [r1 r2 t] A`` renders it (``A``: map pixel to
world metres; ``[r1 r2 t]``: ground plane to camera; ``K``: intrinsics). Rows above
the horizon are sky, and a distance fog blends the far ground into the horizon colour,
which also hides the aliasing of far-away lines. ``supersample=2`` renders at twice the
size and area-averages down, against shimmering distant dashes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from backseat.sim.track import EDGE_LINE_M, SHOULDER_M, Track

# colours, RGB
GRASS = (68, 118, 52)
SHOULDER = (132, 120, 98)
ASPHALT = (72, 72, 78)
PAINT = (232, 232, 226)
SKY_TOP = (88, 140, 212)
HORIZON = (196, 208, 222)

DASH_M = 3.0
"""Length of a centre-line dash."""
GAP_M = 6.0
"""Gap between centre-line dashes."""
CENTRE_LINE_M = 0.15
"""Width of the dashed centre line."""
PIXELS_PER_M = 8.0
"""Resolution of the top-down map (lowered automatically for very large tracks)."""
MAX_MAP_PX = 4096


def _texture(
    rng: np.random.Generator, shape: tuple[int, int], base: tuple[int, int, int], amp: float
) -> np.ndarray:
    """A tile of smooth colour noise around ``base`` (so the ground has visible motion cues)."""
    small = rng.normal(0.0, 1.0, size=(shape[0] // 4 + 1, shape[1] // 4 + 1)).astype(np.float32)
    tile: np.ndarray = cv2.GaussianBlur(
        cv2.resize(small, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR), (0, 0), 1.2
    )
    out = np.asarray(base, np.float32)[None, None, :] * (1.0 + amp * tile[..., None])
    return np.clip(out, 0, 255).astype(np.uint8)


class RoadMap:
    """The track drawn top-down; ``px_from_world`` / ``world_from_px`` are 3x3 homogeneous maps."""

    def __init__(
        self, track: Track, *, pixels_per_m: float = PIXELS_PER_M, seed: int = 0, margin_m: float = 40.0
    ) -> None:
        self.track = track
        x0, y0, x1, y1 = track.bounds(margin=margin_m)
        ppm = min(pixels_per_m, MAX_MAP_PX / max(x1 - x0, y1 - y0))
        self.pixels_per_m = ppm
        w, h = int(math.ceil((x1 - x0) * ppm)), int(math.ceil((y1 - y0) * ppm))
        # image row 0 is the top (largest y)
        self.px_from_world = np.array([[ppm, 0, -x0 * ppm], [0, -ppm, y1 * ppm], [0, 0, 1]])
        self.world_from_px = np.linalg.inv(self.px_from_world)
        rng = np.random.default_rng(seed)
        tile = _texture(rng, (256, 256), GRASS, 0.10)
        img = np.tile(tile, (h // 256 + 1, w // 256 + 1, 1))[:h, :w].copy()
        asphalt = _texture(rng, (256, 256), ASPHALT, 0.04)
        road = np.tile(asphalt, (h // 256 + 1, w // 256 + 1, 1))[:h, :w]
        mask = np.zeros((h, w), np.uint8)
        self._polyline(mask, track.centre, 2 * (track.half_width + SHOULDER_M), 255)
        img[mask > 0] = SHOULDER
        mask[:] = 0
        self._polyline(mask, track.centre, 2 * track.half_width, 255)
        img[mask > 0] = road[mask > 0]
        for side in (-1.0, 1.0):
            edge = track.offset_polyline(side * (track.half_width - EDGE_LINE_M / 2 - 0.05))
            self._polyline(img, edge, EDGE_LINE_M, PAINT)
        self._dashes(img, track)
        self.image = img
        self.ground_colour = GRASS

    def _to_px(self, pts: np.ndarray) -> np.ndarray:
        homog = np.c_[pts, np.ones(len(pts))] @ self.px_from_world.T
        return np.round(homog[:, :2] * 8).astype(np.int32)  # 3 fractional bits

    def _polyline(
        self, img: np.ndarray, pts: np.ndarray, width_m: float, colour, closed: bool = True
    ) -> None:
        thickness = max(1, int(round(width_m * self.pixels_per_m)))
        cv2.polylines(img, [self._to_px(pts)], closed, colour, thickness, cv2.LINE_AA, shift=3)

    def _dashes(self, img: np.ndarray, track: Track) -> None:
        period = DASH_M + GAP_M
        n = int(track.length // period)
        step = track.length / max(n, 1)  # whole number of dashes per lap
        for i in range(n):
            s = np.linspace(i * step, i * step + DASH_M, 4)
            pts = np.array([track.point_at(si)[:2] for si in s])
            self._polyline(img, pts, CENTRE_LINE_M, PAINT, closed=False)


@dataclass(frozen=True)
class CameraParams:
    """A front camera on the car's centreline."""

    width: int = 160
    height: int = 120
    hfov_deg: float = 70.0
    """Horizontal field of view."""
    height_m: float = 1.3
    """Camera height above the road."""
    pitch_deg: float = 6.0
    """Downward tilt of the optical axis."""
    forward_m: float = 1.2
    """Camera position ahead of the rear axle (the car's reference point)."""
    supersample: int = 1
    """Render at this many times the size and area-average down (2 against shimmering)."""
    fog_m: float = 120.0
    """Distance at which the ground has faded 63 % into the horizon colour."""


class Camera:
    """Renders (height, width, 3) uint8 RGB front views of a :class:`RoadMap`."""

    def __init__(self, roadmap: RoadMap, params: CameraParams | None = None) -> None:
        self.roadmap = roadmap
        self.params = p = params or CameraParams()
        ss = max(1, int(p.supersample))
        self.w, self.h = p.width * ss, p.height * ss
        self.f = (self.w / 2) / math.tan(math.radians(p.hfov_deg) / 2)
        self.cx, self.cy = (self.w - 1) / 2, (self.h - 1) / 2
        self.pitch = math.radians(p.pitch_deg)
        horizon = self.cy - self.f * math.tan(self.pitch)
        v0 = int(math.floor(horizon)) + 1
        if v0 - horizon < 0.25:
            v0 += 1
        self.v0 = min(max(v0, 0), self.h)
        rows = np.arange(self.v0, self.h, dtype=np.float64)
        depression = self.pitch + np.arctan((rows - self.cy) / self.f)
        dist = p.height_m / np.tan(np.maximum(depression, 1e-6))
        w_ground = np.exp(-dist / p.fog_m).astype(np.float32)
        self._w_ground = np.repeat(w_ground[:, None], self.w, axis=1)
        self._w_fog = 1.0 - self._w_ground
        self._fog = np.empty((self.h - self.v0, self.w, 3), np.uint8)
        self._fog[:] = HORIZON
        t = np.linspace(0.0, 1.0, max(self.v0, 1))[:, None]
        sky = (1 - t) * np.asarray(SKY_TOP, float) + t * np.asarray(HORIZON, float)
        self._sky = np.repeat(sky[: self.v0, None, :], self.w, axis=1).astype(np.uint8)
        self._k = np.array([[self.f, 0, self.cx], [0, self.f, self.cy - self.v0], [0, 0, 1]])
        self._out = np.empty((self.h, self.w, 3), np.uint8)
        self._out[: self.v0] = self._sky

    def homography(self, x: float, y: float, yaw: float) -> np.ndarray:
        """Map pixel -> ground-part image pixel for a car whose rear axle is at (x, y, yaw)."""
        p = self.params
        c, s = math.cos(yaw), math.sin(yaw)
        cp, sp = math.cos(self.pitch), math.sin(self.pitch)
        # rows: the camera's right, down and forward axes in world coordinates (forward is the
        # car's heading tilted down by the pitch); built from floats, as this runs every frame
        rot = np.array([[s, -c, 0.0], [-sp * c, -sp * s, -cp], [cp * c, cp * s, -sp]])
        centre = np.array([x + p.forward_m * c, y + p.forward_m * s, p.height_m])
        ground_to_cam = rot.copy()  # [r1 r2 t]: the ground plane to camera coordinates
        ground_to_cam[:, 2] = -rot @ centre
        return self._k @ ground_to_cam @ self.roadmap.world_from_px

    def render(self, x: float, y: float, yaw: float) -> np.ndarray:
        """A new (height, width, 3) uint8 RGB frame."""
        ground = cv2.warpPerspective(
            self.roadmap.image,
            self.homography(x, y, yaw),
            (self.w, self.h - self.v0),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=self.roadmap.ground_colour,
        )
        self._out[self.v0 :] = cv2.blendLinear(ground, self._fog, self._w_ground, self._w_fog)
        if self.params.supersample > 1:
            return cv2.resize(
                self._out, (self.params.width, self.params.height), interpolation=cv2.INTER_AREA
            )
        return self._out.copy()


def topdown(
    roadmap: RoadMap, x: float, y: float, yaw: float, *, size_px: int = 400, span_m: float = 80.0
) -> np.ndarray:
    """A north-up top-down crop of the map centred on the car, with the car drawn in red."""
    ppm = size_px / span_m
    scale = ppm / roadmap.pixels_per_m
    cx, cy, _ = roadmap.px_from_world @ np.array([x, y, 1.0])
    m = np.array([[scale, 0, size_px / 2 - scale * cx], [0, scale, size_px / 2 - scale * cy]])
    img = cv2.warpAffine(
        roadmap.image, m, (size_px, size_px), flags=cv2.INTER_AREA, borderValue=roadmap.ground_colour
    )
    c, s = math.cos(yaw), math.sin(yaw)
    body = np.array([[-1.0, -0.9], [3.6, -0.9], [3.6, 0.9], [-1.0, 0.9]])
    world = np.stack([x + body[:, 0] * c - body[:, 1] * s, y + body[:, 0] * s + body[:, 1] * c], 1)
    px = (world - [x, y]) * [ppm, -ppm] + size_px / 2
    cv2.fillConvexPoly(img, np.round(px * 8).astype(np.int32), (220, 30, 30), cv2.LINE_AA, 3)
    return img
