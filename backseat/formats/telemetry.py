"""Telemetry helpers shared by the readers: numbers from cells, steering to the core's
normalized units, timestamps, and writing the core format's telemetry.csv + drive.json."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from backseat.drive import FORMAT as DRIVE_FORMAT
from backseat.drive import TELEMETRY_FIELDS, Drive, DriveFormatError
from backseat.formats.errors import ImportFailed, OptionRefused
from backseat.formats.options import ImportOptions, options_given


def refuse_if(opts: ImportOptions, **why: str) -> None:
    """Refuse those of the options named in ``why`` that were given (found out while reading)."""
    given = options_given(opts)
    bad = [(k, w) for k, w in why.items() if k in given]
    if bad:
        raise OptionRefused(bad)


def number(raw: object, *, file: str, row: int, name: str) -> float:
    """A finite number from a CSV cell or a JSON value (not a bool, list or missing cell)."""
    if raw is None:
        raise ImportFailed("missing", file=file, row=row, field=name)
    if isinstance(raw, bool) or not isinstance(raw, str | int | float):
        raise ImportFailed(f"{raw!r:.80} is not a number", file=file, row=row, field=name)
    try:
        v = float(raw)
    except (ValueError, OverflowError):
        raise ImportFailed(f"{raw!r:.80} is not a number", file=file, row=row, field=name) from None
    if not math.isfinite(v):
        raise ImportFailed(f"{raw!r:.80} is not finite", file=file, row=row, field=name)
    return v


def is_int(v: object) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def steering_to_normalized(
    values: np.ndarray, opts: ImportOptions, *, file: str, rows: list[int]
) -> np.ndarray:
    units = opts.steering_units or "normalized"
    v = np.asarray(values, dtype=np.float64) * opts.steering_sign
    if units == "degrees":
        v = v / opts.theta_max
    elif units == "radians":
        v = np.degrees(v) / opts.theta_max
    bad = ~np.isfinite(v) | (np.abs(v) > 1.0 + 1e-6)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raw = float(values[i])
        hint = (
            f"expected [-1, 1] ({units}); use steering_units=degrees if the column is in degrees"
            if units == "normalized"
            else f"more than theta_max_deg={opts.theta_max} ({units})"
        )
        raise ImportFailed(f"steering {raw!r} is not valid: {hint}", file=file, row=rows[i], field="steering")
    return np.clip(v, -1.0, 1.0)


def check_times(t: np.ndarray, *, file: str, rows: list[int], name: str = "t") -> None:
    if len(t) > 1:
        d = np.diff(t)
        if not np.all(d > 0):
            i = int(np.flatnonzero(~(d > 0))[0]) + 1
            raise ImportFailed(
                f"timestamp {t[i]:.3f} is not after the previous row's {t[i - 1]:.3f}",
                file=file,
                row=rows[i],
                field=name,
            )


def write_drive(
    out: Path,
    *,
    theta: np.ndarray,
    t: np.ndarray,
    speed: np.ndarray | None = None,
    pose: np.ndarray | None = None,
    frames: bool,
    theta_max_deg: float,
    meta: dict[str, Any],
) -> Drive:
    """telemetry.csv + drive.json in core format (frames already written to out/frames)."""
    n = len(theta)
    try:
        drive = Drive(
            theta=theta,
            t=t,
            speed=np.zeros(n) if speed is None else speed,
            pose=np.zeros((n, 3)) if pose is None else pose,
            theta_max_deg=theta_max_deg,
            meta=meta,
        )
    except DriveFormatError as e:
        raise ImportFailed(str(e), file="telemetry") from None
    if not (np.all(np.isfinite(drive.speed)) and np.all(np.isfinite(drive.pose))):
        raise ImportFailed(
            "speed and pose must be finite (a value overflows 32-bit floats)", file="telemetry"
        )
    (out / "frames").mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(TELEMETRY_FIELDS)
    for i in range(n):
        x, y, yaw = (float(v) for v in drive.pose[i])
        w.writerow(
            [
                f"{drive.t[i]:.6f}",
                f"{drive.theta[i]:.6f}",
                f"{drive.speed[i]:.4f}",
                f"{x:.4f}",
                f"{y:.4f}",
                f"{yaw:.6f}",
            ]
        )
    (out / "telemetry.csv").write_text(buf.getvalue())
    doc = {
        "format": DRIVE_FORMAT,
        "theta_max_deg": theta_max_deg,
        "fps": drive.fps,
        "frames": frames,
        "meta": meta,
    }
    (out / "drive.json").write_text(json.dumps(doc, indent=2))
    return drive
