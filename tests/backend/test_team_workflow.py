"""The annotation team's workflow through the API: review (approve, reject with a comment
that sends the drive back to the queue, resubmit), snapshots of approved / not-rejected
passes only, undo and clear of one's own labels (append-only: the history keeps every
sample), and bulk assignment with an overlap k balanced by remaining minutes."""

from __future__ import annotations

import pytest

from backend.models import Role
from tests.backend.drive_helpers import core_zip

N = 20


@pytest.fixture
def team(login, tmp_path):
    admin = login("root", Role.admin)
    pid = admin.post("/api/projects", json={"name": "P"}).json()["id"]
    anns, ids = [], []
    for name in ("ann", "bea", "cal"):
        c = login(name, Role.annotator)
        uid = c.get("/api/auth/me").json()["id"]
        assert admin.put(f"/api/projects/{pid}/members", json={"user_id": uid}).status_code == 200
        anns.append(c)
        ids.append(uid)
    drives = [
        admin.post(
            f"/api/projects/{pid}/drives",
            data={"format": "backseat"},
            files=[("file", ("d.zip", core_zip(tmp_path, n=N, seed=i)))],
        ).json()["id"]
        for i in range(2)
    ]
    return admin, anns, ids, pid, drives


def label(client, did, frames, c, bid, seq=0, pass_id=None):
    if pass_id is None:
        pass_id = client.post(f"/api/drives/{did}/passes", json={}).json()["id"]
    values = c if isinstance(c, list) else [c] * len(frames)
    samples = [{"frame": f, "c_deg": v} for f, v in zip(frames, values, strict=True)]
    body = {"batch_id": bid, "seq": seq, "samples": samples}
    r = client.post(f"/api/passes/{pass_id}/batches", json=body)
    assert r.status_code == 200, r.text
    return pass_id


def mine(client, did, username):
    return client.get(f"/api/drives/{did}/labels").json()["annotators"].get(username, [None] * N)


def test_reject_sends_the_drive_back_with_the_comment_and_resubmitting_asks_again(team):
    admin, (ann, bea, _), ids, pid, (d0, _) = team
    admin.post(f"/api/drives/{d0}/assignments", json={"user_id": ids[0]})
    lp = label(ann, d0, range(N), 2.0, "a")
    # Not complete yet: nothing to review, and a review is refused.
    assert admin.get(f"/api/projects/{pid}/reviews").json()["items"] == []
    r = admin.post(f"/api/passes/{lp}/review", json={"status": "approved"})
    assert r.status_code == 409 and r.json()["error"]["code"] == "not_completed"
    assert ann.post(f"/api/passes/{lp}/complete").status_code == 200
    (item,) = admin.get(f"/api/projects/{pid}/reviews").json()["items"]
    assert item["pass_id"] == lp and item["username"] == "ann" and item["labeled_frames"] == N

    # Annotators cannot review (their own pass either); a rejection needs a comment.
    assert ann.post(f"/api/passes/{lp}/review", json={"status": "approved"}).status_code == 403
    r = admin.post(f"/api/passes/{lp}/review", json={"status": "rejected", "comment": "  "})
    assert r.status_code == 422 and r.json()["error"]["details"][0]["field"] == "body.comment"
    r = admin.post(f"/api/passes/{lp}/review", json={"status": "rejected", "comment": "frames 5-9 are late"})
    assert r.status_code == 200 and r.json()["review_status"] == "rejected"

    (q,) = ann.get("/api/me/queue").json()["items"]
    assert q["completed"] is False and q["review_status"] == "rejected"
    assert q["review_comment"] == "frames 5-9 are late"
    assert admin.get(f"/api/projects/{pid}/reviews").json()["items"] == []
    assert len(admin.get(f"/api/projects/{pid}/reviews?status=rejected").json()["items"]) == 1

    # Fixed and completed again: back in the review queue, then approved.
    label(ann, d0, range(5, 10), 1.0, "b", seq=1, pass_id=lp)
    assert ann.post(f"/api/passes/{lp}/complete").status_code == 200
    (item,) = admin.get(f"/api/projects/{pid}/reviews").json()["items"]
    assert item["review_status"] is None
    assert admin.post(f"/api/passes/{lp}/review", json={"status": "approved"}).status_code == 200
    (q,) = ann.get("/api/me/queue").json()["items"]
    assert q["completed"] is True and q["review_status"] == "approved"


