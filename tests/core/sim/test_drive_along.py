"""Driving along with a model (backseat.sim.drive_along): who steers each step, the labels a
drive-along leaves and the drive it saves."""

from __future__ import annotations

import numpy as np
import pytest

from backseat import interventions
from backseat.drive import Drive
from backseat.sim.demonstrators import make_driver
from backseat.sim.drive_along import NUDGE_RANGE_DEG, DriveAlong, TakeoverSettings
from backseat.sim.live import LiveDrive

MODEL = 0.1  # the model's steering in these tests (a gentle right curve)


def along(**settings: float) -> DriveAlong:
    return DriveAlong(LiveDrive(track="easy", seed=2, time_limit_s=10), TakeoverSettings(**settings))


def test_takeover_is_applied_on_the_step_the_stick_passes_the_threshold():
    da = along(threshold=0.3)
    assert da.step(MODEL, 0.3, False).who == "model"  # at the threshold: not past it
    rec = da.step(MODEL, -0.31, False)
    assert rec.who == "person" and rec.applied_theta == -0.31 and rec.model_theta == MODEL
    # the car got the person's steering on that very step: it is where a car given the same
    # commands is (the same track, start and disturbances)
    twin = LiveDrive(track="easy", seed=2, time_limit_s=10)
    twin.step(MODEL)
    twin.step(-0.31)
    assert (da.live.info["x"], da.live.info["y"], da.live.info["yaw"]) == (
        twin.info["x"],
        twin.info["y"],
        twin.info["yaw"],
    )
    assert rec.correction_deg == pytest.approx((-0.31 - MODEL) * 50.0)


def test_hand_back_only_after_hold_s():
    da = along(threshold=0.3, hold_s=0.5)  # 10 steps at 20 Hz
    da.step(MODEL, 0.8, False)
    who = [da.step(MODEL, 0.05, False).who for _ in range(12)]
    assert who == ["person"] * 10 + ["model"] * 2
    # during the hold the stick (within the threshold) still steers
    assert da.records[5].applied_theta == 0.05
    # back past the threshold during the hold: the hold starts again from the next release
    da2 = along(hold_s=0.5)
    da2.step(MODEL, 0.8, False)
    for _ in range(5):
        da2.step(MODEL, 0.0, False)
    da2.step(MODEL, 0.9, False)
    who = [da2.step(MODEL, 0.0, False).who for _ in range(11)]
    assert who == ["person"] * 10 + ["model"]
    assert da2.takeovers() == 1
    # hold 0: the model steers again on the first step after release
    da3 = along(hold_s=0.0)
    assert [da3.step(MODEL, s, False).who for s in (0.9, 0.0)] == ["person", "model"]


def test_button_takes_over_with_any_stick():
    da = along(threshold=0.3, hold_s=0.1)  # 2 steps
    recs = [
        da.step(MODEL, s, b) for s, b in [(0.0, True), (0.1, True), (0.1, False), (0.1, False), (0.1, False)]
    ]
    assert [r.who for r in recs] == ["person", "person", "person", "person", "model"]
    assert recs[0].applied_theta == 0.0 and recs[1].applied_theta == 0.1
    assert recs[4].kind == "nudge"  # back with the model: the same small stick is a nudge


def test_nudges_are_recorded_not_applied():
    da = along(threshold=0.3)
    rec = da.step(MODEL, -0.2, False)
    assert rec.who == "model" and rec.applied_theta == MODEL and not rec.approved
    assert rec.kind == "nudge" and rec.correction_deg == pytest.approx(-0.2 * NUDGE_RANGE_DEG)
    rec = da.step(MODEL, 0.0, False)
    assert rec.kind == "approved" and rec.approved and rec.correction_deg == 0.0
    # a non-finite stick or model counts as 0 (never poisons the drive)
    rec = da.step(float("nan"), float("inf"), False)
    assert (rec.model_theta, rec.applied_theta, rec.kind) == (0.0, 0.0, "approved")


