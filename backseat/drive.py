"""The core's own drive format: one directory per drive.

    <drive>/drive.json      {"format": "backseat-drive/1", "theta_max_deg": 50.0, "fps": 20.0, "meta": {...}}
    <drive>/telemetry.csv   header ``t,theta,speed,x,y,yaw``; one row per frame;
                            t in seconds (strictly increasing), theta normalized to [-1, 1]
                            by theta_max_deg (positive = steer right), speed in m/s,
                            x/y in metres, yaw in radians
    <drive>/frames/000000.jpg ...  optional front-camera frames (RGB on load), one per row

Frames are optional because real label files (the paper authors') come without images.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from backseat.feedback import DEFAULT_THETA_MAX_DEG

FORMAT = "backseat-drive/1"
TELEMETRY_FIELDS = ("t", "theta", "speed", "x", "y", "yaw")


class DriveFormatError(ValueError):
    """A drive on disk is malformed; the message names the file, row and field."""


@dataclass
class Drive:
    """A recorded drive: per-frame telemetry and (optionally) frames."""

    theta: np.ndarray
    """(N,) float32 demonstrated steering, normalized to [-1, 1] by theta_max_deg."""
    t: np.ndarray
    """(N,) float64 timestamps in seconds, strictly increasing."""
    speed: np.ndarray
    """(N,) float32 speed in m/s."""
    pose: np.ndarray
    """(N, 3) float32 x [m], y [m], yaw [rad]."""
    frames: np.ndarray | LazyFrames | None = None
    """(N, H, W, 3) uint8 RGB front-camera frames (in memory, or decoded on access by
    :class:`LazyFrames`), or None for telemetry-only drives."""
    theta_max_deg: float = DEFAULT_THETA_MAX_DEG
    """The vehicle's maximum steering angle: theta = 1 means this many degrees."""
    meta: dict[str, Any] = field(default_factory=dict)
    """Free-form metadata (demonstrator, track seed, simulator, ...)."""

    def __post_init__(self) -> None:
        self.theta = np.asarray(self.theta, dtype=np.float32)
        self.t = np.asarray(self.t, dtype=np.float64)
        self.speed = np.asarray(self.speed, dtype=np.float32)
        self.pose = np.asarray(self.pose, dtype=np.float32).reshape(-1, 3)
        n = len(self.theta)
        for name in ("t", "speed", "pose"):
            if len(getattr(self, name)) != n:
                raise DriveFormatError(f"{name} has {len(getattr(self, name))} rows, theta has {n}")
        if self.frames is not None and len(self.frames) != n:
            raise DriveFormatError(f"frames has {len(self.frames)} frames, telemetry has {n} rows")
        if not np.all(np.isfinite(self.theta)) or np.any(np.abs(self.theta) > 1.0):
            bad = int(np.flatnonzero(~np.isfinite(self.theta) | (np.abs(self.theta) > 1.0))[0])
            raise DriveFormatError(f"row {bad}: theta={self.theta[bad]!r} is not in [-1, 1]")
        if n > 1 and not np.all(np.diff(self.t) > 0):
            bad = int(np.flatnonzero(np.diff(self.t) <= 0)[0]) + 1
            raise DriveFormatError(f"row {bad}: t={self.t[bad]} is not after the previous row")

    def __len__(self) -> int:
        return len(self.theta)

    @property
    def fps(self) -> float:
        if len(self) < 2:
            return 0.0
        return float((len(self) - 1) / (self.t[-1] - self.t[0]))

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self) else 0.0

    def save(self, path: str | Path, *, jpeg_quality: int = 90) -> Path:
        import cv2

        root = Path(path)
        (root / "frames").mkdir(parents=True, exist_ok=True)
        with open(root / "telemetry.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(TELEMETRY_FIELDS)
            for i in range(len(self)):
                x, y, yaw = (float(v) for v in self.pose[i])
                w.writerow(
                    [
                        f"{self.t[i]:.6f}",
                        f"{self.theta[i]:.6f}",
                        f"{self.speed[i]:.4f}",
                        f"{x:.4f}",
                        f"{y:.4f}",
                        f"{yaw:.6f}",
                    ]
                )
        if self.frames is not None:
            params = [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality]
            for i, frame in enumerate(self.frames):
                ok, buf = cv2.imencode(".jpg", cv2.cvtColor(frame, cv2.COLOR_RGB2BGR), params)
                if not ok:
                    raise DriveFormatError(f"frame {i}: JPEG encoding failed")
                (root / "frames" / f"{i:06d}.jpg").write_bytes(buf.tobytes())
        doc = {
            "format": FORMAT,
            "theta_max_deg": self.theta_max_deg,
            "fps": self.fps,
            "frames": self.frames is not None,
            "meta": self.meta,
        }
        (root / "drive.json").write_text(json.dumps(doc, indent=2))
        return root

    @classmethod
    def load(cls, path: str | Path, *, frames: bool | Literal["lazy"] = True) -> Drive:
        """``frames``: True decodes every frame into memory, "lazy" decodes only the frames
        indexed later (in parallel; a 20 Hz hour is ~4 GB decoded, and training samples 2 fps),
        False skips them."""
        root = Path(path)
        doc_path = root / "drive.json"
        try:
            doc = json.loads(doc_path.read_text())
        except FileNotFoundError as e:
            raise DriveFormatError(f"{doc_path}: missing") from e
        except json.JSONDecodeError as e:
            raise DriveFormatError(f"{doc_path}: not JSON ({e})") from e
        if not isinstance(doc, dict):
            raise DriveFormatError(f"{doc_path}: must be a JSON object")
        if doc.get("format") != FORMAT:
            raise DriveFormatError(
                f"{doc_path}: field 'format' is {doc.get('format')!r}, expected {FORMAT!r}"
            )
        theta_max = doc.get("theta_max_deg", DEFAULT_THETA_MAX_DEG)
        if isinstance(theta_max, bool) or not isinstance(theta_max, int | float) or not 0 < theta_max <= 90:
            raise DriveFormatError(
                f"{doc_path}: field 'theta_max_deg' is {theta_max!r}, expected degrees in (0, 90]"
            )
        if not isinstance(doc.get("meta", {}), dict):
            raise DriveFormatError(f"{doc_path}: field 'meta' must be a JSON object")
        cols = read_telemetry(root / "telemetry.csv")
        imgs: np.ndarray | LazyFrames | None = None
        if frames == "lazy" and doc.get("frames"):
            imgs = LazyFrames(root / "frames", len(cols["t"]))
        elif frames and doc.get("frames"):
            imgs = load_frames(root / "frames", len(cols["t"]))
        return cls(
            theta=cols["theta"],
            t=cols["t"],
            speed=cols["speed"],
            pose=np.stack([cols["x"], cols["y"], cols["yaw"]], axis=1),
            frames=imgs,
            theta_max_deg=float(theta_max),
            meta=doc.get("meta", {}),
        )


def read_telemetry(path: Path) -> dict[str, np.ndarray]:
    """Read telemetry.csv, naming the row and field of the first bad value."""
    if not path.is_file():
        raise DriveFormatError(f"{path}: missing")
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None or tuple(h.strip() for h in header) != TELEMETRY_FIELDS:
            raise DriveFormatError(f"{path}: header must be {','.join(TELEMETRY_FIELDS)}, got {header}")
        rows: list[list[float]] = []
        for lineno, row in enumerate(reader, start=2):
            if len(row) != len(TELEMETRY_FIELDS):
                raise DriveFormatError(
                    f"{path} line {lineno}: {len(row)} fields, expected {len(TELEMETRY_FIELDS)}"
                )
            vals = []
            for name, raw in zip(TELEMETRY_FIELDS, row, strict=True):
                try:
                    v = float(raw)
                except ValueError as e:
                    raise DriveFormatError(
                        f"{path} line {lineno}, field {name!r}: {raw!r} is not a number"
                    ) from e
                if not math.isfinite(v):
                    raise DriveFormatError(f"{path} line {lineno}, field {name!r}: {raw!r} is not finite")
                vals.append(v)
            rows.append(vals)
    arr = np.asarray(rows, dtype=np.float64).reshape(-1, len(TELEMETRY_FIELDS))
    return {name: arr[:, i] for i, name in enumerate(TELEMETRY_FIELDS)}


def _decode(path: Path) -> np.ndarray:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise DriveFormatError(f"{path}: missing or not a decodable image")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def load_frames(
    folder: Path, n: int, indices: Sequence[int] | np.ndarray | None = None, workers: int = 4
) -> np.ndarray:
    """Decode frames (all, or those at ``indices``) with a thread pool: OpenCV's JPEG
    decoder releases the GIL, so threads decode in parallel."""
    idx = range(n) if indices is None else [int(i) for i in indices]
    paths = [folder / f"{i:06d}.jpg" for i in idx]
    if not paths:
        return np.zeros((0, 1, 1, 3), np.uint8)
    if len(paths) < 8 or workers <= 1:
        return np.stack([_decode(p) for p in paths])
    with ThreadPoolExecutor(max_workers=workers) as ex:
        return np.stack(list(ex.map(_decode, paths)))


class LazyFrames:
    """A drive's frames, decoded from JPEG only when indexed: ``frames[i]`` is one
    (H, W, 3) frame, ``frames[index_array]`` or ``frames[a:b]`` a decoded (K, H, W, 3)
    stack. Lets a dataset read the 2 fps it trains on from a 20 Hz drive."""

    def __init__(self, folder: Path, n: int, *, workers: int = 4) -> None:
        self.folder, self.n, self.workers = Path(folder), int(n), workers

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, key: int | slice | Sequence[int] | np.ndarray) -> np.ndarray:
        if isinstance(key, int | np.integer):
            i = int(key) + (self.n if key < 0 else 0)
            if not 0 <= i < self.n:
                raise IndexError(f"frame {key} out of range for {self.n} frames")
            return _decode(self.folder / f"{i:06d}.jpg")
        idx = np.arange(self.n)[key] if isinstance(key, slice) else np.asarray(key, dtype=np.int64)
        if idx.dtype == bool:
            idx = np.flatnonzero(idx)
        if len(idx) and (idx.min() < 0 or idx.max() >= self.n):
            raise IndexError(f"frame indices out of range for {self.n} frames")
        return load_frames(self.folder, self.n, idx, workers=self.workers)

    def __iter__(self) -> Iterator[np.ndarray]:
        for i in range(self.n):
            yield self[i]

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        arr = self[:]
        return arr if dtype is None else arr.astype(dtype)
