"""Takes survive a reload (issue #23, item 10): a batch names the take it belongs to (one press
of play while recording), GET /drives/{id}/labels/takes lists the caller's takes, the last
received first, with the frames each labeled and how many still hold its label, so the
labeling page can undo the last take after a reload as before it."""

from __future__ import annotations

from tests.backend.test_team_workflow import N, mine, team  # noqa: F401 (fixture)


def _send(client, pass_id, bid, seq, frames, c, take=None):
    body = {"batch_id": bid, "seq": seq, "samples": [{"frame": f, "c_deg": c} for f in frames]}
    if take is not None:
        body["take"] = take
    r = client.post(f"/api/passes/{pass_id}/batches", json=body)
    assert r.status_code == 200, r.text
    return r.json()


def test_takes_list_the_last_take_first_and_what_still_holds_its_labels(team):  # noqa: F811
    admin, (ann, bea, _), ids, _pid, (d0, _) = team
    for uid in ids[:2]:
        admin.post(f"/api/drives/{d0}/assignments", json={"user_id": uid})
    lp = ann.post(f"/api/drives/{d0}/passes", json={}).json()["id"]
    t1, t2 = 1_766_390_000_000, 1_766_390_005_000  # the app's takes: their start times in ms
    _send(ann, lp, "a", 0, range(0, 6), 1.0, take=t1)
    _send(ann, lp, "b", 1, range(6, 11), 1.0, take=t1)  # one take, two batches
    _send(ann, lp, "c", 2, range(8, 15), -3.0, take=t2)  # over the end of the first
    _send(ann, lp, "c", 2, range(8, 15), -3.0, take=t2)  # a retry changes nothing
    _send(ann, lp, "d", 3, [19], 5.0)  # a client that sends no take
    other = bea.post(f"/api/drives/{d0}/passes", json={}).json()["id"]
    _send(bea, other, "x", 0, range(N), 2.0, take=t2 + 1)  # someone else's take: not listed

    takes = ann.get(f"/api/drives/{d0}/labels/takes").json()["items"]
    assert [
        (t["take"], t["pass_id"], t["start"], t["end"], t["frames"], t["current_frames"]) for t in takes
    ] == [
        (t2, lp, 8, 14, 7, 7),
        (t1, lp, 0, 10, 11, 8),
    ]

    # The page after a reload: "Undo last take" reverts the last take that still holds labels.
    last = takes[0]
    r = ann.post(
        f"/api/drives/{d0}/labels/edits", json={"kind": "revert", "start": last["start"], "end": last["end"]}
    )
    assert r.status_code == 201
    assert mine(ann, d0, "ann")[6:16] == [1.0] * 5 + [None] * 5
    takes = ann.get(f"/api/drives/{d0}/labels/takes").json()["items"]
    assert [(t["take"], t["current_frames"]) for t in takes] == [(t2, 0), (t1, 11)]


def test_a_take_id_out_of_range_is_refused_naming_the_field(team):  # noqa: F811
    admin, (ann, *_), ids, _pid, (d0, _) = team
    admin.post(f"/api/drives/{d0}/assignments", json={"user_id": ids[0]})
    lp = ann.post(f"/api/drives/{d0}/passes", json={}).json()["id"]
    r = ann.post(
        f"/api/passes/{lp}/batches",
        json={"batch_id": "a", "seq": 0, "samples": [{"frame": 0, "c_deg": 1.0}], "take": -1},
    )
    assert r.status_code == 422 and "take" in r.text
    assert ann.get(f"/api/drives/{d0}/labels/takes").json()["items"] == []
