"""The evaluate task's body: a registered model driven in a simulator for N trials.

Per-trial results go to the ``eval_trials`` rows, videos of the first ``video_trials`` trials
to storage (``evaluations/<id>/trial-XX.webm``), the summary (mean, std, min, max per metric) to the
``evaluations`` row. A redelivered evaluation runs again from its first trial and replaces
the rows (trials are seconds long; only training checkpoints)."""

from __future__ import annotations

import logging
import shutil
import tempfile
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from backend.core.config import get_settings
from backend.db import read_session, write_session
from backend.models import EvalTrial, Evaluation, JobStatus, TrainedModel, utcnow
from backend.storage import Storage
from worker.jobs import Claim
from worker.training import cache_dir

log = logging.getLogger(__name__)


class CheckedPolicy:
    """The policy, checking the job's cancel flag every step (a trial can be minutes). It
    steers batches too, so ``evaluate`` drives all trials side by side with one forward pass
    per step (without it, one trial at a time: 3x slower on 2 cores)."""

    def __init__(self, policy: Any, claim: Claim) -> None:
        self.policy, self.claim = policy, claim

    def __call__(self, obs: np.ndarray) -> float:
        self.claim.check()
        return float(self.policy(obs))

    def steer_batch(self, obs: np.ndarray) -> np.ndarray:
        self.claim.check()
        return np.asarray(self.policy.steer_batch(obs))


def run_evaluate(claim: Claim) -> dict[str, Any]:
    from backseat.evaluate import env_factory, evaluate
    from backseat.policy import load_policy
    from backseat.train import resolve_device

    cfg = claim.config
    storage = Storage.from_settings(get_settings())
    with read_session() as db:
        model = db.get(TrainedModel, cfg["model_id"])
        if model is None:
            raise ValueError(f"model {cfg['model_id']} no longer exists")
        artifact = model.artifact_key
    model_dir = storage.local_dir(artifact, cache_dir())
    device = resolve_device("auto")
    policy = load_policy(model_dir, device=str(device), inference="auto")
    claim.report(
        force=True, message=f"evaluating on {cfg['simulator']}/{cfg['track']}", total_steps=cfg["trials"]
    )
    work = Path(tempfile.mkdtemp(prefix=f"backseat-eval-{claim.job_id}-"))
    try:
        started = time.monotonic()
        trials_done = 0

        def on_trial(done: int, total: int) -> None:
            nonlocal trials_done
            trials_done = done
            claim.report(force=True, step=done, total_steps=total, message=f"trial {done}/{total} done")

        def on_step(fraction: float) -> None:
            # side-by-side trials all end near the end: progress is the simulated time driven
            # (throttled to one write per job_metrics_interval_s), the ETA its wall-clock rate
            elapsed = time.monotonic() - started
            eta = elapsed * (1.0 - fraction) / fraction if fraction >= 0.01 else None
            claim.report(
                progress=round(fraction, 4),
                eta_s=eta,
                message=f"evaluating: {trials_done}/{cfg['trials']} trials done, {fraction:.0%} driven",
            )

        result = evaluate(
            CheckedPolicy(policy, claim),
            env_factory(cfg["simulator"], cfg["track"], cfg.get("track_seed")),
            trials=cfg["trials"],
            seed=cfg.get("seed", 0),
            max_seconds=cfg.get("max_seconds"),
            video_dir=work if cfg.get("video", True) else None,
            # jobs queued before video_trials existed recorded every trial
            video_trials=cfg.get("video_trials", cfg["trials"]),
            progress=on_trial,
            on_step=on_step,
        )
        ev_id = cfg["evaluation_id"]
        keys: dict[int, str] = {}
        for t in result.trials:
            if t.video:
                key = f"evaluations/{ev_id}/trial-{t.trial:02d}.webm"
                storage.write_bytes(key, Path(t.video).read_bytes())
                keys[t.trial] = key
        summary = result.summary()
        with write_session() as db:
            job = claim.locked_job(db)
            ev = db.get(Evaluation, ev_id)
            if ev is None:
                raise ValueError(f"evaluation {ev_id} no longer exists")
            ev.trial_rows.clear()
            db.flush()
            for t in result.trials:
                doc = asdict(t)
                doc["video"] = keys.get(t.trial)
                ev.trial_rows.append(
                    EvalTrial(
                        trial=t.trial,
                        seed=t.seed,
                        time_lasted_s=t.time_lasted_s,
                        distance_m=t.distance_m,
                        mean_abs_lateral_m=t.mean_abs_lateral_m,
                        interventions_per_km=t.interventions_per_km,
                        reason=t.reason,
                        result=doc,
                        video_key=keys.get(t.trial),
                    )
                )
            ev.summary = summary
            ev.finished_at = utcnow()
            job.status = JobStatus.succeeded
            job.finished_at = utcnow()
            job.progress = 1.0
            job.eta_s = 0.0
            job.message = str(result)
            job.result = {"evaluation_id": ev_id, "summary": summary}
        return {"job_id": claim.job_id, "evaluation_id": ev_id, "summary": summary}
    finally:
        shutil.rmtree(work, ignore_errors=True)
