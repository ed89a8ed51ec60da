"""Drive ingest over REST in every format: validation names file/row/field, failures leave
nothing behind, progress streams, labels of the authors' format import as an annotator."""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest

from backseat.drive import Drive
from tests.backend.drive_helpers import authors_csv, core_zip, donkey_zip, udacity_zip, video_files


def upload(c, data: bytes, fmt: str, name: str = "drive.zip", **form):
    return c.post(
        f"/api/projects/{c.project_id}/drives",
        files=[("file", (name, data))],
        data={"format": fmt, **{k: str(v) for k, v in form.items()}},
    )


def test_core_format_round_trips_into_storage(admin, tmp_path, settings):
    r = upload(admin, core_zip(tmp_path, n=10), "backseat")
    assert r.status_code == 201, r.text
    d = r.json()
    assert d["n_frames"] == 10 and d["has_images"] and d["fps"] == pytest.approx(20.0)
    # stored in the core format under drives/<id>/, loadable by workers
    stored = Drive.load(settings.storage_url + f"/drives/{d['id']}")
    assert len(stored) == 10 and stored.frames is not None
    frames = admin.get(f"/api/drives/{d['id']}/frames").json()["items"]
    assert [f["index"] for f in frames] == list(range(10))


def test_udacity_with_images(admin):
    r = upload(admin, udacity_zip(6), "udacity", name="udacity.zip")
    assert r.status_code == 201, r.text
    d = r.json()
    assert d["n_frames"] == 6 and d["has_images"] and d["source_format"] == "udacity"
    assert d["duration_s"] == pytest.approx(5.0)  # one image per second in the names


@pytest.mark.parametrize(
    ("kwargs", "where"),
    [
        ({"corrupt_row": 3}, "IMG/center_2016_12_01_13_30_13_287.jpg, row 4, field 'center': image"),
        ({"zero_row": 1}, "empty (0 bytes)"),
        ({"steering": [0.1, float("nan"), 0, 0, 0, 0]}, "row 2, field 'steering'"),
        ({"steering": [0.1, 2.0, 0, 0, 0, 0]}, "row 2, field 'steering': steering 2.0 is not valid"),
    ],
)
def test_udacity_errors_name_file_row_field_and_leave_nothing(admin, settings, kwargs, where):
    r = upload(admin, udacity_zip(6, **kwargs), "udacity")
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert err["code"] == "invalid_drive" and where in err["message"], err
    assert err["details"][0]["field"]
    assert admin.get(f"/api/projects/{admin.project_id}/drives").json()["items"] == []
    from pathlib import Path

    assert (
        not list((Path(settings.storage_url) / "drives").glob("*"))
        if (Path(settings.storage_url) / "drives").exists()
        else True
    )


def test_steering_units_option(admin):
    r = upload(
        admin,
        udacity_zip(6, steering=[10, -20, 0, 5, 25, -25]),
        "udacity",
        steering_units="degrees",
        steering_sign=-1,
    )
    assert r.status_code == 201, r.text
    frames = admin.get(f"/api/drives/{r.json()['id']}/frames").json()["items"]
    assert frames[0]["theta"] == pytest.approx(-0.2) and frames[4]["theta"] == pytest.approx(-0.5)


def test_non_monotonic_timestamps_and_frame_mismatch(admin, tmp_path):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr(
            "driving_log.csv",
            "IMG/center_2016_12_01_13_30_12_287.jpg,,,0.1,0,0,1\n"
            "IMG/center_2016_12_01_13_30_11_287.jpg,,,0.1,0,0,1\n",
        )
    r = upload(admin, buf.getvalue(), "udacity")
    assert r.status_code == 422 and "row 2, field 'center': timestamp" in r.json()["error"]["message"]
    video, tel = video_files(tmp_path, n=8, rows=6)
    r = admin.post(
        f"/api/projects/{admin.project_id}/drives",
        data={"format": "video"},
        files=[("file", ("drive.avi", video)), ("file", ("telemetry.csv", tel))],
    )
    assert r.status_code == 422 and "more frames than telemetry.csv has rows" in r.json()["error"]["message"]


def test_zip_slip_and_empty_upload_are_refused(admin):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("../../evil.txt", "x")
    r = upload(admin, buf.getvalue(), "backseat")
    assert r.status_code == 400 and "escapes" in r.json()["error"]["message"]
    r = upload(admin, b"", "backseat")
    assert r.status_code == 422 and "empty" in r.json()["error"]["message"]


def test_donkey_skips_deleted_and_video_imports(admin, tmp_path):
    r = upload(admin, donkey_zip(6, deleted=(2,)), "donkey")
    assert r.status_code == 201, r.text
    assert r.json()["n_frames"] == 5 and r.json()["meta"]["skipped"] == 1
    video, tel = video_files(tmp_path, n=8)
    r = admin.post(
        f"/api/projects/{admin.project_id}/drives",
        data={"format": "video"},
        files=[("file", ("drive.avi", video)), ("file", ("telemetry.csv", tel))],
    )
    assert r.status_code == 201, r.text
    assert r.json()["n_frames"] == 8 and r.json()["has_images"]


