"""An evaluation's trials as drives of the project, to be labeled: the states where the model
fails are where backseat feedback teaches most (a DAgger-like loop, safely in simulation).

Each trial is driven again exactly as it was evaluated (the same environment and trial seed,
so the same track, start and disturbances; the policy is deterministic) and recorded as
:func:`backseat.sim.record.record` records any simulated drive: frames from the simulator's
camera at its rate, θ the steering the car drove with under the policy. Provenance goes in
the drive's meta (``provenance``: model, evaluation, trial, trial seed, round; plus the
track and its seed from the simulator's config), and the drive goes through the one ingest
path, so it is listed, assignable and labelable like any other (the synthetic backseat
driver can label it: the meta names the track).

``rollouts`` is a Celery task on the eval queue (sent by ``POST /api/evaluations/{id}/
rollouts``). It is idempotent by (evaluation, trial, round): a trial already saved for that
round is skipped, so a redelivered message adds nothing.
"""

from __future__ import annotations

import logging
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import Engine, select

from backend.core.config import get_settings
from backend.db import get_engine, read_session, write_session
from backend.importers import ImportOptions
from backend.models import Drive, EvalTrial, Evaluation, Job, Project, TrainedModel
from backend.queue import ROLLOUTS
from backend.services.drives import ingest_in_steps
from backend.services.rounds import ROUND_KEY
from backend.storage import Storage
from backseat.drive import Drive as CoreDrive
from backseat.sim.demonstrators import Driver
from worker.celery_app import app

log = logging.getLogger(__name__)

Policy = Callable[[np.ndarray], float]


class PolicyDriver(Driver):
    """A trained policy in the demonstrators' driver interface (bind, call, describe)."""

    def __init__(self, policy: Policy, describe: dict[str, Any]) -> None:
        self.policy, self._describe = policy, describe

    def bind(self, env: Any) -> PolicyDriver:
        return self

    def __call__(self, obs: np.ndarray | None = None) -> float:
        assert obs is not None, "a policy steers from the camera frame"
        return float(np.clip(self.policy(obs), -1.0, 1.0))

    def describe(self) -> dict[str, Any]:
        return {"driver": "policy", **self._describe}


def record_rollout(
    policy: Policy,
    *,
    track: str,
    track_seed: int | None,
    trial_seed: int,
    seconds: float,
    describe: dict[str, Any],
    split: str = "eval",
) -> CoreDrive:
    """One drive of the policy, reset with ``trial_seed``, for at most ``seconds`` (it ends
    where the car leaves the road). ``split="eval"`` drives an evaluation's trial again as it
    was evaluated (``backseat.evaluate.env_factory``'s environment); ``"train"`` draws a
    training-split track instead (a round's rollouts: never the tracks models are tested on)."""
    from backseat.sim.env import LaneFollowEnv
    from backseat.sim.record import record

    env = LaneFollowEnv(track=track, track_seed=track_seed, split=split, time_limit_s=seconds)
    return record(PolicyDriver(policy, describe), env=env, seconds=seconds, seed=trial_seed)


def ingest_rollout(
    drive: CoreDrive,
    *,
    project_id: int,
    key: str,
    round_: int,
    provenance: dict[str, Any],
    name: str,
    storage: Storage,
    engine: Engine | None = None,
) -> int:
    """Save a recorded rollout as a drive of the project (the one ingest path), tagged with
    its round, provenance and idempotency ``key``; returns the drive id."""
    drive.meta.update({ROUND_KEY: round_}, provenance=provenance, rollout_key=key, name=name)
    with tempfile.TemporaryDirectory(prefix="backseat-rollout-") as tmp:
        folder = drive.save(Path(tmp) / "drive")
        with read_session(engine) as db:
            if db.get(Project, project_id) is None:
                raise ValueError(f"project {project_id} no longer exists")
        # short transactions of its own: the API's writes go ahead meanwhile (SQLite)
        return ingest_in_steps(
            engine or get_engine(),
            storage,
            project_id=project_id,
            source=folder,
            options=ImportOptions(format="backseat"),
        )


