"""Reader for the paper authors' labeled drive logs (the Udacity simulator's
``driving_log.csv`` layout plus their correction column), 15 columns, no header:

    0 center image path (the file name carries ``theta=<deg>`` and a timestamp
      ``YYYY_MM_DD_HH_MM_SS_mmm``)   1, 2 left / right image path (``null``)
    3 steering theta (normalized, x 50 = degrees)   4 correction (degrees)
    5 throttle   6 brake   7 speed   8-10 position x, y, z (Unity units, y up)
    11-14 rotation quaternion w, x, y, z

Robust to what the real files contain: a UTF-8 byte-order mark, trailing
empty rows (``,,,,``), a missing final newline, and a bogus last row whose pose
jumps back to an early row (dropped and reported in ``dropped``).
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from backseat.drive import Drive
from backseat.feedback import DEFAULT_THETA_MAX_DEG

N_COLUMNS = 15
COLUMNS = (
    "center",
    "left",
    "right",
    "theta",
    "correction_deg",
    "throttle",
    "brake",
    "speed",
    "pos_x",
    "pos_y",
    "pos_z",
    "rot_w",
    "rot_x",
    "rot_y",
    "rot_z",
)
_STAMP = re.compile(r"(\d{4})_(\d{2})_(\d{2})_(\d{2})_(\d{2})_(\d{2})_(\d{3})")
_THETA = re.compile(r"theta=(-?\d+(?:\.\d+)?)")


class AuthorsCsvError(ValueError):
    """A malformed row; the message names the file, line and field."""


@dataclass
class AuthorsDrive:
    """One parsed file. Arrays have one row per kept frame."""

    path: str
    theta: np.ndarray
    """(N,) steering, normalized to [-1, 1] (x theta_max_deg = degrees)."""
    correction_deg: np.ndarray
    """(N,) the backseat driver's correction in degrees, signed like theta."""
    t: np.ndarray
    """(N,) seconds since the first frame, from the image file names."""
    timestamp: np.ndarray
    """(N,) POSIX seconds (local wall clock of the recording, read as UTC)."""
    throttle: np.ndarray
    brake: np.ndarray
    speed: np.ndarray
    position: np.ndarray
    """(N, 3) Unity x, y (up), z."""
    rotation: np.ndarray
    """(N, 4) quaternion w, x, y, z."""
    image_names: list[str]
    theta_max_deg: float = DEFAULT_THETA_MAX_DEG
    dropped: list[tuple[int, str]] = field(default_factory=list)
    """(line number, reason) of rows left out."""

    def __len__(self) -> int:
        return len(self.theta)

    @property
    def yaw(self) -> np.ndarray:
        """Heading about Unity's up (y) axis, radians."""
        w, x, y, z = self.rotation.T
        return np.arctan2(2.0 * (w * y + x * z), 1.0 - 2.0 * (x * x + y * y))

    def to_drive(self, name: str | None = None) -> Drive:
        """A telemetry-only :class:`Drive` (pose = Unity x, z and yaw). Frames
        whose timestamp repeats the previous one are merged (first kept)."""
        keep = np.concatenate([[True], np.diff(self.t) > 0]) if len(self.t) else np.zeros(0, bool)
        pose = np.stack([self.position[:, 0], self.position[:, 2], self.yaw], axis=1)
        return Drive(
            theta=self.theta[keep],
            t=self.t[keep],
            speed=self.speed[keep],
            pose=pose[keep],
            theta_max_deg=self.theta_max_deg,
            meta={"name": name or Path(self.path).stem, "source": "authors_csv", "path": self.path},
        )


def parse_stamp(name: str) -> float | None:
    """POSIX seconds from a ``YYYY_MM_DD_HH_MM_SS_mmm`` stamp in an image name, or None."""
    m = _STAMP.search(name)
    if not m:
        return None
    y, mo, d, h, mi, s, ms = (int(g) for g in m.groups())
    try:
        dt = datetime(y, mo, d, h, mi, s)
    except ValueError:
        return None
    return (dt - datetime(1970, 1, 1)).total_seconds() + ms / 1000.0


def _records(reader: Any, p: Path) -> Iterator[tuple[int, list[str]]]:
    """(line number, cells); a malformed record (e.g. a field over csv's limit) is an
    AuthorsCsvError naming its line."""
    while True:
        try:
            row = next(reader)
        except StopIteration:
            return
        except csv.Error as e:
            raise AuthorsCsvError(f"{p} line {reader.line_num}: not a valid CSV record ({e})") from None
        yield reader.line_num, row


