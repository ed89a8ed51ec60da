"""Access matrix over every other endpoint (auth, users, tokens, projects, health, me
settings, jobs, grids, models, evaluations, dashboard) for admin, an annotator and a viewer
of project P, an annotator of another project ("outsider") and anonymous, on P's data and on
the other project's. Jobs, models and evaluations are inserted through the ORM (no worker).
The last test checks, from the app's routes, that every /api endpoint is in a matrix."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient

from backend.models import (
    DatasetSnapshot,
    DriveAlongTask,
    EvalTrial,
    Evaluation,
    Grid,
    Job,
    JobKind,
    JobMetric,
    JobStatus,
    Role,
    Round,
    TrainedModel,
    User,
)
from tests.backend.drive_helpers import core_zip
from tests.backend.test_access import _template, api_routes, drive_cases

OK = "ok"
ROLES = ("annotator", "viewer", "outsider", "anonymous", "admin")  # admin last: it may find 409s
Case = tuple[str, str, dict[str, Any] | None, dict[str, Any]]

# expected status per role
PUBLIC = {r: OK for r in ROLES}
ANYONE = PUBLIC | {"anonymous": 401}
ADMIN = {"admin": OK, "annotator": 403, "viewer": 403, "outsider": 403, "anonymous": 401}
READ_P = {"admin": OK, "annotator": OK, "viewer": OK, "outsider": 404, "anonymous": 401}
WRITE_P = {"admin": OK, "annotator": OK, "viewer": 403, "outsider": 404, "anonymous": 401}
READ_O = {"admin": OK, "annotator": 404, "viewer": 404, "outsider": OK, "anonymous": 401}
PROJECT_ADMIN = {"admin": OK, "annotator": 403, "viewer": 403, "outsider": 404, "anonymous": 401}
# the outsider is an annotator of the other project; a viewer account is refused any write
# before anything is looked up (the same 403 for every id, so nothing leaks)
WRITE_O = READ_O | {"viewer": 403}


def _project_data(db: Any, storage: Path, pid: int, tag: str, user_id: int) -> dict[str, int]:
    """A ready snapshot, a queued job with a metric, a grid with a job, and a model with an
    artifact and a finished evaluation with a trial video, all in project ``pid``."""
    snap = DatasetSnapshot(project_id=pid, name=f"snap-{tag}", status="ready", n_frames=10)
    db.add(snap)
    db.flush()
    job = Job(
        project_id=pid, kind=JobKind.train, name=f"job-{tag}", snapshot_id=snap.id, created_by_id=user_id
    )
    grid = Grid(project_id=pid, name=f"grid-{tag}", spec={"axes": {"seed": [0]}})
    db.add_all([job, grid])
    db.flush()
    db.add(JobMetric(job_id=job.id, kind="epoch", step=1, epoch=1, metrics={"loss": 1.0}))
    grid_job = Job(project_id=pid, kind=JobKind.train, snapshot_id=snap.id, grid_id=grid.id)
    done = Job(project_id=pid, kind=JobKind.train, snapshot_id=snap.id, status=JobStatus.succeeded)
    db.add_all([grid_job, done])
    db.flush()
    model = TrainedModel(
        project_id=pid,
        name=f"model-{tag}",
        job_id=done.id,
        snapshot_id=snap.id,
        config={"loss": "scalar", "seed": 0},
        artifact_key=f"models/{tag}",
    )
    db.add(model)
    db.flush()
    ev = Evaluation(project_id=pid, model_id=model.id, simulator="lanefollow", track="oval", trials=1)
    ev.trial_rows = [
        EvalTrial(
            trial=0,
            seed=1,
            time_lasted_s=10.0,
            distance_m=50.0,
            mean_abs_lateral_m=0.2,
            interventions_per_km=0.0,
            reason="time_limit",
            video_key=f"videos/{tag}/0.webm",
        )
    ]
    # an offline evaluation on recorded drives: its per-drive results and its video
    rec = Evaluation(
        project_id=pid, model_id=model.id, simulator="offline", track=f"snapshot-{snap.id}-all", trials=1
    )
    rec.trial_rows = [
        EvalTrial(
            trial=0,
            seed=0,
            time_lasted_s=0.0,
            distance_m=0.0,
            mean_abs_lateral_m=0.0,
            interventions_per_km=0.0,
            reason="offline",
            result={"drive_id": 1, "mae_deg": 1.0},
            video_key=f"videos/{tag}/0.webm",
        )
    ]
    db.add_all([ev, rec])
    rnd = Round(project_id=pid, number=1, spec={}, train_job_id=done.id)
    db.add(rnd)
    db.flush()
    task = DriveAlongTask(
        round_id=rnd.id,
        project_id=pid,
        position=0,
        user_id=user_id,
        model_id=model.id,
        track="easy",
        seed=1,
        minutes=1,
    )
    db.add(task)
    db.commit()
    (storage / "models" / tag).mkdir(parents=True)
    (storage / "models" / tag / "config.json").write_text("{}")
    (storage / "videos" / tag).mkdir(parents=True)
    (storage / "videos" / tag / "0.webm").write_bytes(b"\x1a\x45\xdf\xa3webm")
    return {
        "snap": snap.id,
        "job": job.id,
        "grid": grid.id,
        "model": model.id,
        "ev": ev.id,
        "rec": rec.id,
        "round": rnd.id,
        "task": task.id,
    }


def all_cases(
    *, pid: int, opid: int, p: dict[str, int], o: dict[str, int], did: int, ds: int, ids: dict[str, int]
) -> list[Case]:
    train = {"json": {"config": {"snapshot_id": p["snap"]}, "preset": "smoke"}}
    train_o = {"json": {"config": {"snapshot_id": o["snap"]}, "preset": "smoke"}}
    grid = {"json": {"base": {"snapshot_id": p["snap"]}, "axes": {"seed": [0]}, "evaluate": [{}]}}
    grid_o = {"json": {"base": {"snapshot_id": o["snap"]}, "axes": {"seed": [0]}, "evaluate": [{}]}}
    evaluate = {"json": {"preset": "smoke"}}
    cases: list[Case] = [
        # public
        ("GET", "/api/health", None, PUBLIC),
        ("GET", "/api/openapi.json", None, PUBLIC),
        ("GET", "/api/docs", None, PUBLIC),
        (
            "POST",
            "/api/auth/login",
            {"json": {"username": "nobody", "password": "wrong"}},
            {r: 401 for r in ROLES},
        ),
        # the caller's own account
        ("GET", "/api/auth/me", None, ANYONE),
        ("GET", "/api/me/settings", None, ANYONE),
        ("PUT", "/api/me/settings", {"json": {"settings": {"theme": "{role}"}}}, ANYONE),
        ("GET", "/api/projects", None, ANYONE),
        ("GET", "/api/tokens", None, ANYONE),
        ("POST", "/api/tokens", {"json": {"name": "t-{role}"}}, ANYONE),
        ("DELETE", f"/api/tokens/{ids['ann_token']}", None, READ_P | {"viewer": 404}),
        # accounts: global admins only
        ("GET", "/api/users", None, ADMIN),
        ("POST", "/api/users", {"json": {"username": "u-{role}", "password": "correct horse"}}, ADMIN),
        ("PATCH", f"/api/users/{ids['spare']}", {"json": {"is_active": True}}, ADMIN),
        # jobs
        ("GET", "/api/jobs", None, ANYONE),
        ("GET", "/api/training-options", None, ANYONE),
        ("GET", f"/api/jobs?project_id={pid}", None, READ_P),
        ("GET", f"/api/jobs?project_id={opid}", None, READ_O),
        ("POST", "/api/jobs", train, WRITE_P),
        ("POST", "/api/jobs", train_o, WRITE_O),
        ("GET", f"/api/jobs/{p['job']}", None, READ_P),
        ("GET", f"/api/jobs/{o['job']}", None, READ_O),
        ("GET", f"/api/jobs/{p['job']}/metrics", None, READ_P),
        ("GET", f"/api/jobs/{o['job']}/metrics", None, READ_O),
        (
            "POST",
            f"/api/jobs/{p['job']}/cancel",
            None,
            WRITE_P | {"admin": 409},
        ),  # the annotator cancelled it
        ("POST", f"/api/jobs/{o['job']}/cancel", None, WRITE_O | {"admin": 409}),  # the outsider did
        # grids
        ("GET", "/api/grids", None, ANYONE),
        ("GET", f"/api/grids?project_id={opid}", None, READ_O),
        ("POST", "/api/grids", grid, WRITE_P),
        ("POST", "/api/grids", grid_o, WRITE_O),
        ("GET", f"/api/grids/{p['grid']}", None, READ_P),
        ("GET", f"/api/grids/{o['grid']}", None, READ_O),
        ("POST", f"/api/grids/{p['grid']}/cancel", None, WRITE_P),  # idempotent
        ("POST", f"/api/grids/{o['grid']}/cancel", None, WRITE_O),
        # models
        ("GET", "/api/models", None, ANYONE),
        ("GET", f"/api/models?project_id={pid}", None, READ_P),
        ("GET", f"/api/models/{p['model']}", None, READ_P),
        ("GET", f"/api/models/{o['model']}", None, READ_O),
        ("GET", f"/api/models/{p['model']}/artifact", None, READ_P),
        ("GET", f"/api/models/{o['model']}/artifact", None, READ_O),
        # the part is the same file for every model, but only for those who may see the model;
        # the placeholder artifact ({} as config.json) is a 409 for whoever may see it
        ("GET", f"/api/models/{p['model']}/export?format=donkeycar-part", None, READ_P),
        ("GET", f"/api/models/{o['model']}/export?format=donkeycar-part", None, READ_O),
        (
            "GET",
            f"/api/models/{p['model']}/export?format=onnx",
            None,
            {**READ_P, "admin": 409, "annotator": 409, "viewer": 409},
        ),
        (
            "GET",
            f"/api/models/{o['model']}/export?format=onnx",
            None,
            {**READ_O, "admin": 409, "outsider": 409},
        ),
        (
            "GET",
            f"/api/models/{p['model']}/export?format=torchscript",
            None,
            {**READ_P, "admin": 409, "annotator": 409, "viewer": 409},
        ),
        ("GET", f"/api/models/{p['model']}/evaluations", None, READ_P),
        ("GET", f"/api/models/{o['model']}/evaluations", None, READ_O),
        ("POST", f"/api/models/{p['model']}/evaluations", evaluate, WRITE_P),
        ("POST", f"/api/models/{o['model']}/evaluations", evaluate, WRITE_O),
        # on the snapshot's recorded drives: the same people
        ("POST", f"/api/models/{p['model']}/evaluations", {"json": {"simulator": "offline"}}, WRITE_P),
        (
            "POST",
            f"/api/models/{o['model']}/evaluations",
            {"json": {"simulator": "replay", "split": "all"}},
            WRITE_O,
        ),
        # evaluations (in the simulator, and offline on recorded drives)
        ("GET", f"/api/evaluations/{p['ev']}", None, READ_P),
        ("GET", f"/api/evaluations/{o['ev']}", None, READ_O),
        ("GET", f"/api/evaluations/{p['ev']}/trials/0/video", None, READ_P),
        ("GET", f"/api/evaluations/{o['ev']}/trials/0/video", None, READ_O),
        ("GET", f"/api/evaluations/{p['rec']}", None, READ_P),
        ("GET", f"/api/evaluations/{o['rec']}", None, READ_O),
        ("GET", f"/api/evaluations/{p['rec']}/trials/0/video", None, READ_P),
        ("GET", f"/api/evaluations/{o['rec']}/trials/0/video", None, READ_O),
        # rollouts sent to labeling: project admins (they add drives)
        (
            "POST",
            f"/api/evaluations/{p['ev']}/rollouts",
            {"json": {"trials": 1, "max_minutes": 1}},
            PROJECT_ADMIN,
        ),
        # rounds: anyone in the project follows them; project admins start and cancel them
        # (cancel first: one round runs at a time)
        ("GET", f"/api/projects/{pid}/rounds", None, READ_P),
        ("GET", f"/api/projects/{opid}/rounds", None, READ_O),
        ("GET", f"/api/rounds/{p['round']}", None, READ_P),
        ("GET", f"/api/rounds/{o['round']}", None, READ_O),
        ("POST", f"/api/rounds/{p['round']}/cancel", None, PROJECT_ADMIN),
        ("POST", f"/api/projects/{pid}/rounds", {"json": {"preset": "smoke"}}, PROJECT_ADMIN),
        # a live round's drive-along tasks: the caller's own queue; a task, to its project's members
        ("GET", "/api/me/drive-along-tasks", None, ANYONE),
        ("GET", f"/api/drive-along-tasks/{p['task']}", None, READ_P),
        ("GET", f"/api/drive-along-tasks/{o['task']}", None, READ_O),
        # project settings (the camera)
        ("GET", f"/api/projects/{pid}/settings", None, PROJECT_ADMIN),
        ("GET", f"/api/projects/{opid}/settings", None, READ_O | {"outsider": 403}),
        ("PATCH", f"/api/projects/{pid}/settings", {"json": {"camera": {"hfov_deg": 90}}}, PROJECT_ADMIN),
        ("PATCH", f"/api/projects/{opid}/settings", {"json": {"camera": None}}, READ_O | {"outsider": 403}),
        # dashboard
        ("GET", "/api/leaderboard", None, ANYONE),
        ("GET", f"/api/leaderboard?project_id={pid}", None, READ_P),
        ("GET", f"/api/leaderboard?project_id={opid}", None, READ_O),
        ("GET", f"/api/projects/{pid}/team", None, READ_P),
        ("GET", f"/api/projects/{opid}/team", None, READ_O),
        ("GET", f"/api/projects/{pid}/feedback-histogram", None, READ_P),
        ("GET", f"/api/projects/{opid}/feedback-histogram", None, READ_O),
        ("GET", f"/api/drives/{did}/agreement", None, READ_P),
        ("GET", f"/api/datasets/{ds}/histogram", None, READ_P),
        # bulk assignment: project admins (the outsider is no member of P: 404)
        (
            "POST",
            f"/api/projects/{pid}/assignments",
            {"json": {"drive_ids": [did], "user_ids": [ids["ann"]], "k": 1}},
            ADMIN | {"outsider": 404},
        ),
        # the Drive page's choices (driving itself is a WebSocket: tests/backend/test_drive_sim.py)
        ("GET", "/api/sim-drive/options", None, ANYONE),
        # the synthetic backseat driver: project admins; this drive has no track (422)
        (
            "POST",
            f"/api/drives/{did}/synthetic-labels",
            None,
            {"admin": 422, "annotator": 403, "viewer": 403, "outsider": 404, "anonymous": 401},
        ),
        # last: it ends every session
        ("POST", "/api/auth/logout", None, ANYONE),
    ]
    return cases


def _run(clients: dict[str, TestClient], cases: list[Case]) -> list[str]:
    failures = []
    for method, path, kw, expect in cases:
        for role in ROLES:
            args = dict(kw or {})
            if "json" in args:
                args["json"] = _fill(args["json"], role)
            r = clients[role].request(method, path, **args)
            want = expect[role]
            ok = 200 <= r.status_code < 300 if want == OK else r.status_code == want
            if not ok:
                failures.append(f"{role:9} {method} {path}: {r.status_code} (want {want}) {r.text[:160]}")
    return failures


def _fill(v: Any, role: str) -> Any:
    if isinstance(v, str):
        return v.format(role=role)
    if isinstance(v, dict):
        return {k: _fill(x, role) for k, x in v.items()}
    return v


def test_access_matrix_of_every_other_endpoint(app, login, db, settings, tmp_path):
    admin = login("root", Role.admin)
    ann = login("ann", Role.annotator)
    viewer = login("vic", Role.viewer)
    outsider = login("out", Role.annotator)
    anon = TestClient(app, base_url="https://testserver")
    clients = {"admin": admin, "annotator": ann, "viewer": viewer, "outsider": outsider, "anonymous": anon}
    pid = admin.post("/api/projects", json={"name": "P"}).json()["id"]
    opid = admin.post("/api/projects", json={"name": "Other"}).json()["id"]
    ids = {
        n: c.get("/api/auth/me").json()["id"] for n, c in (("ann", ann), ("vic", viewer), ("out", outsider))
    }
    admin.put(f"/api/projects/{pid}/members", json={"user_id": ids["ann"], "role": "annotator"})
    admin.put(f"/api/projects/{pid}/members", json={"user_id": ids["vic"], "role": "viewer"})
    admin.put(f"/api/projects/{opid}/members", json={"user_id": ids["out"], "role": "annotator"})
    ids["ann_token"] = ann.post("/api/tokens", json={"name": "mine"}).json()["id"]
    ids["spare"] = admin.post("/api/users", json={"username": "spare", "password": "correct horse"}).json()[
        "id"
    ]
    did = admin.post(
        f"/api/projects/{pid}/drives",
        data={"format": "backseat"},
        files=[("file", ("d.zip", core_zip(tmp_path, n=6)))],
    ).json()["id"]
    admin.post(f"/api/drives/{did}/assignments", json={"user_id": ids["ann"]})
    lp = ann.post(f"/api/drives/{did}/passes", json={}).json()["id"]
    batch = {"batch_id": "a", "seq": 0, "samples": [{"frame": 1, "c_deg": 3}]}
    assert ann.post(f"/api/passes/{lp}/batches", json=batch).status_code == 200
    r = admin.post(f"/api/projects/{pid}/datasets", json={"name": "d", "fps": None})
    assert r.status_code == 201, r.text
    ds = r.json()["id"]
    storage = Path(settings.storage_url)
    p = _project_data(db, storage, pid, "p", ids["ann"])
    o = _project_data(db, storage, opid, "o", ids["out"])

    # what each list shows: only the caller's projects (admins: all)
    sees = {"admin": {pid, opid}, "annotator": {pid}, "viewer": {pid}, "outsider": {opid}}
    failures = []
    for role, projects in sees.items():
        c = clients[role]
        lists = {
            "jobs": {j["project_id"] for j in c.get("/api/jobs").json()["items"]},
            "grids": {g["project_id"] for g in c.get("/api/grids").json()["items"]},
            "models": {m["project_id"] for m in c.get("/api/models").json()["items"]},
            "projects": {x["id"] for x in c.get("/api/projects").json()["items"]},
            "leaderboard": {
                {p["model"]: pid, o["model"]: opid}[row["model_id"]]
                for row in c.get("/api/leaderboard").json()["rows"]
            },
        }
        failures += [
            f"{role}: /api/{k} shows projects {v}, want {projects}" for k, v in lists.items() if v != projects
        ]
    assert not failures, "\n".join(failures)

    failures = _run(clients, all_cases(pid=pid, opid=opid, p=p, o=o, did=did, ds=ds, ids=ids))
    assert not failures, "\n".join(failures)

    # what the writes did: each job/grid/evaluation belongs to its snapshot's/model's project
    db.expire_all()
    for job in db.query(Job).filter(Job.snapshot_id.is_not(None)).all():
        assert job.project_id == db.get(DatasetSnapshot, job.snapshot_id).project_id
    for ev in db.query(Evaluation).all():
        assert ev.project_id == db.get(TrainedModel, ev.model_id).project_id
    for grid in db.query(Grid).all():
        assert {j.project_id for j in db.query(Job).filter_by(grid_id=grid.id)} == {grid.project_id}
    for job in db.query(Job).filter_by(kind=JobKind.evaluate).all():
        assert job.project_id == db.get(TrainedModel, job.config["model_id"]).project_id
    assert db.query(User).filter_by(username="u-admin").count() == 1
    assert db.query(User).filter(User.username.in_(["u-annotator", "u-viewer", "u-outsider"])).count() == 0
    anon.close()


def test_every_api_route_is_in_an_access_matrix(app):
    """Generated from the app's routes: a new endpoint fails here until it is in a matrix."""
    ids = {"ann": 1, "vic": 2, "out": 3, "ann_token": 4, "spare": 5}
    data = {"snap": 6, "job": 7, "grid": 8, "model": 9, "ev": 10, "rec": 18, "round": 16, "task": 17}
    cases = all_cases(pid=11, opid=12, p=data, o=data, did=13, ds=14, ids=ids)
    cases += drive_cases(pid=11, did=13, ann_pass=15, ds=14, ids=ids, zipped=b"")
    covered = {(m, _template(path.split("?")[0])) for m, path, _, _ in cases}
    routes = {(m, path) for m, path, _ in api_routes(app) if path.startswith("/api/")}
    assert len(routes) > 60
    missing = sorted(routes - covered)
    assert not missing, f"endpoints in no access matrix (tests/backend/test_access*.py): {missing}"
    assert not covered - routes, sorted(covered - routes)  # the matrices name real routes


