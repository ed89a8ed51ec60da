"""The evaluation leaderboard: finished evaluations per model and track, per training
configuration over its runs (seeds), and the models whose evaluation is still under way."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from sqlalchemy import ColumnElement, select
from sqlalchemy.orm import Session

from backend.models import EvalTrial, Evaluation, Job, JobStatus, TrainedModel
from backend.schemas.dashboard import (
    LeaderboardGroup,
    LeaderboardPending,
    LeaderboardPublic,
    LeaderboardRow,
    Spread,
)

CONFIG_KEYS = ("loss", "alpha", "threshold", "lr", "net", "epochs")
"""What makes two models the same configuration (runs of it differ in seed only)."""
TRIAL_METRICS = ("time_lasted_s", "distance_m", "mean_abs_lateral_m", "interventions_per_km")


def _spread(values: Sequence[float]) -> Spread:
    v = np.asarray(values, dtype=np.float64)
    return Spread(mean=float(v.mean()), std=float(v.std()), min=float(v.min()), max=float(v.max()), n=len(v))


RECORDED_RANK = {"offline": ("mae_target_deg", 1.0), "replay": ("autonomy_pct", -1.0)}
"""How rows of evaluations on recorded drives rank: by error against θ + c (lower first), by
replay autonomy (higher first). Simulator rows rank by time lasted."""


def _mean_time(row: LeaderboardRow) -> float:
    s = row.metrics["time_lasted_s"]
    return s.mean if s else 0.0


def _rank(row: LeaderboardRow) -> tuple[float, int]:
    """Sort key within a leaderboard: best first."""
    if row.recorded is not None and row.simulator in RECORDED_RANK:
        metric, sign = RECORDED_RANK[row.simulator]
        value = row.recorded.get(metric)
        return (sign * value if value is not None and np.isfinite(value) else float("inf"), row.model_id)
    return (-_mean_time(row), row.model_id)


def _recorded(evs: list[Evaluation]) -> dict[str, float] | None:
    """The newest finished recorded evaluation's pooled metrics (they pool over drives, not trials)."""
    if evs[0].simulator not in RECORDED_RANK:
        return None
    summary = evs[-1].summary or {}
    return {k: float(v["mean"]) for k, v in summary.items() if isinstance(v, dict) and "mean" in v}


def _row(
    model: TrainedModel, evs: list[Evaluation], ev_ids: list[int], trials: list[EvalTrial]
) -> LeaderboardRow:
    """One model on one track, over the trials of its evaluations ``ev_ids`` (``evs``)."""
    ev = evs[0]
    cfg = model.config or {}
    final = (model.metrics or {}).get("final") or {}
    return LeaderboardRow(
        model_id=model.id,
        model_name=model.name,
        job_id=model.job_id,
        grid_id=model.grid_id,
        snapshot_id=model.snapshot_id,
        created_at=model.created_at,
        config={k: cfg.get(k) for k in (*CONFIG_KEYS, "seed")},
        val_loss=final.get("val_loss"),
        cloning_error_deg=final.get("cloning_error_deg"),
        simulator=ev.simulator,
        track=ev.track,
        evaluation_ids=ev_ids,
        n_trials=len(trials),
        metrics={m: _spread([getattr(t, m) for t in trials]) for m in TRIAL_METRICS},
        recorded=_recorded(evs),
    )


