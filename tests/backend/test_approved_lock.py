"""Approved work is locked (issue #23, item 4): a clear, a revert, an undo or new labels that
would change an approved pass's labels get a 409 naming the pass and saying to reopen it;
reopening sends it back to review, and the pass's history says who approved it, who reopened
it and who changed what after."""

from __future__ import annotations

from tests.backend.test_team_workflow import N, label, mine, team  # noqa: F401 (fixture)


def _approved_pass(team):  # noqa: F811
    admin, (ann, *_), ids, pid, (d0, _) = team
    admin.post(f"/api/drives/{d0}/assignments", json={"user_id": ids[0]})
    lp = label(ann, d0, range(N), 2.0, "a")
    assert ann.post(f"/api/passes/{lp}/complete").status_code == 200
    assert admin.post(f"/api/passes/{lp}/review", json={"status": "approved"}).status_code == 200
    return admin, ann, pid, d0, lp


def test_approved_pass_refuses_clear_revert_and_new_labels_until_reopened(team):  # noqa: F811
    admin, ann, pid, d0, lp = _approved_pass(team)
    hist = f"/api/projects/{pid}/feedback-histogram?drive_ids={d0}&review=approved"
    before = admin.get(hist).json()
    assert before["n"] == N

    for kind in ("clear", "revert"):
        r = ann.post(f"/api/drives/{d0}/labels/edits", json={"kind": kind, "start": 0, "end": 9})
        assert r.status_code == 409, r.text
        err = r.json()["error"]
        assert err["code"] == "pass_approved"
        assert f"labeling pass {lp}" in err["message"] and "Reopen" in err["message"]
    # More labels in the approved pass, or a new pass relabeling its frames: refused too.
    body = {"batch_id": "late", "seq": 1, "samples": [{"frame": 3, "c_deg": -4.0}]}
    r = ann.post(f"/api/passes/{lp}/batches", json=body)
    assert r.status_code == 409 and r.json()["error"]["code"] == "pass_approved"
    newer = ann.post(f"/api/drives/{d0}/passes", json={}).json()["id"]
    r = ann.post(f"/api/passes/{newer}/batches", json={**body, "seq": 0})
    assert r.status_code == 409 and f"labeling pass {lp}" in r.json()["error"]["message"]
    # A retry of a batch stored before the approval is still answered as a duplicate.
    again = {"batch_id": "a", "seq": 0, "samples": [{"frame": f, "c_deg": 2.0} for f in range(N)]}
    r = ann.post(f"/api/passes/{lp}/batches", json=again)
    assert r.status_code == 200 and r.json()["duplicate"] is True

    # Nothing changed: the labels, the pass and the approved-only preview are as approved.
    assert mine(ann, d0, "ann") == [2.0] * N
    (item,) = admin.get(f"/api/projects/{pid}/reviews?status=approved").json()["items"]
    assert item["labeled_frames"] == N
    assert admin.get(hist).json()["counts"] == before["counts"]

    # Reopened (by its annotator): back in the review queue, marked reopened; now editable.
    r = ann.post(f"/api/passes/{lp}/reopen", json={"comment": "frames 0-9 were late"})
    assert r.status_code == 200 and r.json()["review_status"] is None
    (pending,) = admin.get(f"/api/projects/{pid}/reviews").json()["items"]
    assert pending["pass_id"] == lp and pending["reopened"] is True
    r = ann.post(f"/api/drives/{d0}/labels/edits", json={"kind": "clear", "start": 0, "end": 9})
    assert r.status_code == 201 and r.json()["changed_frames"] == 10
    assert admin.get(hist).json()["n"] == 0  # not approved any more: out of approved-only data
    r = ann.post(f"/api/passes/{lp}/reopen", json={})
    assert r.status_code == 409 and r.json()["error"]["code"] == "not_approved"


def test_undo_of_an_edit_made_before_approval_is_refused(team):  # noqa: F811
    admin, (ann, *_), ids, pid, (d0, _) = team
    admin.post(f"/api/drives/{d0}/assignments", json={"user_id": ids[0]})
    lp = label(ann, d0, range(N), 2.0, "a")
    assert (
        ann.post(f"/api/drives/{d0}/labels/edits", json={"kind": "clear", "start": 0, "end": 4}).status_code
        == 201
    )
    ann.post(f"/api/passes/{lp}/complete")
    admin.post(f"/api/passes/{lp}/review", json={"status": "approved"})
    r = ann.post(f"/api/drives/{d0}/labels/undo")
    assert r.status_code == 409 and r.json()["error"]["code"] == "pass_approved"
    assert mine(ann, d0, "ann")[:5] == [None] * 5


def test_history_shows_who_changed_what_after_approval(team):  # noqa: F811
    admin, ann, pid, d0, lp = _approved_pass(team)
    assert admin.post(f"/api/passes/{lp}/reopen", json={"comment": "one more look"}).status_code == 200
    ann.post(f"/api/drives/{d0}/labels/edits", json={"kind": "clear", "start": 0, "end": 3})
    label(ann, d0, [0, 1], 1.0, "fix", seq=1, pass_id=lp)
    ann.post(f"/api/passes/{lp}/complete")
    admin.post(f"/api/passes/{lp}/review", json={"status": "approved"})

    r = admin.get(f"/api/passes/{lp}/history")
    assert r.status_code == 200, r.text
    events = [
        (e["kind"], e["username"], e["after_approval"], e.get("frames"), e.get("samples"))
        for e in r.json()["events"]
    ]
    assert events == [
        ("labels", "ann", False, None, N),
        ("approved", "root", False, None, None),
        ("reopened", "root", True, None, None),
        ("clear", "ann", True, 4, None),
        ("labels", "ann", True, None, 2),
        ("approved", "root", True, None, None),
    ]
    assert r.json()["events"][2]["comment"] == "one more look"
    assert ann.get(f"/api/passes/{lp}/history").status_code == 200  # its annotator may read it
