"""Frames of an imported drive: each image checked before it is decoded (bytes, and the
pixel count read from its JPEG or PNG header, so a 16000x16000 JPEG of a few MB is
refused without allocating gigabytes), decoded to prove it is whole, and stored as JPEG.

Mixed sizes: every frame is stored at the size of the drive's first frame (others are
resized, and ``resized`` counts them), so replay chunks, the thumbnail strip and training
see one frame size."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from backseat.formats.errors import ImportFailed

MAX_IMAGE_BYTES = 20 * 1024**2
MAX_IMAGE_PIXELS = 4096 * 4096
"""Decoded pixels per image (a 4K camera frame has 8.3 million)."""

_PNG = b"\x89PNG\r\n\x1a\n"
_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


def header_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a JPEG's frame header or a PNG's IHDR; None for anything else."""
    if data.startswith(_PNG) and len(data) >= 24 and data[12:16] == b"IHDR":
        w, h = struct.unpack(">II", data[16:24])
        return int(w), int(h)
    if not data.startswith(b"\xff\xd8"):
        return None
    i = 2
    while i + 4 <= len(data):
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        if marker in (0x01, *range(0xD0, 0xD8)):  # no length
            i += 2
            continue
        (length,) = struct.unpack(">H", data[i + 2 : i + 4])
        if marker in _SOF:
            if i + 9 > len(data):
                return None
            h, w = struct.unpack(">HH", data[i + 5 : i + 9])
            return int(w), int(h)
        if marker == 0xDA or length < 2:  # scan data before any frame header
            return None
        i += 2 + length
    return None


class FrameWriter:
    """Writes ``frames/%06d.jpg`` of one drive, all the size of the first frame."""

    def __init__(self, frames_dir: Path) -> None:
        self.dir = frames_dir
        self.dir.mkdir(parents=True, exist_ok=True)
        self.size: tuple[int, int] | None = None
        self.resized = 0

    def add_file(self, index: int, src: Path, *, name: str, file: str, row: int | None, field: str) -> None:
        """Validate the image at ``src`` (already confined to the upload) and store it."""
        import cv2

        if not src.is_file():
            raise ImportFailed(f"image {name!r} is missing", file=file, row=row, field=field)
        nbytes = src.stat().st_size
        if nbytes == 0:
            raise ImportFailed(f"image {name!r} is empty (0 bytes)", file=file, row=row, field=field)
        if nbytes > MAX_IMAGE_BYTES:
            raise ImportFailed(
                f"image {name!r} is larger than {MAX_IMAGE_BYTES} bytes", file=file, row=row, field=field
            )
        data = src.read_bytes()
        size = header_size(data)
        if size is None:
            raise ImportFailed(
                f"image {name!r} is not a JPEG or PNG image (or its header is corrupt)",
                file=file,
                row=row,
                field=field,
            )
        if size[0] * size[1] > MAX_IMAGE_PIXELS or min(size) == 0:
            raise ImportFailed(
                f"image {name!r} is {size[0]}x{size[1]} pixels; at most {MAX_IMAGE_PIXELS} pixels per image",
                file=file,
                row=row,
                field=field,
            )
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        if img is None:
            raise ImportFailed(
                f"image {name!r} is corrupt (cannot be decoded)", file=file, row=row, field=field
            )
        if data[:3] == b"\xff\xd8\xff" and self._fits(img):
            (self.dir / f"{index:06d}.jpg").write_bytes(data)
        else:
            self.add_array(index, img)

    def add_array(self, index: int, img: np.ndarray) -> None:
        """Store a decoded BGR frame (resized to the first frame's size if it differs)."""
        import cv2

        if not self._fits(img):
            assert self.size is not None
            img = cv2.resize(img, self.size, interpolation=cv2.INTER_AREA)
            self.resized += 1
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 92])
        (self.dir / f"{index:06d}.jpg").write_bytes(buf.tobytes())

    def _fits(self, img: np.ndarray) -> bool:
        size = (int(img.shape[1]), int(img.shape[0]))
        if self.size is None:
            self.size = size
        return size == self.size