def test_snapshot_of_approved_passes_leaves_the_rejected_one_out(team):
    admin, (ann, bea, _), ids, pid, (d0, _) = team
    for uid in ids[:2]:
        admin.post(f"/api/drives/{d0}/assignments", json={"user_id": uid})
    good = label(ann, d0, range(N), 3.0, "a")
    bad = label(bea, d0, range(N), [(-1) ** f * f for f in range(N)], "b")  # the careless pass
    ann.post(f"/api/passes/{good}/complete")
    bea.post(f"/api/passes/{bad}/complete")
    admin.post(f"/api/passes/{good}/review", json={"status": "approved"})
    admin.post(f"/api/passes/{bad}/review", json={"status": "rejected", "comment": "sine wave"})

    hist = f"/api/projects/{pid}/feedback-histogram?drive_ids={d0}"
    every = admin.get(hist).json()
    approved = admin.get(hist + "&review=approved").json()
    only_bea = admin.get(hist + f"&annotator_ids={ids[1]}").json()
    assert every["counts"] != approved["counts"]  # the preview follows the choice
    assert approved["counts"] != only_bea["counts"]
    assert admin.get(hist + "&review=maybe").status_code == 422

    r = admin.post(
        f"/api/projects/{pid}/datasets",
        json={"name": "approved", "fps": None, "labels": {"review": "approved"}},
    )
    assert r.status_code == 201, r.text
    snap = r.json()
    assert snap["params"]["labels"] == {
        "annotator_ids": None,
        "review": "approved",
        "include_synthetic": False,
    }
    frozen = admin.get(f"/api/datasets/{snap['id']}/histogram?bins=40").json()
    assert frozen["counts"] == approved["counts"]
    # Only rejected labels chosen: a clear 422, no snapshot.
    r = admin.post(
        f"/api/projects/{pid}/datasets",
        json={"name": "none", "fps": None, "labels": {"annotator_ids": [ids[1]], "review": "approved"}},
    )
    assert r.status_code == 422 and r.json()["error"]["code"] == "empty_dataset"


def test_revert_clear_and_undo_keep_the_history(team):
    admin, (ann, bea, _), ids, pid, (d0, _) = team
    for uid in ids[:2]:
        admin.post(f"/api/drives/{d0}/assignments", json={"user_id": uid})
    lp = label(ann, d0, range(N), 1.0, "a")
    label(ann, d0, range(5, 10), 4.0, "b", seq=1, pass_id=lp)  # a bad take over 5-9
    label(bea, d0, range(N), -2.0, "x")
    before = mine(ann, d0, "ann")
    assert before[5:10] == [4.0] * 5

    # Revert the bad take: frames 5-9 back to their previous label, the rest untouched.
    r = ann.post(f"/api/drives/{d0}/labels/edits", json={"kind": "revert", "start": 0, "end": N - 1})
    assert r.status_code == 201, r.text
    assert mine(ann, d0, "ann")[:5] == [None] * 5  # no earlier label: back to unlabeled
    assert ann.post(f"/api/drives/{d0}/labels/undo").json()["changed_frames"] == N
    r = ann.post(f"/api/drives/{d0}/labels/edits", json={"kind": "revert", "start": 5, "end": 9})
    assert r.status_code == 201, r.text
    assert r.json()["changed_frames"] == 5
    assert mine(ann, d0, "ann") == [1.0] * N
    assert mine(ann, d0, "bea") == [-2.0] * N  # another annotator's labels are not touched
    # Clear a range: unlabeled, counted so in the queue and the pass.
    r = ann.post(f"/api/drives/{d0}/labels/edits", json={"kind": "clear", "start": 0, "end": 3})
    assert r.json()["changed_frames"] == 4
    assert mine(ann, d0, "ann")[:5] == [None] * 4 + [1.0]
    (q,) = ann.get("/api/me/queue").json()["items"]
    assert q["labeled_frames"] == N - 4
    # Undo the clear, then the revert.
    r = ann.post(f"/api/drives/{d0}/labels/undo")
    assert r.status_code == 201 and r.json()["changed_frames"] == 4 and r.json()["kind"] == "undo"
    assert mine(ann, d0, "ann") == [1.0] * N
    assert ann.post(f"/api/drives/{d0}/labels/undo").status_code == 201
    assert mine(ann, d0, "ann") == before
    r = ann.post(f"/api/drives/{d0}/labels/undo")
    assert r.status_code == 409 and r.json()["error"]["code"] == "nothing_to_undo"
    # Append-only: every sample ever sent is still in the history (20 + 5), one current per frame.
    hist = ann.get(f"/api/drives/{d0}/labels/history?count={N}").json()["items"]
    ann_hist = [h for h in hist if h["username"] == "ann"]
    assert len(ann_hist) == N + 5
    assert sorted(h["frame"] for h in ann_hist if h["current"]) == list(range(N))
    # A relabel after a revert is current (the edit does not block new samples).
    ann.post(f"/api/drives/{d0}/labels/edits", json={"kind": "revert", "start": 5, "end": 9})
    label(ann, d0, [6], 2.5, "c", seq=2, pass_id=lp)
    assert mine(ann, d0, "ann")[6] == 2.5
    # Bad ranges and other people's drives.
    r = ann.post(f"/api/drives/{d0}/labels/edits", json={"kind": "clear", "start": 5, "end": N})
    assert r.status_code == 422 and "body.start" in r.json()["error"]["message"]
    cal = team[1][2]
    assert (
        cal.post(f"/api/drives/{d0}/labels/edits", json={"kind": "clear", "start": 0, "end": 1}).status_code
        == 403
    )


