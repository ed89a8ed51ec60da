"""The evaluate task's body for evaluations on recorded drives (``simulator`` "offline" or
"replay"): the model run on a snapshot's drives by :mod:`backseat.recorded_eval`.

One ``eval_trials`` row per drive: for replay its elapsed time, distance, mean |offset| and
interventions per km in the simulator's columns; for both, the drive's metrics (and, offline,
the per-frame series the model page plots) in ``result``. The summary has each metric as
``{"mean": pooled value}``, the shape the simulator's summary has, so the leaderboard reads
both alike. A redelivered evaluation runs again and replaces the rows."""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from backend.core.config import get_settings
from backend.db import read_session, write_session
from backend.models import DatasetSnapshot, EvalTrial, Evaluation, JobStatus, TrainedModel, utcnow
from backend.storage import Storage
from worker.evaluation import CheckedPolicy
from worker.jobs import Claim
from worker.training import cache_dir

RECORDED_KINDS = ("offline", "replay")


def snapshot_track(snapshot_id: int) -> str:
    """The ``track`` of an evaluation on a snapshot's recorded drives."""
    return f"snapshot-{snapshot_id}"


def _load_snapshot(storage: Storage, prefix: str) -> Any:
    from backseat.snapshot import load_snapshot

    cache = cache_dir()
    snap_dir = storage.local_dir(prefix, cache)
    if storage.is_local():
        return load_snapshot(snap_dir, Path(storage.path("")))
    snap = load_snapshot(snap_dir, cache)
    for d in snap.drives:
        storage.local_dir(d.path, cache)
    return snap


def state_camera_warnings(rows: list[dict[str, Any]], warnings: dict[str, str]) -> list[str]:
    """Each result row of a drive recorded with a camera the model never saw
    (``warnings``: drive id -> sentence, from recorded_evaluations.camera_warnings) gets its
    sentence as ``camera_warning``: it was measured all the same, and the model page says so
    beside its figures. Returns the sentences of the drives evaluated, once each."""
    for row in rows:
        why = warnings.get(str(row.get("drive_id")))
        if why is not None:
            row["camera_warning"] = why
    return list(dict.fromkeys(r["camera_warning"] for r in rows if "camera_warning" in r))


def run_recorded(claim: Claim) -> dict[str, Any]:
    from backseat.policy import load_policy
    from backseat.recorded_eval import evaluate_recorded
    from backseat.train import resolve_device

    cfg = claim.config
    kind = cfg["simulator"]
    storage = Storage.from_settings(get_settings())
    with read_session() as db:
        model = db.get(TrainedModel, cfg["model_id"])
        if model is None:
            raise ValueError(f"model {cfg['model_id']} no longer exists")
        snap_row = db.get(DatasetSnapshot, cfg["snapshot_id"])
        if snap_row is None:
            raise ValueError(f"dataset snapshot {cfg['snapshot_id']} no longer exists")
        artifact = model.artifact_key
        prefix = snap_row.storage_prefix or f"snapshots/{snap_row.id}/"
    policy = load_policy(
        storage.local_dir(artifact, cache_dir()), device=str(resolve_device("auto")), inference="auto"
    )
    claim.report(force=True, message=f"{kind} evaluation on snapshot {cfg['snapshot_id']}: loading drives")
    snap = _load_snapshot(storage, prefix)
    checked = CheckedPolicy(policy, claim)
    started = time.monotonic()
    frames_total = max(1, sum(d.n_frames if kind == "replay" else len(d) for d in snap.drives))
    done = {"frames": 0}

    def steer_batch(obs: np.ndarray) -> np.ndarray:
        out = checked.steer_batch(obs)
        done["frames"] += len(obs)
        fraction = min(1.0, done["frames"] / frames_total)
        elapsed = time.monotonic() - started
        claim.report(
            progress=round(fraction, 4),
            eta_s=elapsed * (1 - fraction) / fraction if fraction >= 0.01 else None,
            message=f"{kind} evaluation: {fraction:.0%} of the frames",
        )
        return out

    work = Path(tempfile.mkdtemp(prefix=f"backseat-eval-{claim.job_id}-"))
    try:
        result = evaluate_recorded(
            kind,
            steer_batch,
            snap,
            split=cfg.get("split", "all"),
            max_frames=cfg.get("max_frames"),
            video_dir=work if cfg.get("video", True) else None,
        )
        ev_id = cfg["evaluation_id"]
        keys: dict[int, str] = {}
        for k, row in enumerate(result.drives):
            if row.get("video"):
                keys[k] = f"evaluations/{ev_id}/drive-{k:02d}.webm"
                storage.write_bytes(keys[k], Path(row.pop("video")).read_bytes())
    finally:
        shutil.rmtree(work, ignore_errors=True)
    warned = state_camera_warnings(result.drives, cfg.get("camera_warnings") or {})
    summary = {k: {"mean": float(v)} for k, v in result.summary.items()}
    with write_session() as db:
        job = claim.locked_job(db)
        ev = db.get(Evaluation, ev_id)
        if ev is None:
            raise ValueError(f"evaluation {ev_id} no longer exists")
        ev.trial_rows.clear()
        db.flush()
        for k, row in enumerate(result.drives):
            m = row["metrics"]
            ev.trial_rows.append(
                EvalTrial(
                    trial=k,
                    seed=int(row["drive_id"]) if isinstance(row.get("drive_id"), int) else 0,
                    time_lasted_s=float(m.get("elapsed_s", row["duration_s"])),
                    distance_m=float(m.get("distance_m", 0.0)),
                    mean_abs_lateral_m=float(m.get("mean_abs_offset_m", 0.0)),
                    interventions_per_km=float(m.get("interventions_per_km", 0.0)),
                    reason=kind,
                    result=row,
                    video_key=keys.get(k),
                )
            )
        ev.trials = len(result.drives)
        ev.summary = summary
        ev.finished_at = utcnow()
        job.status = JobStatus.succeeded
        job.finished_at = utcnow()
        job.progress = 1.0
        job.eta_s = 0.0
        skipped = f"; left out: {', '.join(result.skipped)}" if result.skipped else ""
        more = f" (and {len(warned) - 1} more drives)" if len(warned) > 1 else ""
        note = f"; warning: {warned[0]}{more}" if warned else ""
        job.message = f"{kind} on {len(result.drives)} recorded drives{skipped}{note}"
        job.result = {
            "evaluation_id": ev_id,
            "summary": summary,
            "skipped": result.skipped,
            "camera_warnings": warned,
        }
    return {"job_id": claim.job_id, "evaluation_id": ev_id, "summary": summary}
