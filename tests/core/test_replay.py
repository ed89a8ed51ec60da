"""Replay evaluation on recorded drives (backseat/replay.py): the synthesized view against the
simulator's true render, and the closed loop against cases whose answer is known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from backseat.replay import RecordedDrive, ViewSynthesizer, pool, replay
from backseat.sim.camera import CameraParams
from backseat.sim.dynamics import VehicleParams
from backseat.sim.env import LaneFollowEnv

# not the training default (70°, 1.3 m, 6°): the synthesis must read the geometry it is given
WIDE = CameraParams(hfov_deg=90.0, height_m=1.0, pitch_deg=10.0)


def _psnr(a: np.ndarray, b: np.ndarray, rows: slice) -> float:
    err = float(((a[rows].astype(float) - b[rows].astype(float)) ** 2).mean())
    return 10 * math.log10(255.0**2 / err)


@pytest.mark.parametrize("camera", [CameraParams(), WIDE], ids=["default", "wide-low"])
@pytest.mark.parametrize(("lateral", "heading_deg"), [(0.5, 0.0), (-1.0, 0.0), (0.0, 5.0), (0.0, -10.0)])
def test_synthesized_view_is_close_to_the_true_render(camera, lateral, heading_deg):
    env = LaneFollowEnv(track="paper-like", track_seed=1_500_000, split="eval", camera=camera)
    _, info = env.reset(seed=3)
    x, y, yaw = info["x"], info["y"], info["yaw"]
    recorded = env.render_pose(x, y, yaw)
    psi = math.radians(heading_deg)
    truth = env.render_pose(x - lateral * math.sin(yaw), y + lateral * math.cos(yaw), yaw + psi)
    synth = ViewSynthesizer(camera)
    view, uncovered = synth.render(recorded, lateral, psi)
    road = slice(int(synth.cy - synth.f * math.tan(synth.pitch)) + 3, None)
    # the recorded frame as it is differs from the truth by the shift; the synthesis removes most
    assert _psnr(view, truth, road) > _psnr(recorded, truth, road) + 5.0
    assert _psnr(view, truth, road) > 22.0
    assert 0.0 < uncovered < 0.35


def test_no_shift_is_the_recorded_frame_and_fully_covered():
    frame = np.random.default_rng(0).integers(0, 255, (120, 160, 3), dtype=np.uint8)
    view, uncovered = ViewSynthesizer(CameraParams()).render(frame, 0.0, 0.0)
    assert np.array_equal(view, frame) and uncovered == 0.0


def test_a_frame_of_another_size_is_refused():
    with pytest.raises(ValueError, match="frame is 320x160, the camera 160x120"):
        ViewSynthesizer(CameraParams()).render(np.zeros((160, 320, 3), np.uint8), 0.1, 0.0)


def _drive(theta: np.ndarray, seconds: float = 20.0, fps: float = 20.0) -> RecordedDrive:
    n = int(seconds * fps)
    frames = np.full((n, 120, 160, 3), 90, np.uint8)
    return RecordedDrive(frames, np.resize(theta, n), np.full(n, 10.0), np.arange(n) / fps)


class Replayer:
    """Steers each drive by a rule of its step index (the view is not needed for these cases)."""

    def __init__(self, rule):
        self.rule, self.i = rule, 0

    def __call__(self, views: np.ndarray) -> np.ndarray:
        out = np.array([self.rule(self.i, k) for k in range(len(views))])
        self.i += 1
        return out


def test_steering_as_recorded_stays_on_the_path():
    curvy = 0.05 * np.sin(np.arange(400) / 30.0)
    drive = _drive(curvy)
    (res,) = replay(Replayer(lambda i, k: drive.theta[i]), [drive], camera=CameraParams())
    assert res.interventions == 0
    assert res.max_abs_offset_m < 0.05
    assert res.autonomy == 100.0


def test_steering_right_of_the_path_drifts_right_and_is_taken_over():
    drive = _drive(np.zeros(1))
    (res,) = replay(Replayer(lambda i, k: 0.02), [drive], camera=CameraParams())
    assert res.offset_m[50] < 0  # positive θ steers right: the offset (left-positive) goes negative
    # the first takeover is when a circle of curvature κ has moved 1 m sideways: d ≈ v²κt²/2
    kappa = abs(VehicleParams().curvature(0.02))
    t_pred = math.sqrt(2 * 1.0 / (10.0**2 * kappa))
    first = next(i for i, d in enumerate(res.offset_m) if abs(d) > 1.0) / 20.0
    assert abs(first - t_pred) < 0.3  # the steering rate limit delays it by a few steps
    assert res.interventions >= 2
    # DAVE-2's figure, floored at 0 when the takeovers' 6 s each add up to more than the drive
    assert res.autonomy == pytest.approx(max(0.0, 100 * (1 - res.interventions * 6 / res.elapsed_s)))
    assert res.interventions_per_km == pytest.approx(res.interventions / (res.distance_m / 1000))


def test_drives_go_side_by_side_and_pool_weights_by_time():
    a, b = _drive(np.zeros(1), seconds=10.0), _drive(np.zeros(1), seconds=20.0)
    res = replay(Replayer(lambda i, k: 0.0 if k == 0 else 0.03), [a, b], camera=CameraParams())
    assert res[0].interventions == 0 and res[1].interventions > 0
    assert (res[0].frames, res[1].frames) == (199, 399)
    pooled = pool(res)
    assert pooled["interventions"] == res[1].interventions
    assert pooled["autonomy_pct"] == pytest.approx(
        max(0.0, 100 * (1 - res[1].interventions * 6 / (res[0].elapsed_s + res[1].elapsed_s)))
    )


def test_a_drive_with_times_that_do_not_increase_is_refused():
    d = _drive(np.zeros(1), seconds=1.0)
    t = d.t.copy()
    t[5] = t[4]
    with pytest.raises(ValueError, match="row 5 is not after row 4"):
        RecordedDrive(d.frames, d.theta, d.speed, t)
    with pytest.raises(ValueError, match="one row per frame"):
        RecordedDrive(d.frames, d.theta[:-1], d.speed, d.t)
