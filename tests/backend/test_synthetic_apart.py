"""The synthetic backseat driver's passes are kept apart from people's (issue #23, item 6):
left out of the review queue unless asked for, left out of a snapshot (and its preview)
unless ``labels.include_synthetic`` is set, and counted apart in the dashboard's coverage."""

from __future__ import annotations

import pytest

from backend.models import Role
from backseat.sim.demonstrators import make_driver
from backseat.sim.record import record
from tests.backend.drive_helpers import zip_dir

NAME = "synthetic:synthetic-0"


@pytest.fixture
def mixed(admin, login, tmp_path):
    """A simulated drive the synthetic driver labeled whole and a person labeled the first
    10 frames of (completed, not reviewed)."""
    pid = admin.project_id
    sim = record(make_driver("swerve", "left"), seconds=4, seed=2)
    r = admin.post(
        f"/api/projects/{pid}/drives",
        data={"format": "backseat"},
        files=[("file", ("d.zip", zip_dir(sim.save(tmp_path / "sim"))))],
    )
    did, n = r.json()["id"], r.json()["n_frames"]
    assert admin.post(f"/api/drives/{did}/synthetic-labels").status_code == 201
    ann = login("ann", Role.annotator)
    uid = ann.get("/api/auth/me").json()["id"]
    admin.put(f"/api/projects/{pid}/members", json={"user_id": uid, "role": "annotator"})
    admin.post(f"/api/drives/{did}/assignments", json={"user_id": uid})
    lp = ann.post(f"/api/drives/{did}/passes", json={}).json()["id"]
    samples = [{"frame": f, "c_deg": 3.0} for f in range(10)]
    assert (
        ann.post(
            f"/api/passes/{lp}/batches", json={"batch_id": "a", "seq": 0, "samples": samples}
        ).status_code
        == 200
    )
    assert ann.post(f"/api/passes/{lp}/complete").status_code == 200
    return admin, pid, did, n, lp


def test_review_queue_leaves_synthetic_passes_out_unless_asked(mixed):
    admin, pid, _did, _n, lp = mixed
    (item,) = admin.get(f"/api/projects/{pid}/reviews").json()["items"]
    assert item["pass_id"] == lp and item["synthetic"] is False
    both = admin.get(f"/api/projects/{pid}/reviews?synthetic=true").json()["items"]
    assert sorted((i["username"], i["synthetic"]) for i in both) == [("ann", False), (NAME, True)]


def test_every_pass_snapshot_takes_people_only_unless_synthetic_is_included(mixed):
    admin, pid, did, n, _lp = mixed
    hist = f"/api/projects/{pid}/feedback-histogram?drive_ids={did}"
    assert admin.get(hist).json()["n"] == 10  # the preview follows the default: people only
    assert admin.get(hist + "&include_synthetic=true").json()["n"] == n

    r = admin.post(f"/api/projects/{pid}/datasets", json={"name": "people", "fps": None})
    assert r.status_code == 201, r.text
    assert r.json()["n_frames"] == 10
    assert r.json()["params"]["labels"]["include_synthetic"] is False
    r = admin.post(
        f"/api/projects/{pid}/datasets",
        json={"name": "all", "fps": None, "labels": {"include_synthetic": True}},
    )
    assert r.status_code == 201 and r.json()["n_frames"] == n
    # Only the synthetic driver chosen by its account: taken, as asked.
    sid = next(u["id"] for u in admin.get("/api/users").json()["items"] if u["username"] == NAME)
    r = admin.post(
        f"/api/projects/{pid}/datasets",
        json={"name": "synth", "fps": None, "labels": {"annotator_ids": [sid]}},
    )
    assert r.status_code == 201 and r.json()["n_frames"] == n


def test_a_drive_labeled_by_the_synthetic_driver_only_says_how_to_include_it(admin, tmp_path):
    pid = admin.project_id
    sim = record(make_driver("swerve", "left"), seconds=2, seed=3)
    r = admin.post(
        f"/api/projects/{pid}/drives",
        data={"format": "backseat"},
        files=[("file", ("d.zip", zip_dir(sim.save(tmp_path / "sim"))))],
    )
    admin.post(f"/api/drives/{r.json()['id']}/synthetic-labels")
    r = admin.post(f"/api/projects/{pid}/datasets", json={"name": "x"})
    assert r.status_code == 422 and r.json()["error"]["code"] == "empty_dataset"
    assert "include_synthetic" in r.json()["error"]["message"]


def test_dashboard_counts_synthetic_coverage_apart(mixed):
    admin, pid, did, n, _lp = mixed
    (drive,) = admin.get(f"/api/projects/{pid}/team").json()["drives"]
    assert drive["covered_frames"] == 10 and drive["coverage"] == pytest.approx(10 / n)
    assert drive["synthetic_covered_frames"] == n and drive["synthetic_coverage"] == 1.0


def test_a_round_labeled_by_people_takes_synthetic_labels_only_when_asked(admin, login, tmp_path):
    pid = admin.project_id
    sim = record(make_driver("swerve", "left"), seconds=2, seed=3)
    r = admin.post(
        f"/api/projects/{pid}/drives",
        data={"format": "backseat"},
        files=[("file", ("d.zip", zip_dir(sim.save(tmp_path / "sim"))))],
    )
    admin.post(f"/api/drives/{r.json()['id']}/synthetic-labels")
    login("ann", Role.annotator)
    uid = next(u["id"] for u in admin.get("/api/users").json()["items"] if u["username"] == "ann")
    admin.put(f"/api/projects/{pid}/members", json={"user_id": uid, "role": "annotator"})
    body = {
        "preset": "smoke",
        "trials": 1,
        "max_minutes": 0.2,
        "labeler": "annotators",
        "annotator_ids": [uid],
    }
    r = admin.post(f"/api/projects/{pid}/rounds", json=body)
    assert r.status_code == 422 and "include_synthetic" in r.json()["error"]["message"]
    r = admin.post(f"/api/projects/{pid}/rounds", json={**body, "labels": {"include_synthetic": True}})
    assert r.status_code == 201, r.text
