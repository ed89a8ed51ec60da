"""A camera for each project (issue #24 item 3): the frame size, geometry and crop set once
per project (GET/PATCH /api/projects/{id}/settings, admins), checked at import (a frame of
another size is a 422 naming the upload and both sizes, unless ``resize_frames``), and
recorded in each imported drive's metadata as ``meta["camera"]``, which the replay
evaluation reads (:func:`backseat.recorded_eval.camera_of`)."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import cv2
import numpy as np
import pytest
from sqlalchemy import func, select

from backend.models import Drive, Project
from backseat.cameras import FORMAT_DEFAULTS, CameraError, ProjectCamera
from backseat.datasets import preprocess_for
from backseat.recorded_eval import camera_of
from backseat.sim.camera import CameraParams
from tests.backend.drive_helpers import authors_csv, core_drive, donkey_zip, udacity_zip, zip_dir

DONKEY_LIKE = {"width": 160, "height": 120, "hfov_deg": 110.0, "height_m": 0.18, "pitch_deg": 18.0}


def upload(c, data: bytes, fmt: str, filename: str = "drive.zip", **form):
    return c.post(
        f"/api/projects/{c.project_id}/drives",
        files=[("file", (filename, data))],
        data={"format": fmt, **{k: str(v) for k, v in form.items()}},
    )


def set_camera(c, camera):
    return c.patch(f"/api/projects/{c.project_id}/settings", json={"camera": camera})


def stored_meta(settings, drive_id: int) -> dict:
    """The metadata the stored drive folder carries (what a snapshot's replay reads)."""
    doc = json.loads((Path(settings.storage_url) / f"drives/{drive_id}/drive.json").read_text())
    return doc["meta"]


def frame_size(settings, drive_id: int) -> tuple[int, int]:
    img = cv2.imread(str(Path(settings.storage_url) / f"drives/{drive_id}/frames/000000.jpg"))
    return img.shape[1], img.shape[0]


def test_settings_default_to_each_formats_camera(admin):
    r = admin.get(f"/api/projects/{admin.project_id}/settings")
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["camera"] is None and body["drives"] == 0
    d = body["camera_defaults"]
    assert (d["donkey"]["width"], d["donkey"]["height"]) == (160, 120)
    assert (d["udacity"]["width"], d["udacity"]["height"]) == (320, 160)
    sim = CameraParams()
    assert d["backseat"] == {
        "width": sim.width,
        "height": sim.height,
        "hfov_deg": sim.hfov_deg,
        "height_m": sim.height_m,
        "pitch_deg": sim.pitch_deg,
        "forward_m": sim.forward_m,
        "crop_top": None,
        "crop_bottom": None,
    }


def test_patch_sets_merges_and_clears_the_camera(admin, db):
    r = set_camera(admin, DONKEY_LIKE | {"crop_top": 0.3})
    assert r.status_code == 200, r.text
    cam = r.json()["camera"]
    assert cam["hfov_deg"] == 110.0 and cam["crop_top"] == 0.3
    assert cam["forward_m"] == CameraParams().forward_m  # not given: the simulator's
    # a later PATCH changes only what it names
    r = set_camera(admin, {"pitch_deg": 25})
    assert r.json()["camera"]["pitch_deg"] == 25.0 and r.json()["camera"]["hfov_deg"] == 110.0
    assert admin.get(f"/api/projects/{admin.project_id}/settings").json()["camera"]["pitch_deg"] == 25.0
    r = set_camera(admin, None)
    assert r.status_code == 200 and r.json()["camera"] is None
    db.expire_all()
    assert db.get(Project, admin.project_id).camera is None


@pytest.mark.parametrize(
    ("camera", "field"),
    [
        ({"focal_px": 100}, "body.camera.focal_px"),
        ({"hfov_deg": 200}, "body.camera.hfov_deg"),
        ({"width": 0}, "body.camera.width"),
        ({"height_m": -1}, "body.camera.height_m"),
        ({"width": "wide"}, "body.camera.width"),
        ({"crop_top": 0.6, "crop_bottom": 0.6}, "body.camera.crop_bottom"),
        ("donkeycar", "body.camera"),  # a camera by a name: there are no named cameras
    ],
)
def test_bad_camera_is_a_422_naming_the_field_and_changes_nothing(admin, db, camera, field):
    assert set_camera(admin, DONKEY_LIKE).status_code == 200
    r = set_camera(admin, camera)
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert err["code"] == "validation_error"
    assert field in err["message"] and any(d["field"] == field for d in err["details"]), err
    assert admin.get(f"/api/projects/{admin.project_id}/settings").json()["camera"]["width"] == 160


def test_an_unknown_settings_key_is_a_422(admin):
    r = admin.patch(f"/api/projects/{admin.project_id}/settings", json={"lens": "fisheye"})
    assert r.status_code == 422 and "lens" in r.text


def test_a_frame_of_another_size_is_a_422_naming_the_file_and_sizes(admin, db, settings):
    assert set_camera(admin, DONKEY_LIKE).status_code == 200
    r = upload(admin, donkey_zip(), "donkey", filename="garage-tub.zip")
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert "garage-tub.zip" in err["message"], err
    assert "32x24" in err["message"] and "160x120" in err["message"], err
    assert "resize_frames" in err["message"]
    assert db.scalar(select(func.count()).select_from(Drive)) == 0
    store = Path(settings.storage_url) / "drives"
    assert not store.exists() or not any(p.is_file() for p in store.rglob("*"))


def test_resize_frames_fits_every_frame_to_the_project_camera(admin, settings):
    assert set_camera(admin, DONKEY_LIKE).status_code == 200
    r = upload(admin, donkey_zip(), "donkey", resize_frames="true")
    assert r.status_code == 201, r.text
    d = r.json()
    assert frame_size(settings, d["id"]) == (160, 120)
    meta = stored_meta(settings, d["id"])
    assert meta["resized_from"] == [32, 24]
    assert meta["camera"]["width"] == 160 and meta["camera"]["hfov_deg"] == 110.0


def test_the_project_camera_goes_into_the_drive_metadata(admin, settings, db):
    cam = DONKEY_LIKE | {"width": 32, "height": 24, "forward_m": 0.25}
    assert set_camera(admin, cam).status_code == 200
    r = upload(admin, donkey_zip(), "donkey")
    assert r.status_code == 201, r.text
    want = CameraParams(width=32, height=24, hfov_deg=110.0, height_m=0.18, pitch_deg=18.0, forward_m=0.25)
    row = db.get(Drive, r.json()["id"])
    assert row.meta["camera"] == asdict(want) and row.meta["camera_from"] == "project"
    # the stored folder carries it too, and the replay evaluation reads exactly that
    assert camera_of(stored_meta(settings, row.id)) == want


def test_changing_the_camera_keeps_the_camera_of_drives_already_imported(admin, db):
    assert set_camera(admin, DONKEY_LIKE | {"width": 32, "height": 24}).status_code == 200
    first = upload(admin, donkey_zip(), "donkey").json()["id"]
    r = set_camera(admin, {"hfov_deg": 90})
    assert r.status_code == 200 and r.json()["drives"] == 1
    second = upload(admin, donkey_zip(), "donkey").json()["id"]
    db.expire_all()
    assert db.get(Drive, first).meta["camera"]["hfov_deg"] == 110.0
    assert db.get(Drive, second).meta["camera"]["hfov_deg"] == 90.0


def test_defaults_per_format_without_a_project_camera(admin, db, tmp_path):
    donkey = upload(admin, donkey_zip(), "donkey")
    udacity = upload(admin, udacity_zip(), "udacity")
    core = core_drive(6)
    core.save(tmp_path / "core")
    sim = upload(admin, zip_dir(tmp_path / "core"), "backseat")
    for r in (donkey, udacity, sim):
        assert r.status_code == 201, r.text
    db.expire_all()
    cams = {r.json()["id"]: db.get(Drive, r.json()["id"]).meta for r in (donkey, udacity, sim)}
    dk, ud, bs = (cams[r.json()["id"]] for r in (donkey, udacity, sim))
    # nothing refused (the project never said what its camera is): the format's lens at the
    # frames' own size (the test frames are 32x24)
    assert dk["camera_from"] == "default:donkey"
    assert dk["camera"] == asdict(
        CameraParams(**{**asdict(FORMAT_DEFAULTS["donkey"]), "width": 32, "height": 24})
    )
    assert (
        ud["camera_from"] == "default:udacity"
        and ud["camera"]["hfov_deg"] == FORMAT_DEFAULTS["udacity"].hfov_deg
    )
    assert bs["camera"]["hfov_deg"] == CameraParams().hfov_deg and bs["camera_from"] == "default:backseat"


def test_a_drive_rendered_by_the_simulator_keeps_its_own_camera(admin, db, tmp_path):
    """A drive that records the camera its frames were rendered with keeps it (the truth),
    even in a project whose camera is another; the project's is noted beside it."""
    assert set_camera(admin, DONKEY_LIKE).status_code == 200
    own = CameraParams(width=32, height=24, hfov_deg=80.0, height_m=0.9, pitch_deg=9.0)
    d = core_drive(6)
    d.meta["camera"] = asdict(own)
    d.save(tmp_path / "sim")
    r = upload(admin, zip_dir(tmp_path / "sim"), "backseat")
    assert r.status_code == 201, r.text
    meta = db.get(Drive, r.json()["id"]).meta
    assert camera_of(meta) == own and meta["camera_from"] == "source"
    assert meta["project_camera"]["hfov_deg"] == 110.0


def test_training_crops_by_the_project_camera():
    """The crop is read from the project's camera when it sets one, else the network's own."""
    net = preprocess_for("pilotnet")
    cam = ProjectCamera.from_dict({"crop_top": 0.4, "crop_bottom": 0.1})
    pre = preprocess_for("pilotnet", camera=cam)
    assert (pre.crop_top, pre.crop_bottom) == (0.4, 0.1)
    assert (pre.height, pre.width) == (net.height, net.width)
    assert preprocess_for("pilotnet", camera=ProjectCamera.from_dict({"width": 64})) == net
    frames = np.zeros((1, 100, 200, 3), np.uint8)
    frames[:, :40] = 255  # the rows the crop drops
    assert pre(frames).max() == 0


def test_core_validation_names_the_field():
    with pytest.raises(CameraError) as e:
        ProjectCamera.from_dict({"pitch_deg": 95})
    assert e.value.field == "pitch_deg"


def test_resize_frames_on_a_format_without_images_is_refused(admin):
    r = admin.post(
        f"/api/projects/{admin.project_id}/drives",
        files=[("file", ("log.csv", authors_csv()))],
        data={"format": "authors", "resize_frames": "true"},
    )
    assert r.status_code == 422, r.text
    assert "body.resize_frames" in r.json()["error"]["message"]


def test_the_training_job_crops_by_the_project_camera(app, settings, db, tmp_path, monkeypatch):
    """The worker's dataset (what the trained model's preprocessing records, and so its
    export) takes the crop of the snapshot's project camera; without one, the network's."""
    from backend.models import DatasetSnapshot
    from backend.services.project_camera import project_camera
    from backend.storage import Storage
    from tests.worker.conftest import make_snapshot
    from worker import training

    sid = make_snapshot(app.state.engine, settings.storage_url, n_frames=40)
    snap = db.get(DatasetSnapshot, sid)
    project = db.get(Project, snap.project_id)
    project.camera = ProjectCamera.from_dict({"crop_top": 0.4, "crop_bottom": 0.05}).to_dict()
    db.commit()
    monkeypatch.setattr(training, "cache_dir", lambda: tmp_path / "cache")
    storage = Storage.from_settings(settings)
    cfg = {"net": "pilotnet"}
    cropped, _, _, _ = training.load_dataset(
        storage, snap.storage_prefix, cfg, camera=project_camera(project)
    )
    assert (cropped.meta["preprocess"]["crop_top"], cropped.meta["preprocess"]["crop_bottom"]) == (0.4, 0.05)
    plain, _, _, _ = training.load_dataset(storage, snap.storage_prefix, cfg)
    assert plain.meta["preprocess"]["crop_top"] == preprocess_for("pilotnet").crop_top
