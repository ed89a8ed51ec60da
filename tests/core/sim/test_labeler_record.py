"""Synthetic backseat driver and recording drives in the core's format."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from backseat.drive import Drive
from backseat.sim.demonstrators import LOOKAHEAD_S, make_driver, optimal_theta
from backseat.sim.labeler import Annotator, annotators, track_for_drive
from backseat.sim.record import load_labels, record, save_labels


def _swerve(side="left", seconds=20.0, frames=False):
    return record(make_driver("swerve", side), seconds=seconds, seed=4, frames=frames, track="paper-like")


def test_corrections_point_toward_the_optimal_steering():
    drive = _swerve("left")
    track = track_for_drive(drive)
    opt = np.array(
        [optimal_theta(track, *map(float, p), float(v)) for p, v in zip(drive.pose, drive.speed, strict=True)]
    )
    want = (opt - drive.theta) * drive.theta_max_deg
    ideal = Annotator(delay_s=0.0, smoothing_s=0.0, noise_deg=0.0, gain=1.0, lookahead_s=LOOKAHEAD_S)
    c = ideal.label(drive, track)
    assert np.allclose(c, np.clip(want, -22, 22), atol=1e-3)
    # a realistic annotator is late, smooth and noisy, but still points the same way
    # (the default annotator judges with its own, longer look-ahead, and answers late)
    want = Annotator(smoothing_s=0.0, noise_deg=0.0, gain=1.0).label(drive, track)
    c = Annotator().label(drive, track)
    big = np.abs(want) > 3
    assert np.mean(np.sign(c[big]) == np.sign(want[big])) > 0.8
    # left of the middle, the car should mostly steer more to the right
    lat = np.array([track.project(np.array([p[:2]])).lateral[0] for p in drive.pose])
    assert np.mean(c[lat < -1.0]) > 0


def test_annotator_parameters_saturation_deadzone_and_seeds():
    drive = _swerve("right")
    track = track_for_drive(drive)
    hard = Annotator(gain=10.0, saturation_deg=22.0, deadzone_deg=5.0).label(drive, track)
    assert np.abs(hard).max() <= 22.0 and np.isclose(np.abs(hard).max(), 22.0)
    assert not np.any((np.abs(hard) > 0) & (np.abs(hard) <= 5.0))
    a = Annotator(seed=1)
    assert np.array_equal(a.label(drive, track), a.label(drive, track))
    assert not np.array_equal(a.label(drive, track), replace(a, seed=2).label(drive, track))
    team = annotators(3, seed=0)
    assert len({t.name for t in team}) == 3 and len({t.gain for t in team}) == 3
    assert team == annotators(3, seed=0)


def test_recorded_drive_round_trips_with_frames_and_labels(tmp_path):
    drive = _swerve("left", seconds=2.0, frames=True)
    assert drive.frames is not None and drive.frames.shape == (40, 120, 160, 3)
    assert drive.fps == pytest.approx(20.0) and drive.theta_max_deg == 50.0
    assert drive.meta["driver"] == "swerve" and drive.meta["side"] == "left"
    assert drive.meta["track"] == "paper-like" and drive.meta["track_seed"] == 4
    drive.save(tmp_path / "d")
    back = Drive.load(tmp_path / "d")
    assert np.allclose(back.theta, drive.theta, atol=1e-5)
    assert np.allclose(back.pose, drive.pose, atol=1e-3)
    assert back.frames is not None and np.abs(back.frames.astype(int) - drive.frames).mean() < 4
    c = Annotator().label(back, track_for_drive(back))
    save_labels(tmp_path / "d", "synthetic-0", back, c)
    labels = load_labels(tmp_path / "d")
    assert list(labels) == ["synthetic-0"] and np.allclose(labels["synthetic-0"], c, atol=1e-4)
