"""The dashboard's endpoints on SQLite and PostgreSQL: team progress, agreement between
annotators (on a tiny drive with known answers and on the authors' two real passes),
feedback histograms before and after a snapshot, and the leaderboard."""

from __future__ import annotations

import numpy as np
import pytest

from backend.models import EvalTrial, Evaluation, Job, JobKind, JobStatus, Role, TrainedModel
from backseat.feedback import compute_feedback
from tests.backend.drive_helpers import authors_csv, core_zip


@pytest.fixture
def admin(login):
    c = login("root", Role.admin)
    r = c.post("/api/projects", json={"name": "P"})
    assert r.status_code == 201, r.text
    c.project_id = r.json()["id"]
    return c


def upload(c, data: bytes, fmt: str, name: str, **form):
    r = c.post(
        f"/api/projects/{c.project_id}/drives",
        files=[("file", (name, data))],
        data={"format": fmt, **{k: str(v) for k, v in form.items()}},
    )
    assert r.status_code == 201, r.text
    return r.json()


def second_pass(c, drive_id: int, data: bytes, annotator: str) -> None:
    r = c.post(
        f"/api/drives/{drive_id}/labels/import",
        data={"annotator": annotator},
        files={"file": ("second.csv", data)},
    )
    assert r.status_code == 201, r.text


def test_team_progress_counts_minutes_drives_and_sessions(admin, login, tmp_path):
    authors = upload(admin, authors_csv(40), "authors", "swerve_left.csv", annotator="jake")
    second_pass(admin, authors["id"], authors_csv(40, c_scale=6.0), "jake-2")
    core = upload(admin, core_zip(tmp_path, n=10), "backseat", "core.zip")
    # a real annotator labels half of the core drive in the app and finishes the pass
    ann = login("ann", Role.annotator)
    ann_id = ann.get("/api/auth/me").json()["id"]
    assert admin.put(f"/api/projects/{admin.project_id}/members", json={"user_id": ann_id}).status_code == 200
    assert admin.post(f"/api/drives/{core['id']}/assignments", json={"user_id": ann_id}).status_code == 201
    lp = ann.post(f"/api/drives/{core['id']}/passes", json={}).json()
    batch = {"batch_id": "b0", "seq": 0, "samples": [{"frame": i, "c_deg": 2.0} for i in range(5)]}
    assert ann.post(f"/api/passes/{lp['id']}/batches", json=batch).status_code == 200
    assert ann.post(f"/api/passes/{lp['id']}/complete").status_code == 200

    r = admin.get(f"/api/projects/{admin.project_id}/team")
    assert r.status_code == 200, r.text
    team = r.json()
    by_name = {a["username"]: a for a in team["annotators"]}
    assert set(by_name) == {"jake", "jake-2", "ann"}
    a = by_name["ann"]
    assert a["labeled_frames"] == 5 and a["drives_labeled"] == 1 and a["drives_done"] == 1
    assert a["drives_assigned"] == 1 and a["sessions"] == 1 and a["last_active"] is not None
    assert a["labeled_minutes"] == pytest.approx(5 * core["duration_s"] / core["n_frames"] / 60)
    assert by_name["jake"]["labeled_minutes"] == pytest.approx(authors["duration_s"] / 60)
    drives = {d["drive_id"]: d for d in team["drives"]}
    assert drives[authors["id"]]["n_annotators"] == 2 and drives[authors["id"]]["coverage"] == 1.0
    assert drives[core["id"]]["n_annotators"] == 1 and drives[core["id"]]["coverage"] == pytest.approx(0.5)
    assert drives[core["id"]]["annotators"][0] == {
        "user_id": ann_id,
        "username": "ann",
        "labeled_frames": 5,
        "fraction": 0.5,
        "completed": True,
    }
    sessions = team["sessions"]
    assert [s["username"] for s in sessions if not s["imported"]] == ["ann"]
    assert {s["username"] for s in sessions if s["imported"]} == {"jake", "jake-2"}

    # someone outside the project does not learn it exists
    outsider = login("eve", Role.annotator)
    assert outsider.get(f"/api/projects/{admin.project_id}/team").status_code == 404


