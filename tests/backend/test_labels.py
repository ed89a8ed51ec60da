"""Labeling: passes, idempotent ordered batches (retries stored once, nothing lost),
validation, supersede with history, coverage, queue, input settings."""

from __future__ import annotations

import pytest

from backend.models import Role
from tests.backend.drive_helpers import core_zip


@pytest.fixture
def setup(login, tmp_path):
    admin = login("root", Role.admin)
    ann = login("ann", Role.annotator)
    pid = admin.post("/api/projects", json={"name": "P"}).json()["id"]
    ann_id = ann.get("/api/auth/me").json()["id"]
    assert (
        admin.put(f"/api/projects/{pid}/members", json={"user_id": ann_id, "role": "annotator"}).status_code
        == 200
    )
    did = admin.post(
        f"/api/projects/{pid}/drives",
        data={"format": "backseat"},
        files=[("file", ("d.zip", core_zip(tmp_path, n=20)))],
    ).json()["id"]
    return admin, ann, pid, did, ann_id


def batch(bid, seq, frames, c=1.0):
    return {
        "batch_id": bid,
        "seq": seq,
        "samples": [{"frame": f, "c_deg": c, "client_t": f / 20} for f in frames],
    }


def test_assignment_is_required_then_batches_are_idempotent(setup):
    admin, ann, pid, did, ann_id = setup
    assert ann.post(f"/api/drives/{did}/passes", json={}).status_code == 403
    assert ann.get("/api/me/queue").json()["items"] == []
    assert admin.post(f"/api/drives/{did}/assignments", json={"user_id": ann_id}).status_code == 201
    q = ann.get("/api/me/queue").json()["items"]
    assert [i["drive"]["id"] for i in q] == [did] and q[0]["labeled_frames"] == 0
    lp = ann.post(f"/api/drives/{did}/passes", json={"device": {"range_deg": 20}}).json()
    assert lp["number"] == 1 and lp["range_deg"] == 20
    r1 = ann.post(f"/api/passes/{lp['id']}/batches", json=batch("b0", 0, range(0, 10))).json()
    assert r1["accepted"] == 10 and not r1["duplicate"] and r1["pass_labeled_frames"] == 10
    # the client retries after a lost response: stored once
    r2 = ann.post(f"/api/passes/{lp['id']}/batches", json=batch("b0", 0, range(0, 10))).json()
    assert r2["duplicate"] and r2["accepted"] == 10 and r2["pass_labeled_frames"] == 10
    # same id, other content: refused; seq reused by another id: refused
    assert (
        ann.post(f"/api/passes/{lp['id']}/batches", json=batch("b0", 0, [1], 2.0)).json()["error"]["code"]
        == "batch_conflict"
    )
    assert (
        ann.post(f"/api/passes/{lp['id']}/batches", json=batch("bX", 0, [1])).json()["error"]["code"]
        == "seq_conflict"
    )
    # seq 2 before seq 1: the gap is reported, and the late seq 1 does not overwrite seq 2
    r3 = ann.post(f"/api/passes/{lp['id']}/batches", json=batch("b2", 2, [5, 6], -3.0)).json()
    assert r3["missing_seqs"] == [1] and r3["superseded"] == 2
    r4 = ann.post(f"/api/passes/{lp['id']}/batches", json=batch("b1", 1, [5, 6, 10], 4.0)).json()
    assert r4["missing_seqs"] == [] and r4["superseded"] == 0
    labels = ann.get(f"/api/drives/{did}/labels").json()["annotators"]["ann"]
    assert (
        labels[5] == -3.0
        and labels[6] == -3.0
        and labels[10] == 4.0
        and labels[0] == 1.0
        and labels[11] is None
    )
    hist = ann.get(f"/api/drives/{did}/labels/history?start=5&count=1").json()["items"]
    assert [(h["seq"], h["c_deg"], h["current"]) for h in hist] == [
        (0, 1.0, False),
        (1, 4.0, False),
        (2, -3.0, True),
    ]
    cov = admin.get(f"/api/drives/{did}/coverage").json()["items"]
    assert cov == [
        {
            "user_id": ann_id,
            "username": "ann",
            "labeled_frames": 11,
            "n_frames": 20,
            "fraction": 0.55,
            "completed": False,
        }
    ]
    assert ann.post(f"/api/passes/{lp['id']}/complete").json()["completed_at"]
    assert ann.get("/api/me/queue").json()["items"][0]["completed"] is True


