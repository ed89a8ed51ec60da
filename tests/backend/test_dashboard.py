"""The dashboard's endpoints on SQLite and PostgreSQL: team progress, agreement between
annotators (on a tiny drive with known answers and on the authors' two real passes),
feedback histograms before and after a snapshot, and the leaderboard."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from sqlalchemy import func, select, update

from backend.models import (
    Correction,
    EvalTrial,
    Evaluation,
    Job,
    JobKind,
    JobStatus,
    LabelBatch,
    Role,
    TrainedModel,
)
from backseat.feedback import compute_feedback
from tests.backend.drive_helpers import authors_csv, core_zip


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
        "synthetic": False,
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


def labeler(admin, login, name: str, drive_ids: list[int]):
    """A logged-in annotator of the project, assigned these drives."""
    c = login(name, Role.annotator)
    c.user_id = c.get("/api/auth/me").json()["id"]
    r = admin.put(f"/api/projects/{admin.project_id}/members", json={"user_id": c.user_id})
    assert r.status_code == 200, r.text
    for d in drive_ids:
        r = admin.post(f"/api/drives/{d}/assignments", json={"user_id": c.user_id})
        assert r.status_code == 201, r.text
    return c


def new_pass(c, drive_id: int) -> int:
    r = c.post(f"/api/drives/{drive_id}/passes", json={})
    assert r.status_code == 201, r.text
    return r.json()["id"]


def post(c, pass_id: int, seq: int, frames, c_deg) -> None:
    samples = [
        {"frame": int(f), "c_deg": float(v)}
        for f, v in zip(frames, np.broadcast_to(c_deg, len(frames)), strict=True)
    ]
    r = c.post(f"/api/passes/{pass_id}/batches", json={"batch_id": f"b{seq}", "seq": seq, "samples": samples})
    assert r.status_code == 200, r.text


def test_team_counts_current_labels_across_passes_and_late_batches(admin, login, tmp_path, db):
    """The per-annotator counts come from the passes' counters: they must equal the current
    samples, also when a second pass supersedes the first and a late batch is history only."""
    d1 = upload(admin, core_zip(tmp_path, n=20, seed=1), "backseat", "d1.zip")
    d2 = upload(admin, core_zip(tmp_path, n=20, seed=2), "backseat", "d2.zip")
    ann = labeler(admin, login, "ann", [d1["id"]])
    bob = labeler(admin, login, "bob", [d1["id"], d2["id"]])
    carol = labeler(admin, login, "carol", [d2["id"]])
    p1 = new_pass(ann, d1["id"])
    post(ann, p1, 0, range(0, 10), 1.0)
    post(ann, p1, 2, range(5, 13), 2.0)
    post(ann, p1, 1, range(8, 15), 3.0)  # late: frames 8-12 already have seq 2's newer sample
    p2 = new_pass(ann, d1["id"])
    post(ann, p2, 0, range(10, 18), 4.0)  # supersedes pass 1 on frames 10-14
    post(bob, new_pass(bob, d1["id"]), 0, range(15, 20), -1.0)
    post(bob, new_pass(bob, d2["id"]), 0, [0, 1, 2, 3, 4, 2], -2.0)  # frame 2 twice in one batch
    new_pass(carol, d2["id"])  # a pass with nothing in it yet

    team = admin.get(f"/api/projects/{admin.project_id}/team").json()
    current = {
        (d, u): n
        for d, u, n in db.execute(
            select(Correction.drive_id, Correction.user_id, func.count())
            .where(Correction.current.is_(True))
            .group_by(Correction.drive_id, Correction.user_id)
        ).all()
    }
    assert current == {(d1["id"], ann.user_id): 18, (d1["id"], bob.user_id): 5, (d2["id"], bob.user_id): 5}
    drives = {d["drive_id"]: d for d in team["drives"]}
    got = {(d, a["user_id"]): a["labeled_frames"] for d, row in drives.items() for a in row["annotators"]}
    assert got == current
    assert drives[d1["id"]]["covered_frames"] == 20 and drives[d1["id"]]["coverage"] == 1.0
    assert drives[d2["id"]]["covered_frames"] == 5 and drives[d2["id"]]["coverage"] == 0.25
    assert drives[d1["id"]]["n_annotators"] == 2 and drives[d2["id"]]["n_annotators"] == 1
    assert drives[d2["id"]]["n_assigned"] == 2
    by_name = {a["username"]: a for a in team["annotators"]}
    assert by_name["ann"]["labeled_frames"] == 18 and by_name["ann"]["drives_labeled"] == 1
    assert by_name["bob"]["labeled_frames"] == 10 and by_name["bob"]["drives_labeled"] == 2
    fs = d1["duration_s"] / d1["n_frames"]
    assert by_name["bob"]["labeled_minutes"] == pytest.approx(10 * fs / 60)
    # carol opened a pass but labeled nothing: assigned, not an annotator of the drive
    assert by_name["carol"]["labeled_frames"] == 0 and by_name["carol"]["drives_labeled"] == 0
    assert by_name["carol"]["drives_assigned"] == 1 and by_name["carol"]["sessions"] == 0
    assert by_name["carol"]["last_active"] is None
    assert [a["username"] for a in team["annotators"]] == ["ann", "bob", "carol"]  # most minutes first


def _at(s: str) -> datetime:
    return datetime.fromisoformat(s.replace("Z", "+00:00"))


def test_sessions_split_strictly_beyond_the_gap(admin, login, tmp_path, db):
    """Batches exactly 30 min apart are one session, a microsecond more starts another; a
    session lists its drives in the order it first labeled them; equal receipt times keep
    the order the batches were stored in."""
    d1 = upload(admin, core_zip(tmp_path, n=20, seed=1), "backseat", "d1.zip")
    d2 = upload(admin, core_zip(tmp_path, n=40, seed=2), "backseat", "d2.zip")
    imported = upload(admin, authors_csv(12), "authors", "swerve_left.csv", annotator="jake")
    ann = labeler(admin, login, "ann", [d1["id"], d2["id"]])
    p1, p2 = new_pass(ann, d1["id"]), new_pass(ann, d2["id"])
    post(ann, p2, 0, range(0, 4), 1.0)
    post(ann, p1, 0, range(0, 3), 1.0)
    post(ann, p1, 1, range(3, 5), 1.0)
    post(ann, p1, 2, range(5, 10), 1.0)
    post(ann, p2, 1, range(4, 6), 1.0)
    t0 = datetime(2025, 3, 1, 9, 0, 0, 250_000, tzinfo=UTC)
    gap = timedelta(minutes=30)
    times = {
        (p2, 0): t0,
        (p1, 0): t0 + timedelta(seconds=10),
        (p1, 1): t0 + timedelta(seconds=10) + gap,  # exactly the gap: same session
        (p1, 2): t0 + timedelta(seconds=10) + 2 * gap + timedelta(microseconds=1),  # new session
        (p2, 1): t0 + timedelta(seconds=10) + 2 * gap + timedelta(microseconds=1),  # same instant
    }
    for (pass_id, seq), at in times.items():
        db.execute(
            update(LabelBatch)
            .where(LabelBatch.pass_id == pass_id, LabelBatch.seq == seq)
            .values(received_at=at)
        )
    db.commit()

    team = admin.get(f"/api/projects/{admin.project_id}/team").json()
    mine = [s for s in team["sessions"] if s["username"] == "ann"]
    assert [(_at(s["start"]), _at(s["end"])) for s in mine] == [
        (times[p2, 0], times[p1, 1]),
        (times[p1, 2], times[p2, 1]),
    ]
    assert [s["drive_ids"] for s in mine] == [[d2["id"], d1["id"]], [d1["id"], d2["id"]]]
    assert [s["samples"] for s in mine] == [9, 7]
    f1, f2 = d1["duration_s"] / d1["n_frames"], d2["duration_s"] / d2["n_frames"]
    assert mine[0]["labeled_minutes"] == pytest.approx((4 * f2 + 5 * f1) / 60)
    assert mine[1]["labeled_minutes"] == pytest.approx((5 * f1 + 2 * f2) / 60)
    assert not any(s["imported"] for s in mine)
    (jake,) = [s for s in team["sessions"] if s["username"] == "jake"]
    assert jake["imported"] and jake["drive_ids"] == [imported["id"]] and jake["samples"] == 12
    assert team["sessions"] == sorted(team["sessions"], key=lambda s: _at(s["start"]))
    by_name = {a["username"]: a for a in team["annotators"]}
    assert by_name["ann"]["sessions"] == 2 and _at(by_name["ann"]["last_active"]) == times[p2, 1]
    # a shorter gap splits the first session too (the service's parameter)
    from backend.models import Project
    from backend.services import progress

    project = db.get(Project, admin.project_id)
    split = progress.team_progress(db, project=project, session_gap_s=60).sessions
    assert [s.samples for s in split if s.user_id == ann.user_id] == [7, 2, 7]


def _reference_bins(values: np.ndarray, edges: np.ndarray) -> list[float | None]:
    out: list[float | None] = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        chunk = values[lo:hi][~np.isnan(values[lo:hi])]
        out.append(float(chunk.mean()) if len(chunk) else None)
    return out


@pytest.mark.parametrize("max_points", [10, 100])
def test_agreement_of_three_annotators_with_gaps(admin, login, tmp_path, max_points):
    """Three annotators, two of them on part of the drive: pairs on the frames both labeled,
    empty bins as None, spread and sign disagreement only where two or more labeled; bins of
    one frame each when max_points exceeds the drive."""
    n = 30
    d = upload(admin, core_zip(tmp_path, n=n, seed=3), "backseat", "d.zip")
    theta = np.linspace(-0.5, 0.5, n)
    i = np.arange(n)
    full = np.round(12 * np.sin(i / 4.0), 3)
    c = {
        "ann": full,
        "bob": np.where(i < 12, full + 4.0, np.nan),
        "carol": np.where(i >= 8, -full / 2, np.nan),
    }
    for name, values in c.items():
        cl = labeler(admin, login, name, [d["id"]])
        lab = np.flatnonzero(~np.isnan(values))
        post(cl, new_pass(cl, d["id"]), 0, lab, values[lab])
    ag = admin.get(f"/api/drives/{d['id']}/agreement", params={"max_points": max_points}).json()
    assert ag["annotators"] == ["ann", "bob", "carol"]
    pairs = {(p["a"], p["b"]): p for p in ag["pairs"]}
    assert list(pairs) == [("ann", "bob"), ("ann", "carol"), ("bob", "carol")]
    assert [p["n_frames"] for p in pairs.values()] == [12, 22, 4]
    assert pairs["ann", "bob"]["mean_abs_diff_deg"] == pytest.approx(4.0)
    assert pairs["ann", "bob"]["pearson_r"] == pytest.approx(1.0)
    assert pairs["ann", "carol"]["pearson_r"] == pytest.approx(-1.0)
    edges = np.unique(np.linspace(0, n, min(n, max_points) + 1).round().astype(int))
    tl = ag["timeline"]
    assert tl["frame"] == edges[:-1].tolist() and len(tl["t"]) == len(edges) - 1
    for name, values in c.items():
        assert tl["c_deg"][name] == pytest.approx(_reference_bins(values, edges))
    assert None in tl["c_deg"]["bob"] and None in tl["c_deg"]["carol"]
    stack = np.stack(list(c.values()))
    multi = (~np.isnan(stack)).sum(axis=0) >= 2
    spread = np.full(n, np.nan)
    spread[multi] = np.nanstd(stack[:, multi], axis=0)
    signs = np.full(stack.shape, np.nan)
    for k, values in enumerate(stack):
        lab = ~np.isnan(values)
        signs[k, lab] = np.sign(compute_feedback(theta[lab], values[lab], eps_deg=5.0))
    differ = np.full(n, np.nan)
    differ[multi] = (np.nanmin(signs[:, multi], axis=0) != np.nanmax(signs[:, multi], axis=0)).astype(float)
    assert tl["spread_deg"] == pytest.approx(_reference_bins(spread, edges))
    assert tl["sign_disagreement"] == pytest.approx(_reference_bins(differ, edges))
    assert 0 < np.nansum(differ) < multi.sum()  # some frames disagree, not all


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