def test_agreement_of_two_passes_with_known_answers(admin):
    n = 40
    d = upload(admin, authors_csv(n), "authors", "swerve_left.csv", annotator="jake")
    second_pass(admin, d["id"], authors_csv(n, c_scale=6.0), "jake-2")  # twice the first pass
    r = admin.get(f"/api/drives/{d['id']}/agreement", params={"max_points": 10})
    assert r.status_code == 200, r.text
    ag = r.json()
    assert ag["annotators"] == ["jake", "jake-2"]
    (pair,) = ag["pairs"]
    c1 = np.array([3.0 * ((i % 5) - 2) for i in range(n)])
    c2 = 2 * c1
    theta = np.array([-0.08 + 0.01 * i for i in range(n)])
    assert pair["n_frames"] == n
    assert pair["pearson_r"] == pytest.approx(1.0)
    assert pair["mean_abs_diff_deg"] == pytest.approx(np.abs(c1 - c2).mean())
    s1 = np.sign(compute_feedback(theta, c1, eps_deg=5.0))
    s2 = np.sign(compute_feedback(theta, c2, eps_deg=5.0))
    assert pair["feedback_sign_agreement"] == pytest.approx((s1 == s2).mean())
    assert 0 < pair["feedback_sign_agreement"] < 1  # 3 deg is inside eps, 6 deg is not
    tl = ag["timeline"]
    assert len(tl["t"]) == len(tl["spread_deg"]) == len(tl["sign_disagreement"]) == 10
    assert tl["frame"][0] == 0 and tl["t"] == sorted(tl["t"])
    # bin 0 holds frames 0-3: spread = |c1 - c2| / 2 per frame, averaged
    assert tl["spread_deg"][0] == pytest.approx(np.abs(c1 - c2)[:4].mean() / 2)
    assert tl["sign_disagreement"][0] == pytest.approx((s1 != s2)[:4].mean())
    assert tl["c_deg"]["jake"][0] == pytest.approx(c1[:4].mean())

    # a single annotator: no pairs, an empty disagreement line
    single = upload(admin, authors_csv(8), "authors", "lane_change_left.csv", annotator="jake")
    ag1 = admin.get(f"/api/drives/{single['id']}/agreement").json()
    assert ag1["pairs"] == [] and ag1["timeline"]["spread_deg"] == []


def test_agreement_on_the_authors_two_real_passes(admin, shared_data):
    """The authors labeled the same swerving drive twice; the passes agree only moderately."""
    d = upload(
        admin,
        (shared_data / "swerve_left.csv").read_bytes(),
        "authors",
        "swerve_left.csv",
        annotator="pass-1",
    )
    second_pass(admin, d["id"], (shared_data / "no_eps_swerve_left.csv").read_bytes(), "pass-2-no-eps")
    ag = admin.get(f"/api/drives/{d['id']}/agreement", params={"max_points": 500}).json()
    (pair,) = ag["pairs"]
    assert pair["n_frames"] > 8000
    assert 0.2 < pair["pearson_r_outside_eps"] < 0.7
    assert 0.3 < pair["feedback_sign_agreement"] < 1.0
    assert pair["mean_abs_diff_deg"] > 1.0
    assert len(ag["timeline"]["t"]) == 500
    spread = [v for v in ag["timeline"]["spread_deg"] if v is not None]
    assert len(spread) > 450 and max(spread) > 2 * np.median(spread)  # disagreement comes in bursts