def leaderboard(
    db: Session,
    *,
    simulator: str | None = None,
    track: str | None = None,
    scope: Sequence[ColumnElement[bool]] = (),
) -> LeaderboardPublic:
    """Per model and track: every finished evaluation's trials pooled (mean, std, min, max of
    each metric), best mean time lasted first. ``groups`` pools the training runs (seeds) of
    the same configuration the paper's way: the spread of the runs' mean time lasted.
    ``scope``: filters on Evaluation (the projects the caller may see)."""
    q = (
        select(Evaluation, TrainedModel)
        .join(TrainedModel, TrainedModel.id == Evaluation.model_id)
        .outerjoin(Job, Job.id == Evaluation.job_id)
        .where((Evaluation.job_id.is_(None)) | (Job.status == JobStatus.succeeded))
        .where(*scope)
        .order_by(Evaluation.id)
    )
    if simulator:
        q = q.where(Evaluation.simulator == simulator)
    if track:
        q = q.where(Evaluation.track == track)
    pairs = db.execute(q).all()
    ev_ids = [e.id for e, _ in pairs] or [-1]
    trials: dict[int, list[EvalTrial]] = {}
    for tr in db.scalars(
        select(EvalTrial).where(EvalTrial.evaluation_id.in_(ev_ids)).order_by(EvalTrial.trial)
    ):
        trials.setdefault(tr.evaluation_id, []).append(tr)
    cells: dict[tuple[int, str, str], tuple[TrainedModel, list[Evaluation], list[int], list[EvalTrial]]] = {}
    for ev, model in pairs:
        _, cell_evs, cell_ids, cell_trials = cells.setdefault(
            (model.id, ev.simulator, ev.track), (model, [], [], [])
        )
        cell_evs.append(ev)
        cell_ids.append(ev.id)
        cell_trials.extend(trials.get(ev.id, []))
    rows = [_row(model, evs, ids, ts) for model, evs, ids, ts in cells.values() if ts]
    rows.sort(key=_rank)
    groups: dict[tuple[Any, ...], tuple[LeaderboardRow, list[int], list[float]]] = {}
    for r in rows:
        if r.recorded is not None:
            continue  # seeds' spread of time lasted: a simulator's figure
        gkey = (r.simulator, r.track, *(str(r.config.get(k)) for k in CONFIG_KEYS))
        _, model_ids, means = groups.setdefault(gkey, (r, [], []))
        model_ids.append(r.model_id)
        means.append(_mean_time(r))
    group_rows = [
        LeaderboardGroup(
            simulator=first.simulator,
            track=first.track,
            config={k: first.config.get(k) for k in CONFIG_KEYS},
            model_ids=model_ids,
            time_lasted_s_over_runs=_spread(means),
        )
        for first, model_ids, means in groups.values()
    ]
    group_rows.sort(key=lambda g: -g.time_lasted_s_over_runs.mean)
    tracks = sorted({f"{r.simulator}/{r.track}" for r in rows})
    return LeaderboardPublic(
        rows=rows,
        groups=group_rows,
        tracks=tracks,
        evaluating=evaluating(db, simulator=simulator, track=track, scope=scope),
    )


def evaluating(
    db: Session,
    *,
    simulator: str | None = None,
    track: str | None = None,
    scope: Sequence[ColumnElement[bool]] = (),
) -> list[LeaderboardPending]:
    """Models whose evaluation is queued or running, with the job's progress and ETA, so a new
    model shows on the leaderboard from the moment its evaluation is queued."""
    q = (
        select(Evaluation, TrainedModel, Job)
        .join(TrainedModel, TrainedModel.id == Evaluation.model_id)
        .join(Job, Job.id == Evaluation.job_id)
        .where(Job.status.in_((JobStatus.queued, JobStatus.running)))
        .where(*scope)
        .order_by(Evaluation.id)
    )
    if simulator:
        q = q.where(Evaluation.simulator == simulator)
    if track:
        q = q.where(Evaluation.track == track)
    return [
        LeaderboardPending(
            model_id=model.id,
            model_name=model.name,
            evaluation_id=ev.id,
            job_id=job.id,
            status=job.status.value,
            simulator=ev.simulator,
            track=ev.track,
            trials=ev.trials,
            trials_done=min(job.step or 0, ev.trials),
            progress=job.progress or 0.0,
            eta_s=job.eta_s if job.status == JobStatus.running else None,
            message=job.message or "",
        )
        for ev, model, job in db.execute(q).all()
    ]