def test_the_uis_role_table_agrees_with_the_server(login, db):
    """frontend/src/lib/roles.ts disables controls by the least role each action needs; the
    server decides the same for each role: annotators queue training on the project's
    snapshots, only project admins make snapshots (and drive: tests/backend/test_drive_sim.py
    test_who_may_drive), viewers read."""
    import re

    from tests.conftest import ROOT

    text = (ROOT / "frontend/src/lib/roles.ts").read_text()
    table = dict(re.findall(r'^\s+(\w+): "(admin|annotator|viewer)",$', text, re.M))
    assert table == {"snapshot": "admin", "drive": "admin", "queueJob": "annotator"}
    rank = {"viewer": 0, "annotator": 1, "admin": 2}
    admin = login("root", Role.admin)
    pid = admin.post("/api/projects", json={"name": "P"}).json()["id"]
    snap = DatasetSnapshot(project_id=pid, name="s", status="ready", n_frames=10)
    db.add(snap)
    db.commit()
    clients = {"admin": admin}
    for role in ("annotator", "viewer"):
        c = login(f"u-{role}", Role.annotator)
        uid = c.get("/api/auth/me").json()["id"]
        admin.put(f"/api/projects/{pid}/members", json={"user_id": uid, "role": role})
        clients[role] = c
    for role, c in clients.items():
        job = c.post("/api/jobs", json={"config": {"snapshot_id": snap.id}, "preset": "smoke"})
        made = c.post(f"/api/projects/{pid}/datasets", json={"name": f"by-{role}"})
        allowed = {"queueJob": job.status_code != 403, "snapshot": made.status_code != 403}
        assert allowed == {a: rank[role] >= rank[table[a]] for a in allowed}, (role, job.text, made.text)
