"""A model measured on a snapshot's recorded drives, without a simulator: offline (how it steers
on the labeled frames, :mod:`backseat.offline_eval`) and replay (how long it would have stayed
near the recorded path, :mod:`backseat.replay`).

The snapshot is usually one of held-out drives (a "test" snapshot); its frozen labels give
θ, c and f. Replay needs each drive's camera geometry: a drive recorded in the built-in
simulator carries it (``meta["camera"]``); a drive without one is left out of the replay and
named in ``skipped``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from backseat.offline_eval import LabeledDrive, frame_table, metrics
from backseat.replay import RecordedDrive, pool, replay
from backseat.sim.camera import CameraParams
from backseat.sim.dynamics import VehicleParams
from backseat.snapshot import Snapshot

KINDS = ("offline", "replay")
BATCH = 64
PLOT_POINTS = 2000
"""Per-frame series kept per drive for the model page's plot (evenly thinned beyond)."""


class RecordedEvalError(ValueError):
    """The snapshot cannot be evaluated this way; the message says why."""


@dataclass
class RecordedEvalResult:
    kind: str
    summary: dict[str, float]
    drives: list[dict[str, Any]] = field(default_factory=list)
    """Per drive: its id and name, its metrics and (offline) the per-frame series."""
    skipped: list[str] = field(default_factory=list)


def _predict(steer_batch: Callable[[np.ndarray], np.ndarray], frames: Any, idx: np.ndarray) -> np.ndarray:
    out = np.empty(len(idx), np.float32)
    for a in range(0, len(idx), BATCH):
        out[a : a + BATCH] = steer_batch(np.asarray(frames[idx[a : a + BATCH]]))
    return out


def _thin(table: dict[str, list[float]]) -> dict[str, list[float]]:
    n = len(table["t"])
    if n <= PLOT_POINTS:
        return table
    keep = np.linspace(0, n - 1, PLOT_POINTS).round().astype(int)
    return {k: [v[i] for i in keep] for k, v in table.items()}


def camera_of(meta: dict[str, Any]) -> CameraParams | None:
    """The drive's camera geometry, when its metadata has one."""
    doc = meta.get("camera")
    if not isinstance(doc, dict):
        return None
    known = {f.name for f in fields(CameraParams)}
    try:
        return CameraParams(**{k: v for k, v in doc.items() if k in known})
    except TypeError:
        return None


def offline(steer_batch: Callable[[np.ndarray], np.ndarray], snap: Snapshot) -> RecordedEvalResult:
    """The offline metrics over every labeled frame of the snapshot."""
    drives = snap.load_drives(frames="lazy")
    preds, labeled, rows = [], [], []
    for sd, drive in zip(snap.drives, drives, strict=True):
        if not len(sd) or drive.frames is None:
            continue
        p = _predict(steer_batch, drive.frames, sd.frames)
        ld = LabeledDrive(sd.theta, sd.correction_deg, sd.f, drive.t[sd.frames], sd.theta_max_deg)
        preds.append(p)
        labeled.append(ld)
        rows.append(
            {
                "drive_id": sd.id,
                "name": sd.name,
                "duration_s": float(drive.t[-1] - drive.t[0]) if len(drive) > 1 else 0.0,
                "metrics": metrics([p], [ld]),
                "series": _thin(frame_table(p, ld)),
            }
        )
    if not labeled:
        raise RecordedEvalError(f"snapshot {snap.name!r} has no labeled frames with images")
    return RecordedEvalResult("offline", metrics(preds, labeled), rows)


def replay_snapshot(
    steer_batch: Callable[[np.ndarray], np.ndarray], snap: Snapshot, *, bound_m: float | None = None
) -> RecordedEvalResult:
    """Replay every drive of the snapshot whose camera is known, at its recorded rate."""
    drives = snap.load_drives(frames="lazy")
    by_camera: dict[CameraParams, list[tuple[Any, Any]]] = {}
    skipped = []
    for sd, drive in zip(snap.drives, drives, strict=True):
        cam = camera_of(drive.meta)
        if cam is None or drive.frames is None or len(drive) < 2:
            skipped.append(
                f"{sd.name or sd.path}: {'no frames' if drive.frames is None else 'camera unknown'}"
            )
            continue
        by_camera.setdefault(cam, []).append((sd, drive))
    if not by_camera:
        raise RecordedEvalError(
            f"no drive of snapshot {snap.name!r} has a known camera (height, pitch, field of view), "
            "which replay needs to synthesize views"
        )
    results, rows = [], []
    extra = {} if bound_m is None else {"bound_m": bound_m}
    for cam, group in by_camera.items():
        recs = [RecordedDrive(np.asarray(d.frames[:]), d.theta, d.speed, d.t) for _, d in group]
        vehicle = VehicleParams(theta_max_deg=group[0][1].theta_max_deg)
        for (sd, _), res in zip(
            group, replay(steer_batch, recs, camera=cam, vehicle=vehicle, **extra), strict=True
        ):
            results.append(res)
            rows.append(
                {"drive_id": sd.id, "name": sd.name, "duration_s": res.elapsed_s, "metrics": res.summary()}
            )
    return RecordedEvalResult("replay", pool(results), rows, skipped)


def evaluate_recorded(
    kind: str, steer_batch: Callable[[np.ndarray], np.ndarray], snap: Snapshot
) -> RecordedEvalResult:
    if kind == "offline":
        return offline(steer_batch, snap)
    if kind == "replay":
        return replay_snapshot(steer_batch, snap)
    raise RecordedEvalError(f"kind {kind!r} is not one of {', '.join(KINDS)}")