def saved_rollouts(db: Any, project_id: int) -> dict[str, int]:
    """Rollout key → drive id of the project's rollouts saved so far (the idempotency check)."""
    return {
        d.meta.get("rollout_key"): d.id
        for d in db.scalars(select(Drive).where(Drive.project_id == project_id, Drive.deleted_at.is_(None)))
        if (d.meta or {}).get("rollout_key")
    }


def rollout_key(evaluation_id: int, trial: int, round_: int) -> str:
    return f"{evaluation_id}:{trial}:{round_}"


def save_rollouts(
    *,
    evaluation_id: int,
    trials: int,
    max_minutes: float,
    round_: int,
    policy: Policy | None = None,
    storage: Storage | None = None,
    engine: Engine | None = None,
) -> list[int]:
    """Save the first ``trials`` trials of the evaluation as drives of its project, in at most
    ``max_minutes`` of drive time in all (the last one cut short); returns the drive ids
    (those saved by an earlier delivery included). ``policy``: the model's (loaded from its
    artifact) unless given."""
    storage = storage or Storage.from_settings(get_settings())
    with write_session(engine) as db:
        ev = db.get(Evaluation, evaluation_id)
        if ev is None:
            raise ValueError(f"evaluation {evaluation_id} no longer exists")
        model = db.get(TrainedModel, ev.model_id)
        assert model is not None
        job = db.get(Job, ev.job_id) if ev.job_id is not None else None
        track_seed = (job.config or {}).get("track_seed") if job is not None else None
        rows = list(
            db.scalars(
                select(EvalTrial)
                .where(EvalTrial.evaluation_id == ev.id)
                .order_by(EvalTrial.trial)
                .limit(trials)
            )
        )
        plan = [(r.trial, int(r.seed), min(r.time_lasted_s + 1.0, ev.max_seconds or 1e9)) for r in rows]
        saved = saved_rollouts(db, ev.project_id)
        project_id, model_id, model_name, track = ev.project_id, model.id, model.name, ev.track
        artifact = model.artifact_key
    if policy is None:
        from backseat.policy import load_policy
        from worker.training import cache_dir

        policy = load_policy(storage.local_dir(artifact, cache_dir()))
    budget_s = max_minutes * 60.0
    ids: list[int] = []
    for trial, seed, lasted in plan:
        key = rollout_key(evaluation_id, trial, round_)
        if key in saved:
            ids.append(saved[key])
            continue
        seconds = min(lasted, budget_s)
        if seconds < 0.1:
            break
        provenance = {
            "source": "rollout",
            "model_id": model_id,
            "model": model_name,
            "evaluation_id": evaluation_id,
            "trial": trial,
            "trial_seed": seed,
            "round": round_,
        }
        drive = record_rollout(
            policy, track=track, track_seed=track_seed, trial_seed=seed, seconds=seconds, describe=provenance
        )
        budget_s -= drive.duration_s + 1.0 / 20.0
        name = f"rollout: {model_name} · evaluation {evaluation_id} trial {trial} (round {round_})"
        ids.append(
            ingest_rollout(
                drive,
                project_id=project_id,
                key=key,
                round_=round_,
                provenance=provenance,
                name=name,
                storage=storage,
                engine=engine,
            )
        )
    return ids


@app.task(name=ROLLOUTS.name)
def rollouts(evaluation_id: int, trials: int, max_minutes: float, round: int) -> dict[str, Any]:  # noqa: A002
    """Save an evaluation's trials as drives (see the module docstring)."""
    ids = save_rollouts(evaluation_id=evaluation_id, trials=trials, max_minutes=max_minutes, round_=round)
    log.info("evaluation %s: rollouts saved as drives %s", evaluation_id, ids)
    return {"evaluation_id": evaluation_id, "drive_ids": ids}
