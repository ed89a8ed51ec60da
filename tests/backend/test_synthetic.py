"""The synthetic backseat driver as an annotator: an admin has it label a simulated drive;
its labels are a pass of an account marked synthetic, shown as such in the queue, the team
dashboard and agreement; a drive without a track is refused, saying why."""

from __future__ import annotations

import numpy as np

from backend.models import Role
from backseat.sim.demonstrators import make_driver
from backseat.sim.labeler import Annotator, track_for_drive
from backseat.sim.record import record
from tests.backend.drive_helpers import core_zip, zip_dir


def _upload(admin, data: bytes) -> dict:
    r = admin.post(
        f"/api/projects/{admin.project_id}/drives",
        data={"format": "backseat"},
        files=[("file", ("d.zip", data))],
    )
    assert r.status_code == 201, r.text
    return r.json()


def test_synthetic_driver_labels_a_simulated_drive(admin, login, tmp_path):
    pid = admin.project_id
    sim = record(make_driver("swerve", "left"), seconds=4, seed=2)
    sim.meta["name"] = "swerve"
    drive = _upload(admin, zip_dir(sim.save(tmp_path / "sim")))
    did, n = drive["id"], drive["n_frames"]
    ann = login("ann", Role.annotator)
    uid = next(u["id"] for u in admin.get("/api/users").json()["items"] if u["username"] == "ann")
    admin.put(f"/api/projects/{pid}/members", json={"user_id": uid, "role": "annotator"})
    admin.post(f"/api/drives/{did}/assignments", json={"user_id": uid})
    assert ann.get("/api/me/queue").json()["items"][0]["synthetic_labels"] is False

    assert ann.post(f"/api/drives/{did}/synthetic-labels").status_code == 403  # admins only
    r = admin.post(f"/api/drives/{did}/synthetic-labels")
    assert r.status_code == 201, r.text
    lp = r.json()
    assert lp["source"] == "synthetic" and lp["completed_at"] is not None
    assert lp["device"]["annotator"] == "synthetic"

    # every frame labeled, with exactly what the core's labeler says for this drive
    labels = admin.get(f"/api/drives/{did}/labels").json()["annotators"]
    name = "synthetic:synthetic-0"
    assert list(labels) == [name]
    want = Annotator().label(sim, track_for_drive(sim))
    assert np.allclose(np.array(labels[name], dtype=float), want, atol=1e-4)
    assert len(labels[name]) == n

    # marked synthetic wherever it shows
    users = {u["username"]: u for u in admin.get("/api/users").json()["items"]}
    assert users[name]["synthetic"] and not users[name]["is_active"]
    assert ann.get("/api/me/queue").json()["items"][0]["synthetic_labels"] is True
    team = admin.get(f"/api/projects/{pid}/team").json()
    (row,) = [a for a in team["annotators"] if a["username"] == name]
    assert row["synthetic"] and row["labeled_frames"] == n
    assert team["drives"][0]["annotators"][0]["synthetic"] is True
    assert [s["synthetic"] for s in team["sessions"]] == [True]
    # a person labels part of it too: agreement names the synthetic one
    p = ann.post(f"/api/drives/{did}/passes", json={}).json()["id"]
    batch = {"batch_id": "a", "seq": 0, "samples": [{"frame": i, "c_deg": 2.0} for i in range(10)]}
    assert ann.post(f"/api/passes/{p}/batches", json=batch).status_code == 200
    agreement = admin.get(f"/api/drives/{did}/agreement").json()
    assert sorted(agreement["annotators"]) == ["ann", name] and agreement["synthetic"] == [name]
    team = admin.get(f"/api/projects/{pid}/team").json()
    assert {a["username"]: a["synthetic"] for a in team["annotators"]} == {"ann": False, name: True}

    # the same labels again would be a duplicate
    again = admin.post(f"/api/drives/{did}/synthetic-labels")
    assert again.status_code == 409 and "already labeled" in again.json()["error"]["message"]


def test_a_drive_without_a_track_is_refused(admin, tmp_path):
    drive = _upload(admin, core_zip(tmp_path, n=6))
    r = admin.post(f"/api/drives/{drive['id']}/synthetic-labels")
    assert r.status_code == 422
    err = r.json()["error"]
    assert "not recorded in the built-in simulator" in err["message"]
    assert err["details"][0]["field"] == "drive_id"
    assert admin.get(f"/api/drives/{drive['id']}/labels").json()["annotators"] == {}
    assert admin.post("/api/drives/999999/synthetic-labels").status_code == 404
