"""Interventions: frames of a drive the car's pilot (a trained model) drove, and the frames
where the person took over. Kept in one place, the drive's meta under :data:`KEY`::

    "interventions": {"spans": [[start, end], ...],  # frames the person drove (end exclusive)
                      "count": 2,                    # takeovers: the spans
                      "frames": 37,                  # frames in the spans
                      "engaged_share": 0.81}         # share of frames the pilot drove

A drive without it was driven by a person throughout (or by the simulator's rollout policy).
Donkeycar tubs say it per record (``user/mode``: ``user``, or ``local_angle`` / ``local``
when the pilot steered); :func:`from_engaged` turns that into the meta above."""

from __future__ import annotations

from typing import Any

import numpy as np

KEY = "interventions"
DRIVE_ALONG_KEY = "drive_along"
"""A drive-along's own meta entry (:meth:`backseat.sim.drive_along.DriveAlong.summary`): the
model drove it with a person watching, so the frames outside the spans were watched."""


def from_engaged(engaged: np.ndarray) -> dict[str, Any] | None:
    """The meta entry for a drive whose frames ``engaged`` (bool per frame) the pilot drove;
    None when the pilot drove no frame (a person's drive: nothing to intervene in)."""
    engaged = np.asarray(engaged, dtype=bool)
    if not engaged.any():
        return None
    user = ~engaged
    edges = np.diff(np.concatenate([[0], user.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    spans = [[int(a), int(b)] for a, b in zip(starts, ends, strict=True)]
    return {
        "spans": spans,
        "count": len(spans),
        "frames": int(user.sum()),
        "engaged_share": round(float(engaged.mean()), 4),
    }


def of(meta: dict[str, Any] | None) -> dict[str, Any] | None:
    """A drive's interventions entry when it has a well-formed one."""
    value = (meta or {}).get(KEY)
    return value if isinstance(value, dict) and isinstance(value.get("count"), int) else None


def count(meta: dict[str, Any] | None) -> int:
    entry = of(meta)
    return int(entry["count"]) if entry else 0


def approved_mask(meta: dict[str, Any] | None, corrections_deg: np.ndarray) -> np.ndarray:
    """Per frame: the person watched the model drive and let it be (a drive-along's approved
    frames, the implicit positive feedback of EIL / PVP). On a drive-along those are the
    frames the model steered (outside the spans) with no correction: a nudge records a
    correction, a takeover is a span. All False for any other drive (an offline-labeled car
    drive's zero corrections were given on a replay, not while driving)."""
    c = np.asarray(corrections_deg)
    out = np.zeros(len(c), dtype=bool)
    if not isinstance((meta or {}).get(DRIVE_ALONG_KEY), dict):
        return out
    out[:] = c == 0
    entry = of(meta)
    for a, b in entry["spans"] if entry else []:
        out[int(a) : int(b)] = False
    return out