def test_bulk_assign_with_overlap_k_balances_minutes(team, tmp_path):
    admin, anns, ids, pid, drives = team
    more = [
        admin.post(
            f"/api/projects/{pid}/drives",
            data={"format": "backseat"},
            files=[("file", ("d.zip", core_zip(tmp_path, n=N, seed=10 + i)))],
        ).json()["id"]
        for i in range(4)
    ]
    all_drives = drives + more  # 6 drives of the same length
    r = admin.post(
        f"/api/projects/{pid}/assignments", json={"drive_ids": all_drives, "user_ids": ids, "k": 2}
    )
    assert r.status_code == 201, r.text
    made = r.json()["created"]
    assert len(made) == 12 and r.json()["kept"] == 0
    per_drive: dict[int, set[int]] = {}
    for a in made:
        per_drive.setdefault(a["drive_id"], set()).add(a["user_id"])
    assert all(len(u) == 2 for u in per_drive.values()) and set(per_drive) == set(all_drives)
    per_user = [sum(a["user_id"] == u for a in made) for u in ids]
    assert per_user == [4, 4, 4]  # 12 assignments over 3 annotators of equal load
    # Again: nothing new, every drive already has k of them.
    r = admin.post(
        f"/api/projects/{pid}/assignments", json={"drive_ids": all_drives, "user_ids": ids, "k": 2}
    )
    assert r.json() == {"created": [], "kept": 6}
    # The queues show them.
    assert len(anns[0].get("/api/me/queue").json()["items"]) == 4
    # Bad input: k above the annotators, a non-member, another project's drive; annotators refused.
    bad = admin.post(
        f"/api/projects/{pid}/assignments", json={"drive_ids": all_drives, "user_ids": ids[:1], "k": 2}
    )
    assert bad.status_code == 422 and "body.k" in bad.json()["error"]["message"]
    bad = admin.post(
        f"/api/projects/{pid}/assignments", json={"drive_ids": [999999], "user_ids": ids, "k": 1}
    )
    assert bad.status_code == 422 and "body.drive_ids" in bad.json()["error"]["message"]
    r = anns[0].post(
        f"/api/projects/{pid}/assignments", json={"drive_ids": all_drives, "user_ids": ids, "k": 1}
    )
    assert r.status_code == 403


def test_team_counts_done_out_of_assigned_and_passes(team):
    admin, (ann, _, _), ids, pid, (d0, d1) = team
    me = admin.get("/api/auth/me").json()["id"]
    for d in (d0, d1):
        admin.post(f"/api/drives/{d}/assignments", json={"user_id": me})
        admin.post(f"/api/drives/{d}/assignments", json={"user_id": ids[0]})
    # The admin completes a drive without labeling it; the annotator labels in three passes.
    empty = admin.post(f"/api/drives/{d0}/passes", json={}).json()["id"]
    admin.post(f"/api/passes/{empty}/complete")
    for k in range(3):
        lp = label(ann, d0, range(k * 5, k * 5 + 5), 1.0, f"p{k}")
        if k == 2:
            ann.post(f"/api/passes/{lp}/complete")
    by_name = {a["username"]: a for a in admin.get(f"/api/projects/{pid}/team").json()["annotators"]}
    assert by_name["root"]["drives_done"] == 1 and by_name["root"]["drives_assigned"] == 2
    assert by_name["ann"]["drives_done"] == 1 and by_name["ann"]["passes"] == 3
    assert by_name["ann"]["sessions"] == 1  # one sitting (batches minutes apart) over three passes
