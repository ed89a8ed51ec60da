"""Feedback settings and per-frame feedback, dataset snapshots frozen in storage, export."""

from __future__ import annotations

import csv
import io
import json
import tarfile

import numpy as np
import pytest

from backend.models import Role
from backseat.feedback import compute_feedback
from backseat.snapshot import load_snapshot
from tests.backend.drive_helpers import core_zip

C = [0.0, 3.0, -8.0, 10.0, -2.0, 6.0]


@pytest.fixture
def labeled(login, tmp_path):
    admin = login("root", Role.admin)
    pid = admin.post("/api/projects", json={"name": "P"}).json()["id"]
    did = admin.post(
        f"/api/projects/{pid}/drives",
        data={"format": "backseat"},
        files=[("file", ("d.zip", core_zip(tmp_path, n=10)))],
    ).json()["id"]
    lp = admin.post(f"/api/drives/{did}/passes", json={}).json()["id"]
    samples = [{"frame": i, "c_deg": c} for i, c in enumerate(C)]
    assert (
        admin.post(
            f"/api/passes/{lp}/batches", json={"batch_id": "x", "seq": 0, "samples": samples}
        ).status_code
        == 200
    )
    theta = np.array([f["theta"] for f in admin.get(f"/api/drives/{did}/frames").json()["items"]])
    return admin, pid, did, theta


def test_feedback_is_the_cores_and_versioned(labeled):
    admin, pid, did, theta = labeled
    fb = admin.get(f"/api/drives/{did}/feedback").json()
    want = compute_feedback(theta[:6], C, eps_deg=5.0)
    assert [i["frame"] for i in fb["items"]] == list(range(6))
    np.testing.assert_allclose([i["f"] for i in fb["items"]], want, atol=1e-6)
    assert fb["normalizer_deg"] == 10.0 and fb["setting_version"] == 0 and fb["label_version"] > 0
    s = admin.post(
        f"/api/projects/{pid}/feedback-settings",
        json={"name": "default", "params": {"eps_deg": 0, "normalize": 22}},
    )
    assert s.status_code == 201 and s.json()["version"] == 1
    fb2 = admin.get(f"/api/drives/{did}/feedback").json()
    np.testing.assert_allclose(
        [i["f"] for i in fb2["items"]], compute_feedback(theta[:6], C, eps_deg=0, normalize=22.0), atol=1e-6
    )
    assert fb2["normalizer_deg"] == 22.0 and fb2["setting_version"] == 1
    assert admin.get(f"/api/drives/{did}/feedback?version=0").json()["normalizer_deg"] == 10.0
    versions = admin.get(f"/api/projects/{pid}/feedback-settings").json()["items"]
    assert [(v["name"], v["version"]) for v in versions] == [("default", 1)]
    bad = admin.post(f"/api/projects/{pid}/feedback-settings", json={"params": {"scope": "galaxy"}})
    assert bad.status_code == 422 and bad.json()["error"]["details"][0]["field"].endswith("scope")


def test_snapshot_freezes_normalizer_and_loads_for_training(labeled, settings):
    admin, pid, did, theta = labeled
    r = admin.post(f"/api/projects/{pid}/datasets", json={"name": "v1", "fps": None})
    assert r.status_code == 201, r.text
    snap = r.json()
    assert snap["status"] == "ready" and snap["n_frames"] == 6 and snap["normalizer_deg"] == 10.0
    assert snap["storage_prefix"] == f"snapshots/{snap['id']}" and snap["params"]["drive_ids"] == [did]
    # more labels later do not change the snapshot
    lp = admin.post(f"/api/drives/{did}/passes", json={}).json()["id"]
    admin.post(
        f"/api/passes/{lp}/batches", json={"batch_id": "y", "seq": 0, "samples": [{"frame": 9, "c_deg": -20}]}
    )
    assert admin.get(f"/api/drives/{did}/feedback").json()["normalizer_deg"] == 20.0
    loaded = load_snapshot(f"{settings.storage_url}/{snap['storage_prefix']}", settings.storage_url)
    assert loaded.normalizer_deg == 10.0 and loaded.n_frames == 6
    from backseat.datasets import Preprocess

    ds = loaded.dataset(preprocess=Preprocess(12, 16), fps=None, flip=False)
    np.testing.assert_allclose(ds.f.numpy(), compute_feedback(theta[:6], C, eps_deg=5.0), atol=1e-6)
    assert admin.post(f"/api/projects/{pid}/datasets", json={"name": "v1"}).status_code == 409
    assert admin.get(f"/api/datasets/{snap['id']}").json()["name"] == "v1"
    assert [d["name"] for d in admin.get(f"/api/projects/{pid}/datasets").json()["items"]] == ["v1"]


