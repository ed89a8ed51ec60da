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
from pathlib import Path
from typing import Any

import numpy as np

from backseat.offline_eval import LabeledDrive, frame_table, metrics
from backseat.replay import RecordedDrive, pool, replay
from backseat.sim.camera import CameraParams
from backseat.sim.dynamics import VehicleParams
from backseat.snapshot import Snapshot

KINDS = ("offline", "replay")
SPLITS = ("validation", "all")
"""validation: the frames a model trained on the snapshot held out (replay: the stretches of
driving they span); all: every labeled frame (a snapshot of held-out drives)."""
MIN_SPAN_S = 2.0
"""Validation stretches shorter than this are not replayed."""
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


VIDEO_SCALE = 3
"""Frames are drawn this many times larger in the overlay video, so the gauge reads."""


def overlay_video(
    path: Path, frames: np.ndarray, table: dict[str, list[float]], theta_max_deg: float
) -> Path:
    """A VP8 WebM of ``frames`` with the steering drawn on each: the model's (blue), the
    recorded θ (grey) and the asked-for θ + c (green) as ticks on a gauge of ±θ_max, and
    their values in degrees (``table``: :func:`frame_table` of those frames)."""
    import cv2

    from backseat.evaluate import _open_video

    h, w = frames.shape[1] * VIDEO_SCALE, frames.shape[2] * VIDEO_SCALE
    t = table["t"]
    fps = (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 and t[-1] > t[0] else 2.0
    writer = _open_video(path, min(max(fps, 1.0), 30.0), (w, h))
    y0, half = h - 22, w // 2 - 12
    marks = (("predicted_deg", (209, 95, 29), "model"), ("recorded_deg", (160, 160, 160), "recorded"))
    try:
        for i, frame in enumerate(frames):
            img = cv2.resize(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR), (w, h), interpolation=cv2.INTER_NEAREST)
            cv2.line(img, (12, y0), (w - 12, y0), (255, 255, 255), 1, cv2.LINE_AA)
            cv2.line(img, (w // 2, y0 - 8), (w // 2, y0 + 8), (255, 255, 255), 1)
            for key, colour, _ in (("target_deg", (72, 161, 36), "asked"), *marks):
                x = int(round(w / 2 + half * max(-1.0, min(1.0, table[key][i] / theta_max_deg))))
                cv2.line(img, (x, y0 - 12), (x, y0 + 12), colour, 3, cv2.LINE_AA)
            label = "  ".join(
                f"{name} {table[key][i]:+.1f}" for key, _, name in (*marks, ("target_deg", None, "asked"))
            )
            cv2.putText(img, label, (8, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
            writer.write(img)
    finally:
        writer.release()
    return path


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


def _selected(snap: Snapshot, drives: list[Any], split: str, max_frames: int | None) -> list[np.ndarray]:
    """Per drive, positions in its snapshot frames to evaluate on."""
    if split == "all":
        return [np.arange(len(sd)) for sd in snap.drives]
    if split != "validation":
        raise RecordedEvalError(f"split {split!r} is not one of {', '.join(SPLITS)}")
    val = snap.validation_frames([d.t for d in drives], max_frames)
    return [np.searchsorted(sd.frames, v) for sd, v in zip(snap.drives, val, strict=True)]


def offline(
    steer_batch: Callable[[np.ndarray], np.ndarray],
    snap: Snapshot,
    *,
    split: str = "all",
    max_frames: int | None = None,
    video_dir: Path | None = None,
) -> RecordedEvalResult:
    """The offline metrics over the snapshot's labeled frames of ``split``; with ``video_dir``,
    the first drive's frames with the steering drawn on them (``drive-00.webm``), its path in
    that drive's row as ``video``."""
    drives = snap.load_drives(frames="lazy")
    preds: list[np.ndarray] = []
    labeled: list[LabeledDrive] = []
    rows: list[dict[str, Any]] = []
    for sd, drive, pos in zip(snap.drives, drives, _selected(snap, drives, split, max_frames), strict=True):
        if not len(pos) or drive.frames is None:
            continue
        idx = sd.frames[pos]
        p = _predict(steer_batch, drive.frames, idx)
        ld = LabeledDrive(sd.theta[pos], sd.correction_deg[pos], sd.f[pos], drive.t[idx], sd.theta_max_deg)
        preds.append(p)
        labeled.append(ld)
        table = frame_table(p, ld)
        row: dict[str, Any] = {
            "drive_id": sd.id,
            "name": sd.name,
            "duration_s": float(drive.t[-1] - drive.t[0]) if len(drive) > 1 else 0.0,
            "metrics": metrics([p], [ld]),
            "series": _thin(table),
        }
        if video_dir is not None and not rows:
            video = overlay_video(
                Path(video_dir) / "drive-00.webm", np.asarray(drive.frames[idx]), table, ld.theta_max_deg
            )
            row["video"] = str(video)
        rows.append(row)
    if not labeled:
        raise RecordedEvalError(
            f"snapshot {snap.name!r} has no labeled frames with images in split {split!r}"
        )
    return RecordedEvalResult("offline", metrics(preds, labeled), rows)


def _cap_stride(snap: Snapshot, drives: list[Any], max_frames: int | None) -> float:
    """How many of the snapshot's rows a training job's cap (``max_frames``) spreads each
    kept row over (:func:`backseat.datasets.capped_rows`): 1 when it keeps them all."""
    from backseat.datasets import dataset_rows

    n = sum(
        len(dataset_rows(np.asarray(d.t), snap.fps, sd.mask()))
        for sd, d in zip(snap.drives, drives, strict=True)
    )
    return n / max_frames if max_frames and n > max_frames else 1.0


def _spans(
    t: np.ndarray, frames: np.ndarray, fps: float | None, stride: float = 1.0
) -> list[tuple[int, int]]:
    """Stretches [first, last] of consecutive held-out frames (gaps under two sampling steps;
    a step is the snapshot's rate, or the drive's, times the cap's ``stride``)."""
    if not len(frames):
        return []
    step = 1.0 / fps if fps else float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    step *= max(stride, 1.0)
    cuts = np.flatnonzero(np.diff(t[frames]) > 2.0 * step + 1e-6)
    starts, ends = np.r_[0, cuts + 1], np.r_[cuts, len(frames) - 1]
    return [
        (int(frames[a]), int(frames[b]))
        for a, b in zip(starts, ends, strict=True)
        if t[frames[b]] - t[frames[a]] >= MIN_SPAN_S
    ]


def replay_snapshot(
    steer_batch: Callable[[np.ndarray], np.ndarray],
    snap: Snapshot,
    *,
    split: str = "all",
    max_frames: int | None = None,
    bound_m: float | None = None,
) -> RecordedEvalResult:
    """Replay, at the recorded rate, each drive whose camera is known: whole (``all``) or the
    stretches its validation frames span (``validation``)."""
    drives = snap.load_drives(frames="lazy")
    by_camera: dict[CameraParams, list[tuple[Any, Any, tuple[int, int]]]] = {}
    skipped = []
    picked = _selected(snap, drives, split, max_frames)
    stride = _cap_stride(snap, drives, max_frames) if split != "all" else 1.0
    for sd, drive, pos in zip(snap.drives, drives, picked, strict=True):
        cam = camera_of(drive.meta)
        if cam is None or drive.frames is None or len(drive) < 2:
            why = "no frames" if drive.frames is None else "camera unknown"
            skipped.append(f"{sd.name or sd.path}: {why}")
            continue
        spans = [(0, len(drive) - 1)] if split == "all" else _spans(drive.t, sd.frames[pos], snap.fps, stride)
        for span in spans:
            by_camera.setdefault(cam, []).append((sd, drive, span))
    if not by_camera and not any(camera_of(d.meta) for d in drives):
        raise RecordedEvalError(
            f"no drive of snapshot {snap.name!r} has a known camera (height, pitch, field of view), "
            "which replay needs to synthesize views"
        )
    if not by_camera:
        raise RecordedEvalError(
            f"snapshot {snap.name!r} has no stretch of {MIN_SPAN_S:g} s or more to replay in split {split!r}"
        )
    results, rows = [], []
    extra = {} if bound_m is None else {"bound_m": bound_m}
    for cam, group in by_camera.items():
        recs = [
            RecordedDrive(
                np.asarray(d.frames[a : b + 1]), d.theta[a : b + 1], d.speed[a : b + 1], d.t[a : b + 1]
            )
            for _, d, (a, b) in group
        ]
        vehicle = VehicleParams(theta_max_deg=group[0][1].theta_max_deg)
        outcome = replay(steer_batch, recs, camera=cam, vehicle=vehicle, **extra)
        for (sd, d, (a, _b)), res in zip(group, outcome, strict=True):
            results.append(res)
            rows.append(
                {
                    "drive_id": sd.id,
                    "name": sd.name,
                    "from_s": float(d.t[a] - d.t[0]),
                    "duration_s": res.elapsed_s,
                    "metrics": res.summary(),
                }
            )
    return RecordedEvalResult("replay", pool(results), rows, skipped)


def evaluate_recorded(
    kind: str,
    steer_batch: Callable[[np.ndarray], np.ndarray],
    snap: Snapshot,
    *,
    split: str = "all",
    max_frames: int | None = None,
    video_dir: Path | None = None,
) -> RecordedEvalResult:
    """``kind`` offline or replay on the snapshot's ``split`` (see SPLITS); ``max_frames``: the
    training job's cap, so the validation frames are the ones that job held out; ``video_dir``:
    offline, where to write the first drive's overlay video."""
    if kind == "offline":
        return offline(steer_batch, snap, split=split, max_frames=max_frames, video_dir=video_dir)
    if kind == "replay":
        return replay_snapshot(steer_batch, snap, split=split, max_frames=max_frames)
    raise RecordedEvalError(f"kind {kind!r} is not one of {', '.join(KINDS)}")
