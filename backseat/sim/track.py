"""Closed tracks: geometry, projection onto the centreline, the exact off-road test and a
procedural generator whose difficulty is stated as corner radii.

A track is a closed centreline polyline (about 0.5 m between vertices) and a road
half-width. **The road is the set of points within ``half_width`` of the centreline
polyline** (its Minkowski sum with a disc); a wheel is on the road exactly when its
distance to the polyline is at most ``half_width``. The top-down map draws the road
the same way (a thick polyline with round joins), so what the camera shows and what
the off-road test decides agree.

Lateral offsets are signed **positive to the right** of the driving direction (so a
positive offset is corrected by steering left, θ < 0).

Difficulty is explicit: a :class:`Difficulty` draws, per track, the radius of its
tightest corner as a multiple of the car's minimum turning radius
(``wheelbase / tan(theta_max)``), and the shape's number of harmonics (how many
corners a lap has). :meth:`Track.corner_radius_ratios` reports the resulting
distribution of corner radii.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from backseat.sim.dynamics import VehicleParams

LANE_WIDTH_M = 3.5
"""Width of one lane; the road has two, so the default half-width is one lane plus the
width of the edge line."""
EDGE_LINE_M = 0.2
"""Painted edge line inside the road edge."""
SHOULDER_M = 1.0
"""Gravel shoulder outside the road edge (off the road for the four-wheel test)."""
VERTEX_SPACING_M = 0.5
"""Distance between centreline vertices after resampling."""


@dataclass(frozen=True)
class Difficulty:
    """How hard a procedural track is, as corner radii relative to the minimum turning radius."""

    corner_radius_ratio: tuple[float, float]
    """The tightest corner's radius / the car's minimum turning radius, drawn uniformly."""
    harmonics: int
    """Highest Fourier harmonic of the loop's shape: more harmonics, more corners per lap."""
    size_m: tuple[float, float] = (60.0, 100.0)
    """Mean radius of the loop, drawn uniformly (sets the lap length, ~2π times this)."""


PRESETS: dict[str, Difficulty] = {
    "easy": Difficulty(corner_radius_ratio=(12.0, 20.0), harmonics=3),
    "paper-like": Difficulty(corner_radius_ratio=(6.0, 10.0), harmonics=5),
    "hard": Difficulty(corner_radius_ratio=(3.0, 5.0), harmonics=7),
}
"""Named difficulties. With the default car (θ_max 50°, wheelbase 2.6 m, minimum turning
radius 2.18 m) the tightest corners are 26–44 m (easy), 13–22 m (paper-like) and
6.5–11 m (hard)."""


@dataclass
class Projection:
    """Where points lie relative to the track (one entry per query point)."""

    index: np.ndarray
    """Index of the nearest centreline segment."""
    s: np.ndarray
    """Arc length along the centreline of the nearest point, in [0, length)."""
    lateral: np.ndarray
    """Signed distance to the centreline, positive to the right of the driving direction."""


