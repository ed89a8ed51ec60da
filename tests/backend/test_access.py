"""Access matrix: every drives/frames/labels/feedback/datasets/export/members endpoint
for each role, including a user of another project (404: ids do not leak) and anonymous."""

from __future__ import annotations

from typing import Any

from fastapi.testclient import TestClient

from backend.models import Role
from tests.backend.drive_helpers import core_zip

OK = "ok"
ROLES = ("annotator", "viewer", "outsider", "anonymous", "admin")  # admin last: its DELETEs change state


def test_access_matrix(app, login, tmp_path):
    admin = login("root", Role.admin)
    ann = login("ann", Role.annotator)
    viewer = login("vic", Role.viewer)
    outsider = login("out", Role.annotator)
    anon = TestClient(app, base_url="https://testserver")
    pid = admin.post("/api/projects", json={"name": "P"}).json()["id"]
    other_pid = admin.post("/api/projects", json={"name": "Other"}).json()["id"]
    ids = {
        n: c.get("/api/auth/me").json()["id"] for n, c in (("ann", ann), ("vic", viewer), ("out", outsider))
    }
    admin.put(f"/api/projects/{pid}/members", json={"user_id": ids["ann"], "role": "annotator"})
    admin.put(f"/api/projects/{pid}/members", json={"user_id": ids["vic"], "role": "viewer"})
    admin.put(f"/api/projects/{other_pid}/members", json={"user_id": ids["out"], "role": "annotator"})
    zipped = core_zip(tmp_path, n=6)
    did = admin.post(
        f"/api/projects/{pid}/drives", data={"format": "backseat"}, files=[("file", ("d.zip", zipped))]
    ).json()["id"]
    admin.post(f"/api/drives/{did}/assignments", json={"user_id": ids["ann"]})
    ann_pass = ann.post(f"/api/drives/{did}/passes", json={}).json()["id"]
    ann.post(
        f"/api/passes/{ann_pass}/batches",
        json={"batch_id": "a", "seq": 0, "samples": [{"frame": 1, "c_deg": 3}]},
    )
    ds = admin.post(f"/api/projects/{pid}/datasets", json={"name": "d", "fps": None}).json()["id"]

    cases = drive_cases(pid=pid, did=did, ann_pass=ann_pass, ds=ds, ids=ids, zipped=zipped)
    clients = {"admin": admin, "annotator": ann, "viewer": viewer, "outsider": outsider, "anonymous": anon}
    covered = set()
    failures = []
    seq = 10
    for method, path, kw, expect in cases:
        covered.add((method, path.split("?")[0]))
        for role in ROLES:
            seq += 1
            args = dict(kw or {})
            if "json" in args:
                args["json"] = {
                    k: (int(v.format(seq=seq)) if v == "{seq}" else v.format(role=role))
                    if isinstance(v, str)
                    else v
                    for k, v in args["json"].items()
                }
            r = clients[role].request(method, path, **args)
            want = expect[role]
            ok = 200 <= r.status_code < 300 if want == OK else r.status_code == want
            if not ok:
                failures.append(f"{role:9} {method} {path}: {r.status_code} (want {want}) {r.text[:120]}")
    assert not failures, "\n".join(failures)
    # every route of these modules is in the matrix
    tags = ("drives", "frames", "labels", "feedback", "datasets", "export", "members")
    routes = {(m, path) for m, path, t in api_routes(app) if t and t[0] in tags}
    assert len(routes) > 30
    norm = {(m, _template(p)) for m, p in covered}
    assert routes <= norm, sorted(routes - norm)
    anon.close()