def read_authors_csv(
    path: str | Path,
    *,
    theta_max_deg: float = DEFAULT_THETA_MAX_DEG,
    drop_bogus_last_row: bool = True,
    max_jump: float = 20.0,
) -> AuthorsDrive:
    """Parse one file. ``max_jump``: a last row whose position is more than this
    many Unity units from the previous row (normal rows move ~1) is bogus."""
    p = Path(path)
    rows: list[list[float]] = []
    names: list[str] = []
    stamps: list[float] = []
    lines: list[int] = []
    dropped: list[tuple[int, str]] = []
    data = p.read_bytes()
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data[: e.start].count(b"\n") + 1
        raise AuthorsCsvError(
            f"{p} line {line}: not UTF-8 text (byte 0x{data[e.start]:02x} at offset {e.start}); "
            "save it as UTF-8"
        ) from None
    if "\0" in text:
        raise AuthorsCsvError(f"{p}: not a text file (it contains NUL bytes)")
    reader = csv.reader(io.StringIO(text, newline=""))
    for lineno, row in _records(reader, p):
        if not any(cell.strip() for cell in row):
            dropped.append((lineno, "empty row"))
            continue
        if len(row) != N_COLUMNS:
            raise AuthorsCsvError(
                f"{p} line {lineno}: {len(row)} fields, expected {N_COLUMNS} ({', '.join(COLUMNS)})"
            )
        name = row[0].replace("\\", "/").rsplit("/", 1)[-1]
        stamp = parse_stamp(name)
        if stamp is None:
            raise AuthorsCsvError(
                f"{p} line {lineno}, field 'center': {name!r} has no timestamp YYYY_MM_DD_HH_MM_SS_mmm"
            )
        vals: list[float] = []
        for col in range(3, N_COLUMNS):
            raw = row[col].strip()
            try:
                v = float(raw)
            except ValueError:
                raise AuthorsCsvError(
                    f"{p} line {lineno}, field {COLUMNS[col]!r}: {raw!r:.80} is not a number"
                ) from None
            if not math.isfinite(v):
                raise AuthorsCsvError(f"{p} line {lineno}, field {COLUMNS[col]!r}: {raw!r:.80} is not finite")
            vals.append(v)
        if abs(vals[0]) > 1.0:
            raise AuthorsCsvError(
                f"{p} line {lineno}, field 'theta': {vals[0]} is outside "
                "[-1, 1] (expected steering normalized by theta_max)"
            )
        rows.append(vals)
        names.append(name)
        stamps.append(stamp)
        lines.append(lineno)
    if not rows:
        raise AuthorsCsvError(f"{p}: no data rows")
    arr = np.asarray(rows, dtype=np.float64)
    ts = np.asarray(stamps)
    if drop_bogus_last_row and len(arr) >= 3:
        pos = arr[:, 5:8]
        jump = float(np.linalg.norm(pos[-1] - pos[-2]))
        if jump > max_jump:
            dropped.append((lines[-1], f"bogus last row: position jumps {jump:.0f} units"))
            arr, ts, names = arr[:-1], ts[:-1], names[:-1]
    back = np.flatnonzero(np.diff(ts) < 0)
    if len(back):
        i = int(back[0]) + 1
        raise AuthorsCsvError(f"{p} line {lines[i]}, field 'center': timestamp goes backwards")
    return AuthorsDrive(
        path=str(p),
        theta=arr[:, 0].astype(np.float32),
        correction_deg=arr[:, 1],
        t=ts - ts[0],
        timestamp=ts,
        throttle=arr[:, 2].astype(np.float32),
        brake=arr[:, 3].astype(np.float32),
        speed=arr[:, 4].astype(np.float32),
        position=arr[:, 5:8].astype(np.float32),
        rotation=arr[:, 8:12].astype(np.float32),
        image_names=names,
        theta_max_deg=theta_max_deg,
        dropped=sorted(dropped),
    )


def pair_passes(a: AuthorsDrive, b: AuthorsDrive) -> tuple[np.ndarray, np.ndarray]:
    """Align two labeling passes over the same frames by image file name.
    Returns index arrays (ia, ib) of the frames both contain, in a's order."""
    where = {n: i for i, n in enumerate(b.image_names)}
    ia = [i for i, n in enumerate(a.image_names) if n in where]
    ib = [where[a.image_names[i]] for i in ia]
    return np.asarray(ia, dtype=np.int64), np.asarray(ib, dtype=np.int64)


def drive_kind(path: str | Path) -> str:
    """'swerve' or 'lane_change' (and side) from a file name, e.g. 'swerve_left'."""
    stem = Path(path).stem.lower().removeprefix("no_eps_").replace("lanechange", "lane_change")
    return stem
