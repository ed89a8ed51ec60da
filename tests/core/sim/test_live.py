"""A person's drive (backseat.sim.live.LiveDrive) is recorded exactly as a scripted
demonstrator's drive by backseat.sim.record.record, step for step."""

from __future__ import annotations

import numpy as np
import pytest

from backseat.sim.demonstrators import make_driver
from backseat.sim.labeler import track_for_drive
from backseat.sim.live import DRIVE_KINDS, LiveDrive
from backseat.sim.record import record


def test_live_drive_records_what_record_records():
    want = record(make_driver("swerve", "left"), seconds=3, seed=4, frames=True)
    live = LiveDrive(track="easy", seed=4, time_limit_s=3)
    driver = make_driver("swerve", "left").bind(live.env)
    frames = []
    while not live.ended:
        frames.append(live.obs)
        live.step(driver(live.obs))
    got = live.to_drive(np.stack(frames), meta={"kind": "swerve-left"})
    assert len(got) == len(want) == 60 and got.meta["reason"] == "time_limit"
    for name in ("t", "theta", "speed", "pose"):
        assert np.array_equal(getattr(got, name), getattr(want, name)), name
    assert np.array_equal(got.frames, want.frames)
    assert got.meta["kind"] == "swerve-left" and got.meta["driver"] == "human"
    assert (got.meta["track"], got.meta["track_seed"]) == ("easy", 4)
    assert track_for_drive(got).seed == 4  # the synthetic backseat driver can rebuild its track


def test_kinds_and_refusals():
    assert {
        "optimal",
        "swerve-left",
        "swerve-right",
        "lane-change-left",
        "lane-change-right",
        "other",
    } == set(DRIVE_KINDS)
    with pytest.raises(ValueError, match="track 'moon'"):
        LiveDrive(track="moon")
    live = LiveDrive(track="easy", seed=3)
    while not live.step(0.5):
        pass
    assert live.reason == "off_road"
    with pytest.raises(RuntimeError, match="ended"):
        live.step(0.0)
    live2 = LiveDrive(track="easy", seed=3)
    live2.step(float("nan"))  # a broken stick steers straight, never poisons the drive
    assert np.isfinite(live2.to_drive(None).theta).all()