def drive_cases(
    *, pid: int, did: int, ann_pass: int, ds: int, ids: dict[str, int], zipped: bytes
) -> list[tuple[str, str, dict[str, Any] | None, dict[str, Any]]]:
    """(method, path, request keywords, expected status per role) of this matrix."""
    members_read = {"admin": OK, "annotator": OK, "viewer": OK, "outsider": 404, "anonymous": 401}
    admin_only = {"admin": OK, "annotator": 403, "viewer": 403, "outsider": 404, "anonymous": 401}
    labelers = {"admin": OK, "annotator": OK, "viewer": 403, "outsider": 404, "anonymous": 401}
    own_pass = {"admin": 403, "annotator": OK, "viewer": 403, "outsider": 404, "anonymous": 401}
    anyone = {"admin": OK, "annotator": OK, "viewer": OK, "outsider": OK, "anonymous": 401}
    batch = {"batch_id": "m-{role}", "seq": "{seq}", "samples": [{"frame": 2, "c_deg": 1}]}
    upload = {"data": {"format": "backseat"}, "files": [("file", ("d.zip", zipped))]}
    cases = [
        ("GET", "/api/drive-formats", None, anyone),
        ("GET", f"/api/projects/{pid}/drives", None, members_read),
        ("GET", f"/api/projects/{pid}/drives?include_deleted=true", None, admin_only),
        ("POST", f"/api/projects/{pid}/drives", upload, admin_only),
        ("GET", f"/api/drives/{did}", None, members_read),
        ("DELETE", "/api/drives/999999", None, {r: 404 for r in ROLES} | {"anonymous": 401}),
        ("POST", f"/api/drives/{did}/restore", None, admin_only | {"admin": 409}),
        (
            "POST",
            f"/api/drives/{did}/labels/import",
            {"data": {"annotator": "x"}, "files": {"file": ("a.csv", b"1")}},
            admin_only | {"admin": 422},
        ),
        ("GET", f"/api/drives/{did}/assignments", None, members_read),
        ("POST", f"/api/drives/{did}/assignments", {"json": {"user_id": ids["vic"]}}, admin_only),
        ("DELETE", f"/api/drives/{did}/assignments/{ids['vic']}", None, admin_only | {"admin": 204}),
        ("GET", f"/api/drives/{did}/frames", None, members_read),
        ("GET", f"/api/drives/{did}/chunks", None, members_read),
        ("GET", f"/api/drives/{did}/chunks/0", None, members_read),
        ("GET", f"/api/drives/{did}/frames/0/image", None, members_read),
        ("GET", f"/api/drives/{did}/thumbnails", None, members_read),
        ("POST", f"/api/drives/{did}/passes", {"json": {}}, labelers),
        ("GET", f"/api/drives/{did}/passes", None, members_read),
        ("POST", f"/api/passes/{ann_pass}/batches", {"json": batch}, own_pass),
        ("POST", f"/api/passes/{ann_pass}/complete", None, own_pass),
        # review: project admins, of a completed pass (the annotator completed it just above)
        ("POST", f"/api/passes/{ann_pass}/review", {"json": {"status": "approved"}}, admin_only),
        ("GET", f"/api/projects/{pid}/reviews", None, admin_only),
        # reopen an approved pass: its annotator (first: it was approved just above) or an admin
        # (then 409: already reopened); its history: the same people
        (
            "POST",
            f"/api/passes/{ann_pass}/reopen",
            {"json": {}},
            own_pass | {"admin": 409, "viewer": 403},
        ),
        ("GET", f"/api/passes/{ann_pass}/history", None, own_pass | {"admin": OK}),
        # undo and clear of one's own labels: whoever may label the drive
        (
            "POST",
            f"/api/drives/{did}/labels/edits",
            {"json": {"kind": "clear", "start": 0, "end": 1}},
            labelers,
        ),
        ("POST", f"/api/drives/{did}/labels/undo", None, labelers),
        ("GET", f"/api/drives/{did}/labels", None, members_read),
        ("GET", f"/api/drives/{did}/labels/history", None, members_read),
        ("GET", f"/api/drives/{did}/labels/takes", None, members_read),
        ("GET", f"/api/drives/{did}/coverage", None, members_read),
        ("GET", "/api/me/queue", None, anyone),
        ("GET", "/api/me/input-settings", None, anyone),
        ("PUT", "/api/me/input-settings", {"json": {"device": "keyboard"}}, anyone),
        ("GET", f"/api/projects/{pid}/feedback-settings", None, members_read),
        ("POST", f"/api/projects/{pid}/feedback-settings", {"json": {"name": "s", "params": {}}}, admin_only),
        ("GET", f"/api/drives/{did}/feedback", None, members_read),
        ("GET", f"/api/projects/{pid}/datasets", None, members_read),
        ("POST", f"/api/projects/{pid}/datasets", {"json": {"name": "n-{role}"}}, admin_only),
        ("GET", f"/api/datasets/{ds}", None, members_read),
        ("GET", f"/api/projects/{pid}/export", None, members_read),
        ("GET", f"/api/projects/{pid}/export?dataset_id={ds}", None, members_read),
        ("GET", f"/api/projects/{pid}/members", None, members_read),
        (
            "PUT",
            f"/api/projects/{pid}/members",
            {"json": {"user_id": ids["vic"], "role": "viewer"}},
            admin_only,
        ),
        ("DELETE", f"/api/projects/{pid}/members/999999", None, admin_only | {"admin": 404}),
        ("POST", "/api/projects", {"json": {"name": "new-{role}"}}, admin_only | {"outsider": 403}),
        ("DELETE", f"/api/drives/{did}", None, admin_only),  # last: soft-deletes the labeled drive
    ]
    return cases


def api_routes(app: Any) -> set[tuple[str, str, tuple[str, ...]]]:
    """(method, path template, tags) of every route the app serves. FastAPI keeps included
    routers nested (``app.routes`` holds one entry per router), so walk them; checked
    against the OpenAPI paths so the walk cannot silently find nothing."""
    out: set[tuple[str, str, tuple[str, ...]]] = set()

    def walk(routes: Any) -> None:
        for r in routes:
            if hasattr(r, "effective_candidates"):
                walk(r.effective_candidates())
                continue
            path = getattr(r, "path", None)
            for m in getattr(r, "methods", None) or ():
                if path is not None and m != "HEAD":
                    out.add((m, path, tuple(getattr(r, "tags", None) or ())))

    walk(app.routes)
    documented = {(m.upper(), p) for p, ops in app.openapi()["paths"].items() for m in ops}
    assert documented <= {(m, p) for m, p, _ in out}, sorted(documented - {(m, p) for m, p, _ in out})
    return out


def _template(path: str) -> str:
    import re

    parts = path.split("/")
    names = {
        "projects": "{project_id}",
        "drives": "{drive_id}",
        "passes": "{pass_id}",
        "datasets": "{dataset_id}",
        "chunks": "{chunk}",
        "assignments": "{user_id}",
        "members": "{user_id}",
        "frames": "{index}",
        "users": "{user_id}",
        "tokens": "{token_id}",
        "jobs": "{job_id}",
        "grids": "{grid_id}",
        "models": "{model_id}",
        "evaluations": "{evaluation_id}",
        "rounds": "{round_id}",
        "drive-along-tasks": "{task_id}",
        "trials": "{trial}",
    }
    out = []
    for i, p in enumerate(parts):
        out.append(names.get(parts[i - 1], p) if re.fullmatch(r"\d+", p) else p)
    return "/".join(out)
