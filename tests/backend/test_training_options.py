"""One place for each training fact: the losses, their hyperparameters, the networks' default
learning rates and the presets are declared in the core and read by the API, the worker and
the job form. Each test fails when one of them is added in one place only."""

from __future__ import annotations

import dataclasses
import re

import pytest

from backend.models import ProjectMember, Role, User
from backseat import losses, nets, presets
from backseat.train import JOB_FIELDS, TrainConfig
from tests.conftest import ROOT
from tests.worker.conftest import make_snapshot


@pytest.fixture
def client(app, settings, db, login):  # type: ignore[no-untyped-def]
    snapshot_id = make_snapshot(app.state.engine, settings.storage_url, files=False)
    c = login("ann", Role.annotator)
    from backend.models import DatasetSnapshot

    project_id = db.get(DatasetSnapshot, snapshot_id).project_id
    uid = db.query(User).filter_by(username="ann").one().id
    db.add(ProjectMember(project_id=project_id, user_id=uid, role=Role.annotator))
    db.commit()
    c.snapshot_id = snapshot_id
    return c


def test_served_options_are_the_core_registries(client):
    body = client.get("/api/training-options").json()
    assert [p["name"] for p in body["presets"]][0] == presets.DEFAULT_PRESET
    assert {p["name"] for p in body["presets"]} == set(presets.PRESETS)
    assert all(p["note"] and p["duration"] for p in body["presets"])
    assert [loss["name"] for loss in body["losses"]] == [*losses.REGISTRY, "fnet"]
    assert {n["name"]: n["default_lr"] for n in body["nets"]} == {
        k: v.lr for k, v in nets.NET_DEFAULTS.items()
    }
    served = {f["name"]: f for f in body["fields"]}
    assert list(served) == list(JOB_FIELDS)
    for loss in body["losses"]:
        assert set(loss["hyperparams"]) <= set(served), loss  # each one settable from the form


def test_job_config_schema_is_derived_from_trainconfig(app):
    schema = app.openapi()["components"]["schemas"]["TrainJobConfig"]
    props = schema["properties"]
    assert set(props) == {*JOB_FIELDS, "snapshot_id", "max_frames", "processes"}
    assert set(props["loss"]["enum"]) == {*losses.REGISTRY, "fnet"}
    assert set(props["net"]["enum"]) == set(nets.NET_DEFAULTS)
    for f in dataclasses.fields(TrainConfig):
        if f.name in JOB_FIELDS and f.default is not dataclasses.MISSING:
            assert props[f.name].get("default") == f.default, f.name


def test_a_loss_hyperparameter_set_on_the_web_reaches_the_trainer(client):
    """weighted's beta was a TrainConfig field nobody could set from the web."""
    r = client.post(
        "/api/jobs",
        json={"config": {"snapshot_id": client.snapshot_id, "loss": "weighted", "weighted_beta": 2.5}},
    )
    assert r.status_code == 201, r.text
    stored = r.json()["config"]
    assert stored["weighted_beta"] == 2.5 and stored["lr"] == nets.NET_DEFAULTS["pilotnet"].lr
    # the row holds the core's config resolved once; the worker reads it back (worker/training.py)
    cfg = TrainConfig.from_dict({k: stored[k] for k in JOB_FIELDS})
    assert cfg.settings_dict() == {k: stored[k] for k in JOB_FIELDS}
    assert cfg.loss_kwargs()["beta"] == 2.5
    bad = client.post("/api/jobs", json={"config": {"snapshot_id": client.snapshot_id, "weighted_beta": 0}})
    assert (
        bad.status_code == 422 and bad.json()["error"]["details"][0]["field"] == "body.config.weighted_beta"
    )


def test_presets_fill_what_the_request_leaves_out(client):
    r = client.post(
        "/api/jobs",
        json={"preset": "bc", "config": {"snapshot_id": client.snapshot_id, "seed": 3}, "evaluate": [{}]},
    )
    assert r.status_code == 201, r.text
    c = r.json()["config"]
    assert (c["loss"], c["threshold"], c["alpha"], c["seed"]) == ("scalar", True, 0.0, 3)
    assert c["evaluate"][0]["trials"] == presets.PRESETS["bc"].evaluate["trials"]


def test_the_job_form_keeps_no_list_of_its_own():
    jobs = ROOT / "frontend/src/components/Jobs"
    for path in sorted([*jobs.glob("*.ts"), *jobs.glob("*.tsx")]):
        source = path.read_text()
        for name in [*losses.REGISTRY, *(p.title for p in presets.PRESETS.values())]:
            assert not re.search(rf'"{re.escape(name)}"', source), (
                f"{path.name} names {name!r}: read it from the API"
            )
    # the form reads the options from the server, through the jobs client
    assert "jobsApi.trainingOptions" in (jobs / "JobForm.tsx").read_text()
    assert '"/api/training-options"' in (ROOT / "frontend/src/api/jobs.ts").read_text()
