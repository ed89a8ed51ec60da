"""The core drive format: round trip, clear errors, and lazy frame decoding."""

from __future__ import annotations

import numpy as np
import pytest

from backseat.drive import Drive, DriveFormatError, LazyFrames


def _drive(n: int = 12) -> Drive:
    rng = np.random.default_rng(0)
    frames = np.zeros((n, 24, 32, 3), np.uint8)
    for i in range(n):
        frames[i, :, : (i + 1) * 2] = 200  # a bar whose width encodes the frame index
    return Drive(
        theta=rng.uniform(-1, 1, n),
        t=np.arange(n) / 20.0,
        speed=np.full(n, 10.0),
        pose=np.zeros((n, 3)),
        frames=frames,
        theta_max_deg=35.0,
        meta={"name": "bar"},
    )


def test_round_trip_keeps_telemetry_frames_and_theta_max(tmp_path):
    d = _drive()
    d.save(tmp_path / "d")
    back = Drive.load(tmp_path / "d")
    assert back.theta_max_deg == 35.0 and back.meta["name"] == "bar"
    np.testing.assert_allclose(back.theta, d.theta, atol=1e-6)
    assert back.frames is not None and back.frames.shape == d.frames.shape
    assert np.abs(back.frames.astype(int) - d.frames.astype(int)).mean() < 3  # JPEG


def test_lazy_frames_decode_only_what_is_indexed_and_match_eager(tmp_path):
    _drive().save(tmp_path / "d")
    eager = Drive.load(tmp_path / "d").frames
    lazy = Drive.load(tmp_path / "d", frames="lazy").frames
    assert isinstance(lazy, LazyFrames) and len(lazy) == 12
    idx = np.array([0, 5, 11])
    np.testing.assert_array_equal(lazy[idx], eager[idx])
    np.testing.assert_array_equal(lazy[3], eager[3])
    np.testing.assert_array_equal(lazy[2:4], eager[2:4])
    np.testing.assert_array_equal(np.asarray(lazy), eager)
    with pytest.raises(IndexError):
        lazy[np.array([12])]


def test_a_lazy_drive_can_be_saved_again(tmp_path):
    _drive().save(tmp_path / "a")
    Drive.load(tmp_path / "a", frames="lazy").save(tmp_path / "b")
    assert len(list((tmp_path / "b" / "frames").glob("*.jpg"))) == 12


def test_errors_name_the_file_line_and_field(tmp_path):
    _drive().save(tmp_path / "d")
    tel = tmp_path / "d" / "telemetry.csv"
    lines = tel.read_text().splitlines()
    lines[3] = lines[3].replace(lines[3].split(",")[1], "nan", 1)
    tel.write_text("\n".join(lines) + "\n")
    with pytest.raises(DriveFormatError, match=r"telemetry.csv line 4, field 'theta'"):
        Drive.load(tmp_path / "d")
    with pytest.raises(DriveFormatError, match=r"row 1: t=.* is not after"):
        Drive(theta=[0, 0], t=[1.0, 1.0], speed=[0, 0], pose=np.zeros((2, 3)))
    with pytest.raises(DriveFormatError, match=r"row 0: theta=.* is not in \[-1, 1\]"):
        Drive(theta=[1.5], t=[0.0], speed=[0], pose=np.zeros((1, 3)))
    _drive().save(tmp_path / "e")
    (tmp_path / "e" / "frames" / "000004.jpg").write_bytes(b"")
    with pytest.raises(DriveFormatError, match="000004.jpg: missing or not a decodable image"):
        Drive.load(tmp_path / "e", frames="lazy").frames[np.arange(12)]
