"""A model's camera against a drive's: backseat.cameras.camera_mismatch."""

from __future__ import annotations

from dataclasses import asdict, replace

from backseat.cameras import FORMAT_DEFAULTS, camera_mismatch

DONKEY = asdict(FORMAT_DEFAULTS["donkey"])
UDACITY = asdict(FORMAT_DEFAULTS["udacity"])


def test_a_drive_of_another_camera_is_named_with_both_cameras():
    why = camera_mismatch([DONKEY], UDACITY)
    assert why is not None
    assert "320x160, 98° wide, 1.4 m up, 5° down" in why and "160x120, 120° wide, 0.2 m up, 20° down" in why


def test_one_of_the_training_cameras_or_an_unknown_one_is_no_mismatch():
    assert camera_mismatch([DONKEY], dict(DONKEY)) is None
    assert camera_mismatch([UDACITY, DONKEY], DONKEY) is None  # trained on both
    assert camera_mismatch([DONKEY], None) is None  # the drive's camera is not known
    assert camera_mismatch([None], UDACITY) is None  # nor the model's
    # the rendering settings are no part of the camera a model sees
    assert camera_mismatch([DONKEY], {**DONKEY, "supersample": 2, "fog_m": 50.0}) is None


def test_a_pitch_alone_is_another_camera():
    tilted = asdict(replace(FORMAT_DEFAULTS["donkey"], pitch_deg=30.0))
    assert camera_mismatch([DONKEY], tilted) is not None
