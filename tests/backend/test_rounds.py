"""Rounds in snapshots: round 0 = demonstrations and imports, round k = rollouts (their meta
says so); a snapshot takes the chosen rounds only, and says which."""

from __future__ import annotations

from tests.backend.drive_helpers import core_drive, zip_dir


def _labeled_drive(admin, tmp_path, name: str, meta: dict) -> int:
    d = core_drive(n=8, seed=len(name))
    d.meta.update(meta, name=name)
    r = admin.post(
        f"/api/projects/{admin.project_id}/drives",
        data={"format": "backseat"},
        files=[("file", ("d.zip", zip_dir(d.save(tmp_path / name))))],
    )
    assert r.status_code == 201, r.text
    did = r.json()["id"]
    lp = admin.post(f"/api/drives/{did}/passes", json={}).json()["id"]
    samples = [{"frame": i, "c_deg": 3.0 - i} for i in range(8)]
    assert (
        admin.post(
            f"/api/passes/{lp}/batches", json={"batch_id": "a", "seq": 0, "samples": samples}
        ).status_code
        == 200
    )
    return did


def test_a_snapshot_takes_the_chosen_rounds(admin, tmp_path):
    pid = admin.project_id
    demo = _labeled_drive(admin, tmp_path, "demo", {})
    r1 = _labeled_drive(
        admin, tmp_path, "rollout-1", {"round": 1, "provenance": {"source": "rollout", "round": 1}}
    )
    r2 = _labeled_drive(admin, tmp_path, "rollout-2", {"round": 2})

    def snap(name: str, rounds):
        r = admin.post(f"/api/projects/{pid}/datasets", json={"name": name, "fps": None, "rounds": rounds})
        return r

    s = snap("r0", [0])
    assert s.status_code == 201, s.text
    assert s.json()["params"]["drive_ids"] == [demo] and s.json()["params"]["rounds"] == [0]
    assert snap("r01", [1, 0]).json()["params"]["drive_ids"] == [demo, r1]
    assert snap("all", None).json()["params"]["drive_ids"] == [demo, r1, r2]
    assert snap("none", [5]).status_code == 422  # no drive of that round: nothing to freeze