def test_feedback_histogram_before_and_after_the_snapshot(admin):
    a = upload(admin, authors_csv(40), "authors", "swerve_left.csv", annotator="jake")
    b = upload(admin, authors_csv(20, c_scale=8.0), "authors", "swerve_right.csv", annotator="jake")
    r = admin.get(
        f"/api/projects/{admin.project_id}/feedback-histogram",
        params={"drive_ids": [a["id"], b["id"]], "bins": 20},
    )
    assert r.status_code == 200, r.text
    pre = r.json()
    assert len(pre["edges"]) == 21 and pre["edges"][0] == -1 and pre["edges"][-1] == 1
    assert sum(pre["counts"]) == pre["n"] == 60
    assert pre["positive"] + pre["negative"] + pre["zero"] == pytest.approx(1.0)
    assert 0 < pre["negative"] < 1 and pre["normalizer_deg"] == pytest.approx(16.0)
    assert [p["n"] for p in pre["per_drive"]] == [40, 20]

    r = admin.post(
        f"/api/projects/{admin.project_id}/datasets",
        json={"name": "both", "drive_ids": [a["id"], b["id"]], "fps": None},
    )
    assert r.status_code == 201, r.text
    post = admin.get(f"/api/datasets/{r.json()['id']}/histogram", params={"bins": 20}).json()
    assert post["counts"] == pre["counts"] and post["positive"] == pytest.approx(pre["positive"])
    assert post["normalizer_deg"] == pytest.approx(16.0)
    assert {p["drive_id"] for p in post["per_drive"]} == {a["id"], b["id"]}
    assert admin.get("/api/datasets/999/histogram").status_code == 404


def _model(
    db,
    project_id: int,
    name: str,
    seed: int,
    times: list[float],
    *,
    loss="scalar",
    status=JobStatus.succeeded,
) -> int:
    cfg = {
        "loss": loss,
        "alpha": 1.0,
        "threshold": False,
        "lr": 1e-5,
        "net": "pilotnet",
        "epochs": 5,
        "seed": seed,
    }
    m = TrainedModel(
        project_id=project_id,
        name=name,
        config=cfg,
        metrics={"final": {"val_loss": 0.1, "cloning_error_deg": 2.5}},
        artifact_key=f"models/{name}",
    )
    db.add(m)
    db.flush()
    job = Job(
        project_id=project_id, kind=JobKind.evaluate, status=status, config={"model_id": m.id}, queue="eval"
    )
    db.add(job)
    db.flush()
    ev = Evaluation(
        project_id=project_id,
        model_id=m.id,
        job_id=job.id,
        simulator="lanefollow",
        track="oval",
        trials=len(times),
    )
    db.add(ev)
    db.flush()
    for i, t in enumerate(times):
        db.add(
            EvalTrial(
                evaluation_id=ev.id,
                trial=i,
                seed=i,
                time_lasted_s=t,
                distance_m=10 * t,
                mean_abs_lateral_m=0.3,
                interventions_per_km=1.0,
                reason="time_limit",
            )
        )
    db.commit()
    return m.id


def test_leaderboard_pools_trials_per_model_and_runs_per_config(admin, db):
    pid = admin.project_id
    a = _model(db, pid, "scalar-0", 0, [100.0, 120.0])
    b = _model(db, pid, "scalar-1", 1, [80.0, 100.0])
    bc = _model(db, pid, "bc-0", 0, [60.0, 80.0, 70.0], loss="scalar-bc")
    _model(db, pid, "broken", 0, [500.0], status=JobStatus.failed)  # never shown
    r = admin.get("/api/leaderboard")
    assert r.status_code == 200, r.text
    lb = r.json()
    assert [row["model_id"] for row in lb["rows"]] == [a, b, bc]
    top = lb["rows"][0]["metrics"]["time_lasted_s"]
    assert top == {"mean": 110.0, "std": 10.0, "min": 100.0, "max": 120.0, "n": 2}
    assert lb["rows"][0]["cloning_error_deg"] == 2.5 and lb["rows"][2]["n_trials"] == 3
    assert lb["tracks"] == ["lanefollow/oval"]
    g = lb["groups"][0]
    assert g["model_ids"] == [a, b] and g["config"]["loss"] == "scalar"
    assert g["time_lasted_s_over_runs"] == {"mean": 100.0, "std": 10.0, "min": 90.0, "max": 110.0, "n": 2}
    assert admin.get("/api/leaderboard", params={"track": "other"}).json()["rows"] == []