def test_labels_kinds_and_meta_agree():
    da = along(threshold=0.3, hold_s=0.1)
    plan = [0.0] * 5 + [0.6] * 4 + [0.0] * 6 + [0.1] * 3 + [-0.5] * 2 + [0.0] * 10
    for s in plan:
        da.step(MODEL, s, False)
    labels, kinds = da.labels(), da.kinds()
    assert labels.dtype == np.float32 and labels.shape == (len(plan),) == (len(kinds),)
    # takeovers: 5..8 past the threshold, 9..10 the hold; 18..19, hold 20..21
    person = [i for i, k in enumerate(kinds) if k == "takeover"]
    assert person == [5, 6, 7, 8, 9, 10, 18, 19, 20, 21]
    assert [i for i, k in enumerate(kinds) if k == "nudge"] == [15, 16, 17]
    assert all(labels[i] == 0 for i, k in enumerate(kinds) if k == "approved")
    np.testing.assert_allclose(labels[6], (0.6 - MODEL) * 50.0, rtol=1e-6)
    drive = da.to_drive(None, meta={"round": 2})
    assert np.allclose(drive.theta, MODEL)  # the model's steering on every frame
    along_meta = drive.meta["drive_along"]
    applied = np.asarray(along_meta["applied_theta"])
    # θ + c is what the person steered on the takeover frames
    np.testing.assert_allclose((drive.theta + labels / 50.0)[person], applied[person], atol=1e-5)
    assert along_meta["takeovers"] == 2 == drive.meta["interventions"]["count"]
    assert drive.meta["interventions"]["spans"] == [[5, 11], [18, 22]]
    assert along_meta["approved_frames"] == kinds.count("approved")
    assert along_meta["engaged_s"] == pytest.approx(len(plan) / 20.0)
    assert along_meta["settings"] == {"threshold": 0.3, "hold_s": 0.1, "nudge_range_deg": NUDGE_RANGE_DEG}
    assert drive.meta["round"] == 2 and drive.meta["driver"] == "drive-along"
    assert interventions.count(drive.meta) == 2


def test_a_drive_along_round_trips_through_save_and_load(tmp_path):
    da = DriveAlong(LiveDrive(track="easy", seed=5, time_limit_s=3), TakeoverSettings())
    expert = make_driver("optimal").bind(da.live.env)
    frames = []
    k = 0
    while not da.ended:  # the "model" steers a little left; the person holds the button 0.5 s
        frames.append(da.live.obs)
        steer = expert(da.live.obs)
        da.step(steer - 0.05, steer if 20 <= k < 30 else 0.0, 20 <= k < 30)
        k += 1
    drive = da.to_drive(np.stack(frames))
    assert len(drive) == 60 and drive.meta["reason"] == "time_limit"
    path = drive.save(tmp_path / "d")
    back = Drive.load(path)
    np.testing.assert_allclose(back.theta, drive.theta, atol=1e-6)  # the format's precision
    np.testing.assert_allclose(back.pose, drive.pose, atol=1e-4)
    assert back.meta["drive_along"] == drive.meta["drive_along"]
    assert back.meta["interventions"]["spans"] == [[20, 40]]  # 10 steps + 0.5 s hold
    assert len(back.frames) == 60


def test_a_drive_the_person_drove_throughout_has_no_pilot_interventions():
    da = along()
    for _ in range(3):
        da.step(MODEL, 1.0, False)
    assert interventions.KEY not in da.to_drive(None).meta


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("threshold", 0.0),
        ("threshold", 1.5),
        ("hold_s", -1.0),
        ("hold_s", float("nan")),
        ("nudge_range_deg", 0.0),
    ],
)
def test_bad_settings_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        TakeoverSettings(**{field: value})


def test_a_started_live_drive_is_refused():
    live = LiveDrive(track="easy", seed=1)
    live.step(0.0)
    with pytest.raises(ValueError, match="already been driven"):
        DriveAlong(live, TakeoverSettings())