@dataclass
class Track:
    """A closed track: centreline vertices (not repeating the first) and a road half-width."""

    centre: np.ndarray
    half_width: float = LANE_WIDTH_M + EDGE_LINE_M
    name: str = "custom"
    seed: int | None = None
    lane_width: float = LANE_WIDTH_M
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.centre = np.ascontiguousarray(self.centre, dtype=np.float64).reshape(-1, 2)
        if len(self.centre) < 8:
            raise ValueError(f"track {self.name!r}: needs at least 8 centreline vertices")
        self.seg = np.roll(self.centre, -1, axis=0) - self.centre
        self.seg_len = np.hypot(self.seg[:, 0], self.seg[:, 1])
        if np.any(self.seg_len <= 1e-9):
            raise ValueError(f"track {self.name!r}: repeated centreline vertex")
        self.seg_len2 = self.seg_len**2
        # contiguous columns: project() runs on every step, and slices of these are views
        self._cx, self._cy = self.centre[:, 0].copy(), self.centre[:, 1].copy()
        self._dx, self._dy = self.seg[:, 0].copy(), self.seg[:, 1].copy()
        self.s = np.concatenate([[0.0], np.cumsum(self.seg_len)[:-1]])
        self.length = float(self.seg_len.sum())
        self.tangent = self.seg / self.seg_len[:, None]
        self.heading = np.arctan2(self.tangent[:, 1], self.tangent[:, 0])
        # curvature at vertex i: turning angle from segment i-1 to i over the mean length
        turn = np.angle(np.exp(1j * (self.heading - np.roll(self.heading, 1))))
        self.curvature = turn / (0.5 * (self.seg_len + np.roll(self.seg_len, 1)))

    # ---- geometry -----------------------------------------------------------------------
    def point_at(self, s: float, lateral: float = 0.0) -> tuple[float, float, float]:
        """World (x, y, heading) at arc length ``s`` and ``lateral`` metres right of centre."""
        s = s % self.length
        i = int(np.searchsorted(self.s, s, side="right") - 1)
        u = (s - self.s[i]) / self.seg_len[i]
        x, y = self.centre[i] + u * self.seg[i]
        tx, ty = self.tangent[i]
        return float(x + lateral * ty), float(y - lateral * tx), float(self.heading[i])

    def offset_polyline(self, lateral: float) -> np.ndarray:
        """The centreline shifted ``lateral`` metres to the right (vertex normals)."""
        t = self.tangent + np.roll(self.tangent, 1, axis=0)
        t /= np.maximum(np.hypot(t[:, 0], t[:, 1]), 1e-12)[:, None]
        cos_half = np.sum(t * self.tangent, axis=1)
        scale = lateral / np.maximum(cos_half, 0.2)
        return self.centre + np.stack([t[:, 1], -t[:, 0]], axis=1) * scale[:, None]

    def corner_radius_ratios(self, params: VehicleParams | None = None, smooth_m: float = 5.0) -> np.ndarray:
        """Radius of curvature along the track (every vertex, curvature smoothed over
        ``smooth_m``) divided by the car's minimum turning radius."""
        params = params or VehicleParams()
        k = max(1, int(round(smooth_m / VERTEX_SPACING_M)))
        kernel = np.ones(k) / k
        curv = np.convolve(
            np.concatenate([self.curvature[-k:], self.curvature, self.curvature[:k]]), kernel, mode="same"
        )[k:-k]
        return 1.0 / np.maximum(np.abs(curv), 1e-9) / params.min_turn_radius_m

    def bounds(self, margin: float = 0.0) -> tuple[float, float, float, float]:
        lo = self.centre.min(axis=0) - self.half_width - margin
        hi = self.centre.max(axis=0) + self.half_width + margin
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    # ---- projection and the off-road test --------------------------------------------
    def project(self, xy: np.ndarray, hint: int | None = None, window: int = 48) -> Projection:
        """Nearest point of the centreline polyline for each of the (M, 2) points ``xy``.

        With ``hint`` (a segment index near the points) only ``window`` segments either side
        are searched, which is exact as long as the points are within that many vertices of
        the hint and the track never comes back within a road width of itself (procedural
        tracks are generated so; see :func:`min_separation`). Without it, all segments are.
        """
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        n = len(self.centre)
        if hint is None or 2 * window + 1 >= n:
            lo, hi = 0, n
        else:
            lo, hi = hint - window, hint + window + 1
        # a window that does not wrap round is a slice (views, no copies)
        win: slice | np.ndarray = slice(lo, hi) if lo >= 0 and hi <= n else np.arange(lo, hi) % n
        cx, cy, dx, dy, len2 = self._cx[win], self._cy[win], self._dx[win], self._dy[win], self.seg_len2[win]
        qx = xy[:, 0:1] - cx
        qy = xy[:, 1:2] - cy
        u = (qx * dx + qy * dy) / len2
        np.minimum(np.maximum(u, 0.0, out=u), 1.0, out=u)
        rx = qx - u * dx
        ry = qy - u * dy
        d2 = rx * rx + ry * ry
        k = np.argmin(d2, axis=1)
        rows = np.arange(len(xy))
        seg_i = lo + k if isinstance(win, slice) else win[k]
        cross = dx[k] * qy[rows, k] - dy[k] * qx[rows, k]
        lateral = -np.sign(cross) * np.sqrt(d2[rows, k])
        s = (self.s[seg_i] + u[rows, k] * self.seg_len[seg_i]) % self.length
        return Projection(index=seg_i, s=s, lateral=lateral)

    def on_road(self, xy: np.ndarray, hint: int | None = None) -> np.ndarray:
        """Boolean per point: within ``half_width`` of the centreline (the road)."""
        return np.abs(self.project(xy, hint).lateral) <= self.half_width

    def ds(self, s_from: float, s_to: float) -> float:
        """Signed progress from ``s_from`` to ``s_to`` along the loop (shortest way round)."""
        d = (s_to - s_from) % self.length
        return d - self.length if d > self.length / 2 else d