def test_authors_csv_imports_labels_and_a_second_pass(admin):
    r = upload(admin, authors_csv(8, bom=True), "authors", name="swerve_left.csv", annotator="jake")
    assert r.status_code == 201, r.text
    d = r.json()
    assert d["n_frames"] == 8 and not d["has_images"]
    labels = admin.get(f"/api/drives/{d['id']}/labels").json()["annotators"]
    assert labels["jake"][:3] == [-6.0, -3.0, 0.0]
    # a second file of the same drive, larger corrections than any gamepad: no range check
    r = admin.post(
        f"/api/drives/{d['id']}/labels/import",
        data={"annotator": "jake-no-eps"},
        files={"file": ("no_eps_swerve_left.csv", authors_csv(8, c_scale=15.0))},
    )
    assert r.status_code == 201, r.text
    labels = admin.get(f"/api/drives/{d['id']}/labels").json()["annotators"]
    assert labels["jake-no-eps"][0] == -30.0
    cov = admin.get(f"/api/drives/{d['id']}/coverage").json()["items"]
    assert sorted(c["username"] for c in cov) == ["jake", "jake-no-eps"] and all(
        c["fraction"] == 1 for c in cov
    )
    assert admin.get(f"/api/drives/{d['id']}/chunks").status_code == 404  # telemetry-only
    # the admin page tells the accounts made for imported labels apart, and they get a login
    # only with a password
    jake = next(u for u in admin.get("/api/users").json()["items"] if u["username"] == "jake")
    assert jake["imported"] and not jake["is_active"]
    r = admin.patch(f"/api/users/{jake['id']}", json={"is_active": True})
    assert r.status_code == 422 and r.json()["error"]["details"][0]["field"] == "body.is_active"
    r = admin.patch(f"/api/users/{jake['id']}", json={"is_active": True, "password": "jake's own pw"})
    assert r.status_code == 200 and r.json()["is_active"] and not r.json()["imported"]


def test_streamed_progress(admin, tmp_path):
    r = admin.post(
        f"/api/projects/{admin.project_id}/drives?stream=true",
        data={"format": "backseat"},
        files=[("file", ("d.zip", core_zip(tmp_path, n=60)))],
    )
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/x-ndjson")
    events = [json.loads(line) for line in r.text.splitlines()]
    stages = [e["stage"] for e in events]
    assert "frames" in stages and "upload" in stages and stages[-1] == "done"
    assert events[-1]["drive"]["n_frames"] == 60
    r = admin.post(
        f"/api/projects/{admin.project_id}/drives?stream=true",
        data={"format": "udacity"},
        files=[("file", ("d.zip", udacity_zip(6, corrupt_row=2)))],
    )
    last = json.loads(r.text.splitlines()[-1])
    assert last["stage"] == "error" and "row 3" in last["error"]["message"]


def test_a_long_import_reports_every_stage_as_it_goes(admin, tmp_path):
    n = 300
    r = admin.post(
        f"/api/projects/{admin.project_id}/drives?stream=true",
        data={"format": "backseat"},
        files=[("file", ("d.zip", core_zip(tmp_path, n=n)))],
    )
    assert r.status_code == 200, r.text
    events = [json.loads(line) for line in r.text.splitlines()]
    assert events[-1]["stage"] == "done" and events[-1]["drive"]["n_frames"] == n
    assert all(e["stage"] not in ("done", "error") for e in events[:-1])
    stages = list(dict.fromkeys(e["stage"] for e in events[:-1]))
    assert stages == ["unpack", "frames", "chunks", "upload", "rows"], stages
    for stage in stages:
        lines = [(e["done"], e["total"]) for e in events if e["stage"] == stage]
        done = [d for d, _ in lines]
        total = lines[0][1]
        assert all(t == total for _, t in lines) and total > 0, (stage, lines)
        assert done[0] == 0 and done[-1] == total and done == sorted(set(done)), (stage, lines)
    # a multi-hundred-item stage reports in between, not only at its start and end
    for stage in ("unpack", "frames", "chunks", "upload"):
        assert len([e for e in events if e["stage"] == stage]) >= 5, stage


def test_soft_delete_with_labels_and_admin_restore(admin):
    r = upload(admin, authors_csv(8), "authors", name="a.csv")
    labeled = r.json()["id"]
    r = upload(admin, authors_csv(8), "authors", name="b.csv")
    d2 = r.json()["id"]
    # drop the labels from d2 by deleting... it has labels too; use an unlabeled core drive instead
    assert admin.delete(f"/api/drives/{labeled}").json() == {"drive_id": labeled, "deleted": "soft"}
    assert admin.get(f"/api/drives/{labeled}").status_code == 404
    listed = admin.get(f"/api/projects/{admin.project_id}/drives?include_deleted=true").json()["items"]
    assert {d["id"] for d in listed} == {labeled, d2}
    r = admin.post(f"/api/drives/{labeled}/restore")
    assert r.status_code == 200 and r.json()["deleted_at"] is None
    assert len(admin.get(f"/api/drives/{labeled}/labels").json()["annotators"]) == 1
    assert np.isfinite(admin.get(f"/api/drives/{labeled}").json()["n_frames"])
