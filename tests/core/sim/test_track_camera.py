"""Procedural tracks (difficulty as corner radii) and the front camera."""

from __future__ import annotations

import numpy as np
import pytest

from backseat.sim.camera import Camera, CameraParams, RoadMap
from backseat.sim.dynamics import VehicleParams
from backseat.sim.track import PRESETS, generate_track, min_separation


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_tightest_corner_matches_the_difficulty(preset):
    lo, hi = PRESETS[preset].corner_radius_ratio
    for seed in (0, 1):
        track = generate_track(seed, preset)
        # raw vertex curvature, no smoothing: the tightest corner as generated
        ratio = track.corner_radius_ratios(smooth_m=0.5).min()
        assert lo * 0.97 <= ratio <= hi * 1.05, (seed, ratio)
        assert min_separation(track) > 2 * track.half_width
        assert np.allclose(np.diff(track.s), 0.5, atol=0.05)


def test_harder_presets_have_tighter_corners():
    med = {
        p: np.median([generate_track(s, p).corner_radius_ratios().min() for s in range(3)]) for p in PRESETS
    }
    assert med["hard"] < med["paper-like"] < med["easy"]


def test_same_seed_same_track_other_seed_other_track():
    a, b, c = generate_track(5, "easy"), generate_track(5, "easy"), generate_track(6, "easy")
    assert np.array_equal(a.centre, b.centre)
    assert a.length != c.length


def test_lateral_offsets_are_positive_to_the_right():
    track = generate_track(0, "paper-like")
    for s, lat in [(10.0, 2.0), (200.0, -1.5), (333.0, 3.0)]:
        x, y, h = track.point_at(s, lat)
        p = track.project(np.array([[x, y]]))
        assert p.lateral[0] == pytest.approx(lat, abs=1e-3)
        assert p.s[0] == pytest.approx(s, abs=0.05)
        # right of the direction of travel is clockwise from the heading
        x0, y0, _ = track.point_at(s, 0.0)
        cross = np.cos(h) * (y - y0) - np.sin(h) * (x - x0)
        assert np.sign(cross) == -np.sign(lat)


def test_front_camera_looks_like_a_road_from_the_drivers_seat():
    track = generate_track(0, "easy")
    cam = Camera(RoadMap(track), CameraParams())
    x, y, h = track.point_at(50.0, 0.0)
    img = cam.render(x, y, h)
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    top = img[:20].reshape(-1, 3).mean(0)
    assert top[2] > top[0] + 40  # blue sky
    road = img[-15:, 55:105].reshape(-1, 3).astype(float)
    grey = road[np.abs(road[:, 0] - road[:, 2]) < 20]
    assert len(grey) > 0.5 * len(road)  # asphalt (and paint) straight ahead
    # off the road to the side there is grass: much greener than red or blue
    x, y, h = track.point_at(50.0, track.half_width + 12.0)
    side = cam.render(x, y, h)[-20:].reshape(-1, 3).astype(float).mean(0)
    assert side[1] > side[0] + 20 and side[1] > side[2] + 20


def test_camera_sees_the_car_drift_and_supersampling_keeps_the_size():
    track = generate_track(0, "easy")
    rm = RoadMap(track)
    cam2 = Camera(rm, CameraParams(supersample=2))
    x, y, h = track.point_at(50.0, 0.0)
    assert cam2.render(x, y, h).shape == (120, 160, 3)
    cam = Camera(rm)
    x2, y2, h2 = track.point_at(50.0, 1.5)
    assert np.abs(cam.render(x, y, h).astype(int) - cam.render(x2, y2, h2).astype(int)).mean() > 5


def test_min_turning_radius_of_the_default_car():
    assert VehicleParams().min_turn_radius_m == pytest.approx(2.6 / np.tan(np.radians(50)))
