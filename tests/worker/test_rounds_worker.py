"""A round through a REAL Celery worker (the embedded filesystem broker that `make run` uses):
"start next round" with the smoke preset and the synthetic labeler runs the chain — snapshot,
training, evaluation, rollouts on training tracks, synthetic labels — to a leaderboard row
for the round's model, and the next round's snapshot takes the labeled rollouts."""

from __future__ import annotations

import pytest

from tests.conftest import wait_until
from tests.worker.test_jobs_worker import FAST, api, settings, stop  # noqa: F401


@pytest.fixture
def broker() -> str:
    return ""  # the filesystem broker


def test_start_next_round_runs_the_chain_to_a_leaderboard_row(api, settings, start_worker, tmp_path):  # noqa: F811
    from backseat.sim.demonstrators import make_driver
    from backseat.sim.record import record
    from tests.backend.drive_helpers import zip_dir

    pid = api.post("/api/projects", json={"name": "rounds"}).json()["id"]
    demo = record(make_driver("swerve", "left"), seconds=10, seed=3)
    r = api.post(
        f"/api/projects/{pid}/drives",
        data={"format": "backseat"},
        files=[("file", ("d.zip", zip_dir(demo.save(tmp_path / "demo"))))],
    )
    assert r.status_code == 201, r.text
    assert api.post(f"/api/drives/{r.json()['id']}/synthetic-labels").status_code == 201

    worker = start_worker(settings, env=FAST)
    body = {"preset": "smoke", "trials": 2, "max_minutes": 0.5, "labeler": "synthetic", "compare_bc": False}
    rd = api.post(f"/api/projects/{pid}/rounds", json=body)
    assert rd.status_code == 201, rd.text
    done = wait_until(
        lambda: (x := api.get(f"/api/rounds/{rd.json()['id']}").json())["status"] != "running" and x,
        timeout=300,
    )
    stop(worker)
    assert done["status"] == "succeeded" and done["step"] == "done", done
    assert len(done["drive_ids"]) == 2 and "synthetic" in done["message"]
    model_id = done["model"]["model_id"]
    lb = api.get(f"/api/leaderboard?project_id={pid}").json()
    (row,) = [x for x in lb["rows"] if x["model_id"] == model_id]
    assert row["model_name"].startswith("round 1:")
    assert 0 < done["model"]["time_lasted_s"]["mean"] <= 20.0  # the smoke preset: one 20 s trial
    drives = {d["id"]: d for d in api.get(f"/api/projects/{pid}/drives").json()["items"]}
    for i in done["drive_ids"]:
        p = drives[i]["meta"]["provenance"]
        assert (p["model_id"], p["round"], p["split"]) == (model_id, 1, "train")
        labels = api.get(f"/api/drives/{i}/labels").json()["annotators"]
        assert list(labels) == ["synthetic:synthetic-0"]
    nxt = api.post(f"/api/projects/{pid}/rounds", json={"preset": "smoke", "compare_bc": False})
    assert nxt.status_code == 201 and nxt.json()["spec"]["rounds"] == [0, 1]
    snap = api.get(f"/api/datasets/{nxt.json()['snapshot_id']}").json()
    assert set(done["drive_ids"]) < set(snap["params"]["drive_ids"])


def test_a_live_round_with_the_synthetic_intervener_runs_to_completion(api, settings, start_worker, tmp_path):  # noqa: F811
    """Live: the worker drives the round's trained model along with the human-like intervener
    (its task), saves the drive-along with its interventions and labels, and the round is done."""
    from backseat.sim.demonstrators import make_driver
    from backseat.sim.record import record
    from tests.backend.drive_helpers import zip_dir

    pid = api.post("/api/projects", json={"name": "live"}).json()["id"]
    demo = record(make_driver("swerve", "left"), seconds=10, seed=3)
    r = api.post(
        f"/api/projects/{pid}/drives",
        data={"format": "backseat"},
        files=[("file", ("d.zip", zip_dir(demo.save(tmp_path / "demo"))))],
    )
    assert r.status_code == 201, r.text
    assert api.post(f"/api/drives/{r.json()['id']}/synthetic-labels").status_code == 201

    worker = start_worker(settings, env=FAST)
    body = {
        "preset": "smoke",
        "labeler": "live",
        "intervener": "human-like",
        "drive_along_minutes": 0.25,
        "compare_bc": False,
    }
    rd = api.post(f"/api/projects/{pid}/rounds", json=body)
    assert rd.status_code == 201, rd.text
    done = wait_until(
        lambda: (x := api.get(f"/api/rounds/{rd.json()['id']}").json())["status"] != "running" and x,
        timeout=300,
    )
    stop(worker)
    assert (done["status"], done["step"]) == ("succeeded", "done"), done["message"]
    (task,) = done["tasks"]
    assert (
        task["intervener"] == "human-like" and task["completed_at"] and task["drive_ids"] == done["drive_ids"]
    )
    (drive_id,) = done["drive_ids"]
    drive = api.get(f"/api/drives/{drive_id}").json()
    meta = drive["meta"]
    assert drive["round"] == 1 and meta["driven_by"] == {"model_id": done["model"]["model_id"], "round": 1}
    # a weak model on a training track: the intervener took the wheel, and every frame is labeled
    assert meta["interventions"]["count"] >= 1 and meta["drive_along"]["takeovers"] >= 1
    labels = api.get(f"/api/drives/{drive_id}/labels").json()["annotators"]
    assert list(labels) == ["synthetic:intervener-human-like"]
    cov = api.get(f"/api/drives/{drive_id}/coverage").json()["items"]
    assert [c["labeled_frames"] for c in cov] == [drive["n_frames"]]
