"""An evaluation's trials as drives: the API that sends them to labeling (access, validation,
the Celery message) and the eval worker's body (worker/rollouts.py) run in-process on the
real database and storage. The policy is a fixed function of the frame instead of a trained
network (training one is tests/worker's business); the evaluation is a real one of it."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np

from backend.models import DatasetSnapshot, EvalTrial, Evaluation, Job, JobKind, JobStatus, Role, TrainedModel
from backend.storage import Storage
from backseat.evaluate import env_factory, evaluate
from worker.rollouts import save_rollouts


def policy(obs: np.ndarray) -> float:
    """Steers by the image: deterministic, and different on every frame."""
    return float(np.clip((obs[60:, :80].mean() - obs[60:, 80:].mean()) / 40.0, -1, 1))


def _evaluated_model(db, pid: int, trials: int = 3) -> tuple[int, list]:
    snap = DatasetSnapshot(project_id=pid, name="s", status="ready", n_frames=1)
    db.add(snap)
    db.flush()
    job = Job(project_id=pid, kind=JobKind.evaluate, status=JobStatus.succeeded, config={"track_seed": None})
    model = TrainedModel(project_id=pid, name="m1", snapshot_id=snap.id, config={}, artifact_key="models/x")
    db.add_all([job, model])
    db.flush()
    result = evaluate(policy, env_factory("lanefollow", "easy"), trials=trials, seed=4, max_seconds=20)
    ev = Evaluation(
        project_id=pid,
        model_id=model.id,
        job_id=job.id,
        simulator="lanefollow",
        track="easy",
        trials=trials,
        seed=4,
        max_seconds=20,
    )
    ev.trial_rows = [
        EvalTrial(
            trial=t.trial,
            seed=t.seed,
            time_lasted_s=t.time_lasted_s,
            distance_m=t.distance_m,
            mean_abs_lateral_m=t.mean_abs_lateral_m,
            interventions_per_km=t.interventions_per_km,
            reason=t.reason,
            result=asdict(t),
        )
        for t in result.trials
    ]
    db.add(ev)
    db.commit()
    return ev.id, result.trials


def test_send_to_labeling_queues_the_rollouts(admin, login, db, app):
    pid = admin.project_id
    ev_id, _ = _evaluated_model(db, pid, trials=2)
    sent = []
    app.state.celery.send_task = lambda name, **kw: sent.append((name, kw))  # the broker's side: tests/worker
    r = admin.post(f"/api/evaluations/{ev_id}/rollouts", json={"trials": 5, "max_minutes": 2, "round": 1})
    assert r.status_code == 202, r.text
    assert r.json() == {"evaluation_id": ev_id, "trials": 2, "max_minutes": 2.0, "round": 1}
    assert sent == [
        (
            "backseat.rollouts",
            {
                "kwargs": {"evaluation_id": ev_id, "trials": 2, "max_minutes": 2.0, "round": 1},
                "queue": "eval",
            },
        )
    ]
    bad = admin.post(f"/api/evaluations/{ev_id}/rollouts", json={"trials": 0, "max_minutes": 0})
    assert bad.status_code == 422
    fields = {d["field"] for d in bad.json()["error"]["details"]}
    assert {"body.trials", "body.max_minutes"} <= fields
    ann = login("ann", Role.annotator)
    uid = next(u["id"] for u in admin.get("/api/users").json()["items"] if u["username"] == "ann")
    admin.put(f"/api/projects/{pid}/members", json={"user_id": uid, "role": "annotator"})
    assert ann.post(f"/api/evaluations/{ev_id}/rollouts", json={}).status_code == 403
    assert admin.post("/api/evaluations/99999/rollouts", json={}).status_code == 404
    assert len(sent) == 1


def test_rollouts_are_the_evaluated_trials_with_their_provenance(admin, db, app, settings):
    pid = admin.project_id
    ev_id, trials = _evaluated_model(db, pid, trials=3)
    storage = Storage.from_settings(settings)
    ids = save_rollouts(
        evaluation_id=ev_id,
        trials=2,
        max_minutes=10,
        round_=1,
        policy=policy,
        storage=storage,
        engine=app.state.engine,
    )
    assert len(ids) == 2
    drives = admin.get(f"/api/projects/{pid}/drives").json()["items"]
    assert [d["id"] for d in drives] == ids
    for d, t in zip(drives, trials, strict=False):
        p = d["meta"]["provenance"]
        assert (p["source"], p["evaluation_id"], p["trial"], p["trial_seed"], p["round"]) == (
            "rollout",
            ev_id,
            t.trial,
            t.seed,
            1,
        )
        assert p["model"] == "m1" and d["meta"]["round"] == 1 and d["meta"]["track"] == "easy"
        assert d["meta"]["track_seed"] == t.track_seed
        # driven again exactly as evaluated: the same steps, to the same end
        assert d["n_frames"] == t.steps and d["meta"]["reason"] == t.reason
        frames = admin.get(f"/api/drives/{d['id']}/frames?count={d['n_frames']}").json()["items"]
        assert np.allclose(np.diff([f["t"] for f in frames]), 0.05)
        assert d["has_images"]
    # a redelivered message adds nothing
    again = save_rollouts(
        evaluation_id=ev_id,
        trials=2,
        max_minutes=10,
        round_=1,
        policy=policy,
        storage=storage,
        engine=app.state.engine,
    )
    assert again == ids and len(admin.get(f"/api/projects/{pid}/drives").json()["items"]) == 2
    # the cap on minutes: round 2 of the same trials in at most 1.5 s of drive time
    capped = save_rollouts(
        evaluation_id=ev_id,
        trials=3,
        max_minutes=0.025,
        round_=2,
        policy=policy,
        storage=storage,
        engine=app.state.engine,
    )
    got = [d for d in admin.get(f"/api/projects/{pid}/drives").json()["items"] if d["id"] in capped]
    assert sum(d["n_frames"] for d in got) <= 1.5 * 20 + len(got)
    # the synthetic backseat driver can label a rollout (its meta names the track)
    assert admin.post(f"/api/drives/{ids[0]}/synthetic-labels").status_code == 201
    assert Path(settings.storage_url).is_dir()
