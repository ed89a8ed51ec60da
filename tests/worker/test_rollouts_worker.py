"""Rollouts sent to labeling through a REAL Celery worker: a smoke model trained and
evaluated by the worker, then its trial saved as a drive of the project by the worker's
``backseat.rollouts`` task, with its provenance."""

from __future__ import annotations

from tests.conftest import wait_until
from tests.worker.conftest import make_snapshot
from tests.worker.test_jobs_worker import FAST, api, broker, settings, stop, wait_status  # noqa: F401


def test_an_evaluated_trial_becomes_a_drive_of_the_project(api, settings, start_worker):  # noqa: F811
    snapshot_id = make_snapshot(api.app_state.engine, settings.storage_url)
    worker = start_worker(settings, env=FAST)
    r = api.post(
        "/api/jobs",
        json={"preset": "smoke", "config": {"snapshot_id": snapshot_id}, "evaluate": [{"track": "easy"}]},
    )
    assert r.status_code == 201, r.text
    done = wait_status(api, r.json()["id"], timeout=180)
    assert done["status"] == "succeeded", done
    model_id = done["model_id"]
    ev = wait_until(
        lambda: (
            (items := api.get(f"/api/models/{model_id}/evaluations").json()["items"])
            and items[0]["status"] == "succeeded"
            and items[0]
        ),
        timeout=300,  # a deadline, not a speed check: it took 15 s alone and >120 s once under load
    )
    pid = api.get(f"/api/models/{model_id}").json()["project_id"]
    before = {d["id"] for d in api.get(f"/api/projects/{pid}/drives").json()["items"]}
    r = api.post(f"/api/evaluations/{ev['id']}/rollouts", json={"trials": 1, "max_minutes": 1, "round": 1})
    assert r.status_code == 202, r.text
    new = wait_until(
        lambda: [d for d in api.get(f"/api/projects/{pid}/drives").json()["items"] if d["id"] not in before],
        timeout=120,
    )
    stop(worker)
    (drive,) = new
    trial = ev["trial_rows"][0]
    p = drive["meta"]["provenance"]
    assert (p["model_id"], p["evaluation_id"], p["trial"], p["trial_seed"], p["round"]) == (
        model_id,
        ev["id"],
        0,
        trial["seed"],
        1,
    )
    assert drive["meta"]["track"] == "easy" and drive["has_images"]
    # driven again as evaluated: as many frames as the trial lasted (to its failure, or the cap)
    assert abs(drive["duration_s"] + 0.05 - min(trial["time_lasted_s"], 60.0)) < 0.11