def test_export_csv_jsonl_webdataset(labeled):
    admin, pid, did, theta = labeled
    r = admin.get(f"/api/projects/{pid}/export?format=csv&flip=true")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(r.text)))
    assert list(rows[0]) == [
        "drive_id",
        "drive",
        "frame",
        "t",
        "theta",
        "c_root",
        "c_agg",
        "f",
        "split",
        "flipped",
    ]
    assert len(rows) == 12 and {r["split"] for r in rows} <= {"train", "val"}
    assert float(rows[2]["c_root"]) == 3.0 and float(rows[3]["c_root"]) == -3.0 and rows[3]["flipped"] == "1"
    for part in ("train", "val"):
        lines = admin.get(f"/api/projects/{pid}/export?format=jsonl&split={part}").text.splitlines()
        assert len(lines) == sum(r["split"] == part for r in rows[::2])
        assert all(json.loads(x)["split"] == part for x in lines)
    with tarfile.open(
        fileobj=io.BytesIO(admin.get(f"/api/projects/{pid}/export?format=webdataset").content)
    ) as tar:
        names = tar.getnames()
    assert len(names) == 12 and names[0].endswith(".jpg") and names[1].endswith(".json")
    import pyarrow.parquet as pq

    table = pq.read_table(
        io.BytesIO(admin.get(f"/api/projects/{pid}/export?format=parquet&flip=true").content)
    )
    assert table.column_names == list(rows[0]) and table.num_rows == 12
    assert table.column("c_root").to_pylist()[:4] == [float(r["c_root"]) for r in rows[:4]]
    snap = admin.post(f"/api/projects/{pid}/datasets", json={"name": "frozen"}).json()
    rows = list(
        csv.DictReader(io.StringIO(admin.get(f"/api/projects/{pid}/export?dataset_id={snap['id']}").text))
    )
    assert len(rows) == 6 and "c_root" not in rows[0]


def test_snapshot_export_per_annotator_rows(labeled):
    """The snapshot page's "per-annotator rows": each label with its pass and review status;
    a webdataset shard cannot hold them and says so."""
    admin, pid, did, _theta = labeled
    snap = admin.post(f"/api/projects/{pid}/datasets", json={"name": "frozen"}).json()
    r = admin.get(f"/api/projects/{pid}/export?dataset_id={snap['id']}&rows=annotators")
    assert r.status_code == 200
    assert r.headers["content-disposition"].endswith(f'dataset-{snap["id"]}-annotators.csv"')
    rows = list(csv.DictReader(io.StringIO(r.text)))
    lp = admin.get(f"/api/drives/{did}/passes").json()["items"][0]["id"]
    assert [(int(x["frame"]), x["annotator"], int(x["pass_id"]), x["review_status"]) for x in rows] == [
        (i, "root", lp, "") for i in range(6)
    ]
    assert [float(x["c"]) for x in rows] == C
    bad = admin.get(f"/api/projects/{pid}/export?format=webdataset&rows=annotators")
    assert bad.status_code == 422 and bad.json()["error"]["details"][0]["field"] == "query.rows"
