"""The paper's scripted drives: optimal lasts, zero steering does not, swerves and lane
changes deviate yet stay on the road."""

from __future__ import annotations

import numpy as np
import pytest

from backseat.evaluate import evaluate
from backseat.sim.demonstrators import make_driver
from backseat.sim.record import record


def test_optimal_driver_lasts_to_the_time_cap_on_easy_tracks_but_zero_steering_leaves():
    optimal = evaluate(make_driver("optimal"), trials=2, seed=1, track="easy", time_limit_s=40)
    assert all(t.reason == "time_limit" for t in optimal.trials)
    assert all(t.time_lasted_s == pytest.approx(40.0) for t in optimal.trials)
    assert all(t.mean_abs_lateral_m < 0.5 for t in optimal.trials)
    zero = evaluate(lambda obs: 0.0, trials=2, seed=1, track="easy", time_limit_s=40)
    assert all(t.reason == "off_road" and t.time_lasted_s < 40 for t in zero.trials)


@pytest.mark.parametrize("kind", ["swerve", "lane_change"])
@pytest.mark.parametrize("side", ["left", "right"])
def test_suboptimal_demos_stay_on_the_road_yet_deviate_to_their_side(kind, side):
    drive = record(make_driver(kind, side), seconds=30, seed=2, frames=False, track="paper-like")
    assert drive.meta["reason"] == "time_limit" and len(drive) == 600
    from backseat.sim.dynamics import CarState, VehicleParams, wheel_positions
    from backseat.sim.labeler import track_for_drive

    track = track_for_drive(drive)
    vp = VehicleParams()
    lat = np.array([track.project(np.array([p[:2]])).lateral[0] for p in drive.pose])
    for x, y, yaw in drive.pose[::5]:
        assert track.on_road(wheel_positions(CarState(x=x, y=y, yaw=yaw), vp)).all()
    sign = -1 if side == "left" else 1  # lateral offsets are positive to the right
    assert np.mean(sign * lat) > 0.7
    assert np.max(sign * lat) > 1.6
    if kind == "lane_change":  # returns to the middle between changes
        assert np.min(np.abs(lat[100:])) < 0.3
    optimal = record(make_driver("optimal"), seconds=30, seed=2, frames=False, track="paper-like")
    opt_lat = [track.project(np.array([p[:2]])).lateral[0] for p in optimal.pose]
    assert np.mean(np.abs(opt_lat)) < 0.4
