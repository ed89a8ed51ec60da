"""Drives a person records in the browser on the built-in simulator (the Drive page).

One :class:`DriveSession` per connection: it holds the current attempt
(:class:`backseat.sim.live.LiveDrive`), encodes each new camera frame as the JPEG that is
streamed to the browser and spools it to a scratch folder, so a 5-minute drive holds
~30 MB on disk instead of ~350 MB of raw frames in memory. Saving turns the attempt into a
core-format drive and hands it to the one drive ingest path
(:func:`backend.services.drives.ingest`): it is then a drive of the project like an upload,
listed, assignable and labelable.

The session knows nothing about sockets or clocks; the route steps it on its own clock
(:mod:`backend.api.routes.drive_sim`).
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sqlalchemy.orm import Session

from backend.domain_errors import Conflict, Invalid
from backend.importers import ImportOptions
from backend.models import Drive, Project
from backend.services.drives import ingest
from backend.storage import Storage
from backseat.drive import Drive as CoreDrive
from backseat.drive import LazyFrames
from backseat.sim.live import DRIVE_KINDS, TRACKS, LiveDrive

COUNTDOWN_S = 3
"""Seconds counted down before the car moves, at the start and after a pause."""
MAX_DRIVE_S = 300.0
"""A recording ends by itself after this much simulated time (``reason`` time_limit)."""
JPEG_QUALITY = 90
"""The frames the driver sees; the drive format stores them at the same quality."""
MIN_FRAMES = 2
"""A saved drive needs a frame rate, so at least two frames."""
MAX_SEED = 2**31 - 1


def check_track(track: str, seed: int) -> None:
    if track not in TRACKS:
        raise Invalid("track", f"{track!r} is not one of {', '.join(TRACKS)}")
    if not 0 <= seed <= MAX_SEED:
        raise Invalid("seed", f"{seed} is not in [0, {MAX_SEED}]")


def encode_jpeg(rgb: Any) -> bytes:
    import cv2

    ok, buf = cv2.imencode(
        ".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY]
    )
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return bytes(buf.tobytes())


@dataclass
class Frame:
    """The frame the driver is shown now: ``index`` is its step (it becomes frame ``index``
    of the drive once the driver has steered on it)."""

    index: int
    t: float
    jpeg: bytes
    theta: float
    lateral: float
    heading_error: float
    wheels_off: int


class DriveSession:
    """A person's attempts on one track and seed; at most one recording at a time."""

    def __init__(self, *, track: str, seed: int, max_s: float = MAX_DRIVE_S) -> None:
        check_track(track, seed)
        self.track, self.seed, self.max_s = track, int(seed), float(max_s)
        self._spool: Path | None = None
        self.saved_drive_id: int | None = None
        self.live: LiveDrive
        self.frame: Frame
        self.restart()

    # ---- an attempt ------------------------------------------------------------------------
    def restart(self) -> Frame:
        """A new attempt from the start, discarding the unsaved recording."""
        self.close()
        self._spool = Path(tempfile.mkdtemp(prefix="backseat-drive-"))
        self.live = LiveDrive(track=self.track, seed=self.seed, time_limit_s=self.max_s)
        self.saved_drive_id = None
        return self._show()

    def _show(self) -> Frame:
        assert self._spool is not None
        info = self.live.info
        k = self.live.n_frames
        jpeg = encode_jpeg(self.live.obs)
        # spooled under the index it will have in the drive; the last one is never driven on
        (self._spool / f"{k:06d}.jpg").write_bytes(jpeg)
        self.frame = Frame(
            k,
            float(info["t"]),
            jpeg,
            float(info["theta"]),
            float(info["lateral"]),
            float(info["heading_error"]),
            int(info["wheels_off"]),
        )
        return self.frame

    def step(self, steer: float) -> Frame:
        """One simulator step with the driver's steering; the next frame to show."""
        self.live.step(steer)
        return self._show()

    @property
    def ended(self) -> bool:
        return self.live.ended

    @property
    def n_frames(self) -> int:
        return self.live.n_frames

    # ---- saving ----------------------------------------------------------------------------
    def save(
        self, db: Session, storage: Storage, *, project: Project, kind: str, name: str, recorded_by: str
    ) -> Drive:
        """Ingest the recording as a drive of ``project`` tagged ``kind``; 422 naming the field
        for an unknown kind, a too-long name, a recording too short or already saved."""
        kind = self.check_kind(kind)
        name = name.strip()
        if len(name) > 200:
            raise Invalid("name", "at most 200 characters")
        if self.saved_drive_id is not None:
            raise Conflict(f"this recording is already saved as drive {self.saved_drive_id}")
        n = self.n_frames
        if n < MIN_FRAMES:
            raise Invalid("recording", f"{n} frames recorded; drive at least {MIN_FRAMES} frames first")
        assert self._spool is not None
        drive = self.core_drive(
            LazyFrames(self._spool, n),
            meta={"kind": kind, "recorded_by": recorded_by, "name": name or self.default_name(kind)},
        )
        with tempfile.TemporaryDirectory(prefix="backseat-drive-save-") as tmp:
            folder = drive.save(Path(tmp) / "drive", jpeg_quality=JPEG_QUALITY)
            row = ingest(db, storage, project=project, source=folder, options=self.import_options())
        self.saved_drive_id = row.id
        return row

    # What a drive-along (backend.services.drive_along) saves differently.
    def check_kind(self, kind: str) -> str:
        if kind not in DRIVE_KINDS:
            raise Invalid("kind", f"{kind!r} is not one of {', '.join(DRIVE_KINDS)}")
        return kind

    def default_name(self, kind: str) -> str:
        return default_name(kind, self.track, self.seed)

    def core_drive(self, frames: LazyFrames, meta: dict[str, Any]) -> CoreDrive:
        return self.live.to_drive(frames, meta=meta)

    def import_options(self) -> ImportOptions:
        return ImportOptions(format="backseat")

    def close(self) -> None:
        if self._spool is not None:
            shutil.rmtree(self._spool, ignore_errors=True)
            self._spool = None


def default_name(kind: str, track: str, seed: int) -> str:
    return f"driven: {DRIVE_KINDS[kind].lower()} ({track} #{seed})"
