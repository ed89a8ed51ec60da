"""Issue #23 item 18: every frame of a video is size-checked, not only the first (a
16000x16000 frame after a 160x120 one was decoded, +245 MB, and silently downscaled).

The videos are Motion-JPEG AVIs written here byte by byte (RIFF ``hdrl`` + ``movi`` +
``idx1``, each frame a JPEG), because OpenCV's own writer cannot change the frame size
mid-stream; OpenCV reads them with its FFmpeg backend as it reads any upload."""

from __future__ import annotations

import struct

import cv2
import numpy as np

import backseat.formats.images as images


def _chunk(fourcc: bytes, data: bytes) -> bytes:
    return fourcc + struct.pack("<I", len(data)) + data + (b"\0" if len(data) % 2 else b"")


def _list(kind: bytes, body: bytes) -> bytes:
    return b"LIST" + struct.pack("<I", len(body) + 4) + kind + body


def mjpeg_avi(frames: list[np.ndarray], fps: int = 20) -> bytes:
    """A Motion-JPEG AVI whose stream header says the first frame's size."""
    jpgs = [cv2.imencode(".jpg", f)[1].tobytes() for f in frames]
    h, w = frames[0].shape[:2]
    n = len(jpgs)
    avih = struct.pack("<IIIIIIIIII4I", 1_000_000 // fps, 0, 0, 0x10, n, 0, 1, 0, w, h, 0, 0, 0, 0)
    strh = b"vidsMJPG" + struct.pack(
        "<IHHIIIIIIIIhhhh", 0, 0, 0, 0, 1, fps, 0, n, 0, 0xFFFFFFFF, 0, 0, 0, w, h
    )
    strf = struct.pack(
        "<IiiHHIIiiII", 40, w, h, 1, 24, int.from_bytes(b"MJPG", "little"), w * h * 3, 0, 0, 0, 0
    )
    hdrl = _list(
        b"hdrl", _chunk(b"avih", avih) + _list(b"strl", _chunk(b"strh", strh) + _chunk(b"strf", strf))
    )
    movi, idx, off = b"", b"", 4
    for j in jpgs:
        c = _chunk(b"00dc", j)
        idx += b"00dc" + struct.pack("<III", 0x10, off, len(j))
        movi += c
        off += len(c)
    body = b"AVI " + hdrl + _list(b"movi", movi) + _chunk(b"idx1", idx)
    return b"RIFF" + struct.pack("<I", len(body)) + body


def frames(sizes: list[tuple[int, int]]) -> list[np.ndarray]:
    return [np.full((h, w, 3), 40 * i % 256, np.uint8) for i, (w, h) in enumerate(sizes)]


def telemetry(n: int) -> bytes:
    return ("t,steering\n" + "".join(f"{i / 20:.3f},0.1\n" for i in range(n))).encode()


def upload(c, video: bytes, n: int):
    return c.post(
        f"/api/projects/{c.project_id}/drives",
        data={"format": "video"},
        files=[("file", ("drive.avi", video)), ("file", ("telemetry.csv", telemetry(n)))],
    )


def test_a_frame_over_the_pixel_limit_after_small_ones_is_refused_naming_it(admin, monkeypatch):
    # the limit lowered so the test's big frame is small: 320x240 > 200x200 > 160x120
    monkeypatch.setattr(images, "MAX_IMAGE_PIXELS", 200 * 200)
    video = mjpeg_avi(frames([(160, 120), (160, 120), (320, 240), (160, 120)]))
    r = upload(admin, video, 4)
    assert r.status_code == 422, r.text
    assert r.json()["error"]["message"] == (
        "drive.avi, field 'frames': frame 2 is 320x240 pixels; at most 40000 pixels per frame"
    )


def test_a_frame_of_another_size_is_counted_as_resized(admin):
    video = mjpeg_avi(frames([(160, 120), (320, 240), (160, 120)]))
    r = upload(admin, video, 3)
    assert r.status_code == 201, r.text
    assert r.json()["meta"]["resized_frames"] == 1


def test_a_video_of_one_size_reports_no_resizing(admin):
    r = upload(admin, mjpeg_avi(frames([(160, 120)] * 3)), 3)
    assert r.status_code == 201, r.text
    assert "resized_frames" not in r.json()["meta"]