def test_second_pass_supersedes_and_validation_names_fields(setup):
    admin, ann, pid, did, ann_id = setup
    admin.post(f"/api/drives/{did}/assignments", json={"user_id": ann_id})
    p1 = ann.post(f"/api/drives/{did}/passes", json={}).json()["id"]
    ann.post(f"/api/passes/{p1}/batches", json=batch("a", 0, range(20), 2.0))
    p2 = ann.post(f"/api/drives/{did}/passes", json={}).json()
    assert p2["number"] == 2
    r = ann.post(f"/api/passes/{p2['id']}/batches", json=batch("a", 0, [3, 4], -1.0)).json()
    labels = ann.get(f"/api/drives/{did}/labels").json()["annotators"]["ann"]
    assert labels[3] == -1.0 and labels[2] == 2.0
    # each pass counts the frames whose current label it holds: frames 3 and 4 moved to pass 2
    assert r["pass_labeled_frames"] == 2
    again = ann.post(f"/api/passes/{p1}/batches", json=batch("a", 0, range(20), 2.0)).json()
    assert again["duplicate"] and again["pass_labeled_frames"] == 18
    bad = {"batch_id": "z", "seq": 1, "samples": [{"frame": 20, "c_deg": 0}, {"frame": 1, "c_deg": 22.5}]}
    err = ann.post(f"/api/passes/{p2['id']}/batches", json=bad).json()["error"]
    assert [d["field"] for d in err["details"]] == ["body.samples.0.frame", "body.samples.1.c_deg"]
    assert "device range ±22.0°" in err["details"][1]["message"]
    # nothing of the refused batch was stored, and its seq stays free
    assert ann.post(f"/api/passes/{p2['id']}/batches", json=batch("z", 1, [1], 0.5)).json()["accepted"] == 1
    # someone else's pass
    assert admin.post(f"/api/passes/{p2['id']}/batches", json=batch("q", 5, [1])).status_code == 403


def test_input_settings_round_trip(setup):
    _admin, ann, *_ = setup
    assert ann.get("/api/me/input-settings").json()["range_deg"] == 22.0
    body = {"device": "wheel", "axis": 2, "invert": True, "dead_zone": 0.1, "gain": 1.5, "range_deg": 30}
    body |= {"takeover_threshold": 0.4, "takeover_hold_s": 1.0, "takeover_button": 4}  # drive-along
    assert ann.put("/api/me/input-settings", json=body).json() == body
    assert ann.get("/api/me/input-settings").json() == body
    assert ann.put("/api/me/input-settings", json={**body, "dead_zone": 2}).status_code == 422


def test_pass_counters_survive_the_migration_that_adds_them(setup, database_url):
    """0006 backfills each pass's batch count, last seq and labeled frames from the rows; the
    batch answers after it are the same as before it (and going down and up again drops no
    batch: on SQLite a table rebuild would have cascaded into them)."""
    from backend.migrate import downgrade, upgrade

    admin, ann, pid, did, ann_id = setup
    admin.post(f"/api/drives/{did}/assignments", json={"user_id": ann_id})
    p1 = ann.post(f"/api/drives/{did}/passes", json={}).json()["id"]
    ann.post(f"/api/passes/{p1}/batches", json=batch("a", 0, range(12), 2.0))
    ann.post(f"/api/passes/{p1}/batches", json=batch("c", 2, range(12, 15), 2.0))  # seq 1 is missing
    p2 = ann.post(f"/api/drives/{did}/passes", json={}).json()["id"]
    ann.post(f"/api/passes/{p2}/batches", json=batch("a", 0, [0, 1, 2], -1.0))

    def answers() -> list[tuple[int, int, list[int]]]:
        out = []
        for lp, body in ((p1, batch("c", 2, range(12, 15), 2.0)), (p2, batch("a", 0, [0, 1, 2], -1.0))):
            r = ann.post(f"/api/passes/{lp}/batches", json=body).json()
            out.append((r["pass_labeled_frames"], r["last_seq"], r["missing_seqs"]))
        return out

    before = answers()
    assert before == [(12, 2, [1]), (3, 0, [])]
    downgrade(database_url, "0005")
    upgrade(database_url, "head")
    after = answers()
    assert after == before


def test_opening_a_drive_again_reuses_the_empty_pass(setup):
    """A new browser (no pass of its own) asks for a pass each visit: an open pass with no
    batch yet is handed back, so the drive's passes are not padded with empty ones."""
    admin, ann, pid, did, ann_id = setup
    admin.post(f"/api/drives/{did}/assignments", json={"user_id": ann_id})
    first = ann.post(f"/api/drives/{did}/passes", json={"device": {"range_deg": 20}}).json()
    again = ann.post(
        f"/api/drives/{did}/passes", json={"device": {"range_deg": 20, "device": "wheel"}}
    ).json()
    assert (again["id"], again["number"], again["device"]["device"]) == (first["id"], 1, "wheel")
    other_range = ann.post(f"/api/drives/{did}/passes", json={"device": {"range_deg": 30}}).json()
    assert other_range["id"] != first["id"]  # its corrections are checked against another range
    assert ann.post(f"/api/passes/{first['id']}/batches", json=batch("b0", 0, range(3))).status_code == 200
    after = ann.post(f"/api/drives/{did}/passes", json={"device": {"range_deg": 20}}).json()
    assert after["id"] not in (first["id"], other_range["id"]) and after["number"] == 3
    listed = ann.get(f"/api/drives/{did}/passes?mine=true").json()["items"]
    assert [p["id"] for p in listed] == [first["id"], other_range["id"], after["id"]]