# ---- procedural generation ----------------------------------------------------------------
def _polar_curvature(
    phi: np.ndarray, amps: np.ndarray, phases: np.ndarray, ks: np.ndarray, lam: float, r0: float
) -> tuple[np.ndarray, np.ndarray]:
    arg = ks[:, None] * phi[None, :] + phases[:, None]
    a = (lam * amps)[:, None]
    r = r0 * (1.0 + np.sum(a * np.cos(arg), axis=0))
    dr = r0 * np.sum(-a * ks[:, None] * np.sin(arg), axis=0)
    ddr = r0 * np.sum(-a * ks[:, None] ** 2 * np.cos(arg), axis=0)
    kappa = (r * r + 2 * dr * dr - r * ddr) / np.power(r * r + dr * dr, 1.5)
    return r, kappa


def resample_closed(points: np.ndarray, spacing: float = VERTEX_SPACING_M) -> np.ndarray:
    """Resample a closed polyline to (nearly) uniform ``spacing`` by arc length."""
    closed = np.vstack([points, points[:1]])
    seg = np.hypot(*np.diff(closed, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(8, int(round(cum[-1] / spacing)))
    s_new = np.linspace(0.0, cum[-1], n, endpoint=False)
    return np.stack([np.interp(s_new, cum, closed[:, 0]), np.interp(s_new, cum, closed[:, 1])], 1)


def min_separation(track: Track, step: int = 4) -> float:
    """Smallest distance between two parts of the centreline that are more than a half-turn
    around a circle of radius ``half_width + SHOULDER_M + 2`` apart along the track; the road
    never overlaps itself when this exceeds twice that radius."""
    r_sep = track.half_width + SHOULDER_M + 2.0
    p = track.centre[::step]
    s = track.s[::step]
    arc = np.abs(s[:, None] - s[None, :])
    arc = np.minimum(arc, track.length - arc)
    dist = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
    far = arc > math.pi * r_sep
    return float(dist[far].min()) if np.any(far) else math.inf


def generate_track(
    seed: int,
    difficulty: str | Difficulty = "easy",
    *,
    vehicle: VehicleParams | None = None,
    half_width: float = LANE_WIDTH_M + EDGE_LINE_M,
) -> Track:
    """A smooth closed loop from ``seed``: a star-shaped curve r(φ) = R0 (1 + λ Σ a_k cos(kφ + p_k))
    whose harmonic strength λ is found by bisection so that its tightest corner has exactly the
    radius drawn from ``difficulty``. Deterministic for a seed (its own generator, independent of
    any environment's ``np_random``)."""
    name = difficulty if isinstance(difficulty, str) else "custom"
    if isinstance(difficulty, str):
        if difficulty not in PRESETS:
            raise ValueError(f"difficulty {difficulty!r} is not one of {sorted(PRESETS)}")
        difficulty = PRESETS[difficulty]
    vehicle = vehicle or VehicleParams()
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x7EAC]))
    phi = np.linspace(0.0, 2 * math.pi, 4096, endpoint=False)
    ks = np.arange(2, max(2, difficulty.harmonics) + 1, dtype=np.float64)
    for _attempt in range(200):
        ratio = rng.uniform(*difficulty.corner_radius_ratio)
        target = ratio * vehicle.min_turn_radius_m
        r0 = max(rng.uniform(*difficulty.size_m), 2.5 * target)
        amps = rng.uniform(0.2, 1.0, size=len(ks)) / np.sqrt(ks)
        phases = rng.uniform(0.0, 2 * math.pi, size=len(ks))
        # largest λ that keeps r comfortably positive
        lam_hi = 0.7 / amps.sum()
        r, kappa = _polar_curvature(phi, amps, phases, ks, lam_hi, r0)
        if 1.0 / np.abs(kappa).max() > target:
            continue  # this shape cannot get that tight; draw another
        lam_lo = 0.0
        for _ in range(40):
            lam = 0.5 * (lam_lo + lam_hi)
            _, kappa = _polar_curvature(phi, amps, phases, ks, lam, r0)
            if 1.0 / np.abs(kappa).max() > target:
                lam_lo = lam
            else:
                lam_hi = lam
        r, _ = _polar_curvature(phi, amps, phases, ks, lam_lo, r0)
        pts = np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)
        if rng.random() < 0.5:
            pts = pts[::-1]  # drive clockwise
        track = Track(
            resample_closed(pts),
            half_width=half_width,
            name=name,
            seed=int(seed),
            meta={"corner_radius_ratio": float(ratio), "mean_radius_m": float(r0)},
        )
        if min_separation(track) > 2 * (half_width + SHOULDER_M + 2.0):
            return track
    raise RuntimeError(f"could not generate a {name} track for seed {seed}")
