"""``video``: a video file plus a CSV of per-frame telemetry whose header has ``theta``
or ``steering`` and optionally ``t``, ``speed``, ``x``, ``y``, ``yaw``. Both files are
found in the upload (confined to it); the video's frames are the drive's images.

Every frame is size-checked, not only the first: a Motion-JPEG video's frames are read
undecoded first and each one's size taken from its JPEG header (so a 16000x16000 frame
after 160x120 ones is refused before it is decoded); for other codecs each decoded frame
is checked. OpenCV scales a frame whose size differs from the stream's to the stream's
size; ``meta["resized_frames"]`` counts those."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from backseat.formats import images
from backseat.formats.base import DriveFormat, Imported, Source
from backseat.formats.errors import ImportFailed
from backseat.formats.images import FrameWriter, header_size
from backseat.formats.options import ImportOptions
from backseat.formats.progress import Progress, Ticker
from backseat.formats.telemetry import check_times, number, refuse_if, steering_to_normalized, write_drive
from backseat.formats.text import csv_dicts, read_text

VIDEO_SUFFIXES = (".mp4", ".webm", ".avi", ".mkv", ".mov", ".m4v")


def read(src: Source, out: Path, opts: ImportOptions, progress: Progress) -> Imported:
    import cv2

    csvs = src.files((".csv",))
    vids = src.files(VIDEO_SUFFIXES)
    if len(csvs) != 1 or len(vids) != 1:
        raise ImportFailed(
            f"expected one video and one telemetry .csv, got {len(vids)} videos and {len(csvs)} csv files",
            file=src.path.name,
        )
    tel, vid = csvs[0], vids[0]
    tname, vname = src.rel(tel), src.rel(vid)
    fields, rows = csv_dicts(read_text(tel, file=tname), file=tname)
    col = "theta" if "theta" in fields else "steering" if "steering" in fields else None
    if col is None:
        raise ImportFailed(
            f"header needs a 'theta' or 'steering' column, got {fields[:20]}", file=tname, row=1
        )
    if not rows:
        raise ImportFailed("no telemetry rows", file=tname, row=2)
    if "t" in fields:
        refuse_if(opts, fps=f"{tname} has a 't' column with every frame's time; leave it empty")
    lin = [k for k, _ in rows]

    def column(name: str) -> np.ndarray:
        return np.asarray([number(r.get(name), file=tname, row=k, name=name) for k, r in rows])

    theta = steering_to_normalized(column(col), opts, file=tname, rows=lin)
    t = column("t") if "t" in fields else None
    speed = column("speed") if "speed" in fields else None
    pose = None
    if all(c in fields for c in ("x", "y", "yaw")):
        pose = np.stack([column("x"), column("y"), column("yaw")], axis=1)
    cap = cv2.VideoCapture(str(vid))
    if not cap.isOpened():
        raise ImportFailed("not a readable video", file=vname)
    try:
        w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH) or 0), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT) or 0)
        _check_size(w, h, file=vname, frame=0)
        fourcc = int(cap.get(cv2.CAP_PROP_FOURCC) or 0).to_bytes(4, "little", signed=False)
        resized = _check_jpeg_frames(vid, (w, h), file=vname) if fourcc.upper() in MJPEG else 0
        vfps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        if not np.isfinite(vfps) or vfps <= 0 or vfps > 1000:
            vfps = 0.0
        writer = FrameWriter(out / "frames")
        n = 0
        tick = Ticker(progress, "frames", len(rows))
        while True:
            ok, frame = cap.read()
            if not ok or frame is None:
                break
            if n >= len(rows):
                raise ImportFailed(
                    f"the video has more frames than {tname} has rows ({len(rows)})", file=vname, row=n
                )
            _check_size(frame.shape[1], frame.shape[0], file=vname, frame=n)
            writer.add_array(n, frame)
            n += 1
            tick(n)
    finally:
        cap.release()
    if n != len(rows):
        raise ImportFailed(
            f"the video has {n} frames but {tname} has {len(rows)} rows", file=vname, field="frames"
        )
    if t is not None:
        check_times(t, file=tname, rows=lin)
        t = t - t[0]
    else:
        t = np.arange(n) / (opts.fps or vfps or 20.0)
    meta: dict[str, object] = {"name": opts.name or vid.stem, "source": "video", "video": vid.name}
    if resized or writer.resized:
        meta["resized_frames"] = max(resized, writer.resized)
    drive = write_drive(
        out, theta=theta, t=t, speed=speed, pose=pose, frames=True, theta_max_deg=opts.theta_max, meta=meta
    )
    return Imported(out, drive, "video", {}, meta)


MJPEG = (b"MJPG", b"AVRN", b"LJPG", b"JPGL", b"MJLS")
"""FourCCs of Motion-JPEG streams: each packet is a JPEG image."""


def _check_size(w: int, h: int, *, file: str, frame: int) -> None:
    if w * h > images.MAX_IMAGE_PIXELS:
        raise ImportFailed(
            f"frame {frame} is {w}x{h} pixels; at most {images.MAX_IMAGE_PIXELS} pixels per frame",
            file=file,
            field="frames",
        )


def _check_jpeg_frames(vid: Path, size: tuple[int, int], *, file: str) -> int:
    """Each frame of a Motion-JPEG video sized from its JPEG header, undecoded (OpenCV's
    raw stream mode); refuses one over the pixel limit. Returns how many differ from
    ``size`` (OpenCV scales those to it when decoding)."""
    import cv2

    cap = cv2.VideoCapture(str(vid))
    try:
        if not cap.set(cv2.CAP_PROP_FORMAT, -1):
            return 0  # this backend cannot hand packets over: each decoded frame is checked
        other = 0
        k = 0
        while True:
            ok, packet = cap.read()
            if not ok or packet is None:
                return other
            data = packet.tobytes()
            if len(data) > images.MAX_IMAGE_BYTES:
                raise ImportFailed(
                    f"frame {k} is larger than {images.MAX_IMAGE_BYTES} bytes", file=file, field="frames"
                )
            got = header_size(data)
            if got is None:
                raise ImportFailed(f"frame {k} is not a JPEG image", file=file, field="frames")
            _check_size(*got, file=file, frame=k)
            other += got != size
            k += 1
    finally:
        cap.release()


FORMAT = DriveFormat(
    name="video",
    label="Video + per-frame CSV (two files)",
    description="Two files: the video and a CSV with one telemetry row per frame.",
    accept=("video/*", *VIDEO_SUFFIXES, ".csv", ".zip"),
    read=read,
    multiple=True,
    refuses={
        "annotator": "a video and its telemetry CSV carry no labels; leave it empty",
        "telemetry_only": "a video's frames are the drive's images; import its CSV another way for "
        "telemetry alone",
    },
    notes={"fps": "Only for a CSV without a t column (default: the video's own frame rate)."},
)
