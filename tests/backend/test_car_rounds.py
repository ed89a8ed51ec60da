"""Rounds from the car (issue #24 item 5): a Donkeycar tub recorded while a model drove
(``user/mode`` local_angle / local, ``pilot/angle``) imports with the frames where the person
took over marked as interventions; an import tagged with the model and round joins that round
like its simulator rollouts (its drives, its annotators' queue, a later round's snapshot); bad
tags and a tub with pilot fields but no user fields are 422s that leave nothing behind."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from sqlalchemy import select

from backend.models import Frame, Job, JobStatus, Role, Round, TrainedModel
from backend.services.round_chain import finish
from backseat.sim.demonstrators import make_driver
from backseat.sim.record import record
from tests.backend.drive_helpers import zip_dir

# who drove each record: 4 by the person (driving off), 6 by the pilot, 3 taken over, 7 pilot
MODES = ["user"] * 4 + ["local_angle"] * 6 + ["user"] * 3 + ["local"] * 7


def write_tub(folder: Path, modes: list[str], *, user_fields: bool = True) -> Path:
    """A Donkeycar tub v2 as ``donkeycar.parts.tub_v2.Tub`` writes it (manifest.json: the
    inputs, types, metadata, session and catalog lines; one catalog of JSON records; images/).
    The person's joystick (``user/angle``) and the pilot's output (``pilot/angle``) differ."""
    (folder / "images").mkdir(parents=True)
    inputs = ["cam/image_array", "user/angle", "user/throttle", "user/mode", "pilot/angle", "pilot/throttle"]
    types = ["image_array", "float", "float", "str", "float", "float"]
    lines = []
    for i, mode in enumerate(modes):
        img = f"{i}_cam_image_array_.jpg"
        frame = np.full((120, 160, 3), 40 + 5 * i, np.uint8)
        cv2.imwrite(str(folder / "images" / img), frame)
        rec = {"_index": i, "_session_id": "26-12-22_0", "_timestamp_ms": 1797924389000 + 50 * i}
        rec["cam/image_array"] = img
        if user_fields:
            rec.update({"user/angle": 0.1, "user/throttle": 0.3, "user/mode": mode})
        rec.update({"pilot/angle": -0.4, "pilot/throttle": 0.25})
        lines.append(json.dumps(rec))
    (folder / "catalog_0.catalog").write_text("\n".join(lines) + "\n")
    (folder / "catalog_0.catalog_manifest").write_text(
        json.dumps({"path": "catalog_0.catalog", "created_at": 1797924389.0, "line_lengths": []}) + "\n"
    )
    manifest = [
        inputs,
        types,
        {},
        {"created_at": 1797924389.0, "sessions": {"all_full_ids": ["26-12-22_0"], "last_id": 0}},
        {"paths": ["catalog_0.catalog"], "current_index": len(modes), "max_len": 1000, "deleted_indexes": []},
    ]
    (folder / "manifest.json").write_text("\n".join(json.dumps(m) for m in manifest) + "\n")
    return folder


def _upload(client, tmp_path: Path, name: str, modes=MODES, **form):
    user_fields = form.pop("user_fields", True)
    data = {"format": "donkey", "name": name, **{k: str(v) for k, v in form.items()}}
    body = zip_dir(write_tub(tmp_path / name, modes, user_fields=user_fields))
    return client.post(
        f"/api/projects/{client.project_id}/drives", data=data, files=[("file", (f"{name}.zip", body))]
    )


def test_a_pilot_tub_imports_with_its_interventions_marked_and_counted(admin, tmp_path, db):
    r = _upload(admin, tmp_path, "pilot")
    assert r.status_code == 201, r.text
    drive = r.json()
    took = drive["meta"]["interventions"]
    assert took["spans"] == [[0, 4], [10, 13]]  # the frames the person drove, end exclusive
    assert (took["count"], took["frames"], took["engaged_share"]) == (2, 7, 0.65)
    assert drive["round"] == 0  # not tagged with a model: not a round's drive
    # θ is what the car steered: the pilot's where it drove, the person's where they did
    theta = dict(db.execute(select(Frame.index, Frame.theta).where(Frame.drive_id == drive["id"])).all())
    assert theta[0] == pytest.approx(0.1) and theta[4] == pytest.approx(-0.4)
    assert theta[11] == pytest.approx(0.1) and theta[19] == pytest.approx(-0.4)
    db.rollback()  # the fixture's session holds SQLite's write lock while it reads
    # a person's tub (every record "user") has no interventions
    plain = _upload(admin, tmp_path, "person", modes=["user"] * 5)
    assert plain.status_code == 201, plain.text
    assert "interventions" not in plain.json()["meta"]


def _sim_drive(admin, tmp_path, name: str, seed: int) -> int:
    d = record(make_driver("swerve", "left"), seconds=4, seed=seed)
    d.meta["name"] = name
    r = admin.post(
        f"/api/projects/{admin.project_id}/drives",
        data={"format": "backseat"},
        files=[("file", ("d.zip", zip_dir(d.save(tmp_path / name))))],
    )
    assert r.status_code == 201, r.text
    assert admin.post(f"/api/drives/{r.json()['id']}/synthetic-labels").status_code == 201
    return r.json()["id"]


def _round_with_a_model(admin, db, body: dict) -> tuple[dict, int]:
    """Round 1 started, its training job succeeded with a model (what the worker would do)."""
    rd = admin.post(f"/api/projects/{admin.project_id}/rounds", json={"preset": "smoke", **body})
    assert rd.status_code == 201, rd.text
    job = db.get(Job, rd.json()["model"]["job_id"])
    job.status = JobStatus.succeeded
    model = TrainedModel(name=job.name, job_id=job.id, project_id=job.project_id, artifact_key="none")
    db.add(model)
    db.commit()
    return rd.json(), model.id


def test_a_tagged_car_drive_joins_its_round_and_a_later_snapshot(admin, login, tmp_path, db):
    pid = admin.project_id
    _sim_drive(admin, tmp_path, "demo", 1)
    ann = login("ann", Role.annotator)
    uid = next(u["id"] for u in admin.get("/api/users").json()["items"] if u["username"] == "ann")
    admin.put(f"/api/projects/{pid}/members", json={"user_id": uid, "role": "annotator"})
    body = {"labeler": "annotators", "annotator_ids": [uid], "labels": {"include_synthetic": True}}
    rd, model_id = _round_with_a_model(admin, db, body)
    db.rollback()

    # tagged with the model only: its round is the round that trained it
    r = _upload(admin, tmp_path, "car", model_id=model_id)
    assert r.status_code == 201, r.text
    car = r.json()
    assert car["round"] == 1 and car["meta"]["driven_by"] == {"model_id": model_id, "round": 1}
    got = admin.get(f"/api/rounds/{rd['id']}").json()
    assert car["id"] in got["drive_ids"]
    assert (got["interventions"], got["engaged_share"]) == (2, 0.65)
    # in the round's labeling queue: its annotators'
    queue = [q["drive"]["id"] for q in ann.get("/api/me/queue").json()["items"]]
    assert car["id"] in queue
    # tagged with the round only: the round's model is filled in
    r2 = _upload(admin, tmp_path, "car2", round=1)
    assert r2.status_code == 201, r2.text
    assert r2.json()["meta"]["driven_by"] == {"model_id": model_id, "round": 1}

    # the round ends; the car drive is labeled; the next round's snapshot takes it
    row = db.get(Round, rd["id"])
    finish(row, JobStatus.succeeded, "done")
    db.commit()
    db.rollback()
    lp = admin.post(f"/api/drives/{car['id']}/passes", json={}).json()["id"]
    samples = [{"frame": i, "c_deg": 2.0} for i in range(len(MODES))]
    ok = admin.post(f"/api/passes/{lp}/batches", json={"batch_id": "a", "seq": 0, "samples": samples})
    assert ok.status_code == 200, ok.text
    nxt = admin.post(f"/api/projects/{pid}/rounds", json={"preset": "smoke"})
    assert nxt.status_code == 201, nxt.text
    assert nxt.json()["spec"]["rounds"] == [0, 1]
    snap = admin.get(f"/api/datasets/{nxt.json()['snapshot_id']}").json()
    assert car["id"] in snap["params"]["drive_ids"]
    assert r2.json()["id"] not in snap["params"]["drive_ids"]  # unlabeled: left out, as rollouts are
    listed = admin.get(f"/api/projects/{pid}/rounds").json()["items"]
    assert [x["interventions"] for x in listed] == [4, 0]  # both car drives counted in round 1


def test_bad_tags_and_pilot_fields_without_user_fields_are_422s(admin, tmp_path, db, settings):
    pid = admin.project_id
    _sim_drive(admin, tmp_path, "demo", 1)
    before = len(admin.get(f"/api/projects/{pid}/drives").json()["items"])

    def refused(name: str, field: str, **form) -> dict:
        r = _upload(admin, tmp_path, name, **form)
        assert r.status_code == 422, r.text
        err = r.json()["error"]
        assert field in err["message"], err
        return err

    refused("unknown-model", "body.model_id", model_id=99999)
    refused("no-round", "body.round", round=3)  # the project has no rounds yet
    refused("zero", "round", round=0)  # round 0 is the demonstrations: no model drove them
    refused("negative", "model_id", model_id=-1)
    rd, model_id = _round_with_a_model(admin, db, {})
    db.rollback()
    other = TrainedModel(name="outside a round", project_id=pid, artifact_key="none")
    db.add(other)
    db.commit()
    refused("untied", "body.round", model_id=other.id)  # not a round's model, and no round named
    refused("mismatch", "body.round", model_id=model_id, round=2)
    stored = sorted(p for p in Path(settings.storage_url).rglob("*") if p.is_file())
    refused("bad-mode", "user/mode", modes=["user", "autopilot"])
    err = refused("pilot-only", "user/angle", user_fields=False)
    assert "catalog_0.catalog" in err["message"] and "pilot/angle" in err["message"]
    assert len(admin.get(f"/api/projects/{pid}/drives").json()["items"]) == before  # nothing half-made
    assert sorted(p for p in Path(settings.storage_url).rglob("*") if p.is_file()) == stored  # no frames kept
    assert admin.get(f"/api/rounds/{rd['id']}").json()["drive_ids"] == []


def test_the_cli_names_its_option_for_a_bad_tag(settings, monkeypatch, tmp_path):
    """``backseat drives import --model-id``: the same check, naming the CLI's option."""
    from typer.testing import CliRunner

    from backend.cli.drives import app
    from backend.core.config import get_settings
    from backend.db import get_engine

    for k, v in (("DATABASE_URL", settings.database_url), ("STORAGE_URL", settings.storage_url)):
        monkeypatch.setenv(f"BACKSEAT_{k}", v)
    monkeypatch.setenv("BACKSEAT_DATA_DIR", str(settings.data_dir))
    get_settings.cache_clear()
    get_engine.cache_clear()
    try:
        tub = write_tub(tmp_path / "tub", MODES)
        r = CliRunner().invoke(app, ["import", str(tub), "--format", "donkey", "--model-id", "4242"])
        assert r.exit_code == 1 and "--model-id" in r.output and "model 4242" in r.output, r.output
        r = CliRunner().invoke(app, ["import", str(tub), "--format", "donkey"])
        assert r.exit_code == 0 and "20 frames" in r.output, r.output
    finally:
        get_engine().dispose()
        get_settings.cache_clear()
        get_engine.cache_clear()
