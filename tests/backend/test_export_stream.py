"""Feedback one drive at a time (the export's two passes) gives exactly what computing every
drive at once gives, for each normalization scope and variant; the export streams blocks of
rows whatever the drive's length, with empty cells where an annotator did not label."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from backend.importers import ImportOptions
from backend.models import Project, Role
from backend.services import drives as drive_service
from backend.services import export as export_service
from backend.services import feedback as feedback_service
from backend.services import labels as label_service
from backend.services import users
from backend.storage import Storage
from backseat.drive import Drive as CoreDrive


@pytest.fixture
def project(db, settings, tmp_path):
    """Three drives: two annotators on the first two (partly overlapping), nobody on the third;
    one annotator's corrections on drive 2 are all zero."""
    storage = Storage.from_settings(settings)
    p = Project(name="P")
    db.add(p)
    a = users.create_user(db, username="a", password="correct horse", role=Role.annotator)
    b = users.create_user(db, username="b", password="correct horse", role=Role.annotator)
    db.flush()
    rng = np.random.default_rng(3)
    drives = []
    for k, n in enumerate([40, 25, 10]):
        src = tmp_path / f"d{k}"
        CoreDrive(
            theta=rng.uniform(-0.6, 0.6, n), t=np.arange(n) / 20, speed=np.full(n, 5.0), pose=np.zeros((n, 3))
        ).save(src)
        drives.append(
            drive_service.ingest(db, storage, project=p, source=src, options=ImportOptions(name=f"d{k}"))
        )
    ca = np.full(40, np.nan)
    ca[:30] = rng.uniform(-12, 12, 30)
    cb = np.full(40, np.nan)
    cb[20:] = rng.uniform(-30, 30, 20)
    label_service.import_labels(db, drive=drives[0], user=a, corrections_deg=ca)
    label_service.import_labels(db, drive=drives[0], user=b, corrections_deg=cb)
    label_service.import_labels(db, drive=drives[1], user=a, corrections_deg=rng.uniform(-5, 5, 25))
    label_service.import_labels(db, drive=drives[1], user=b, corrections_deg=np.zeros(25))
    db.commit()
    return storage, drives


@pytest.mark.parametrize("scope", ["dataset", "drive", "annotator"])
@pytest.mark.parametrize("normalize", ["max", "authors", 15.0])
@pytest.mark.parametrize("aggregate", ["mean", "median"])
def test_streamed_feedback_equals_computing_all_at_once(db, project, scope, normalize, aggregate):
    _storage, drives = project
    params = {"scope": scope, "normalize": normalize, "aggregate": aggregate, "eps_deg": 5.0}
    whole = feedback_service.compute(db, drives, params)
    result, per_drive = feedback_service.stream(db, drives, params)
    assert result.normalizers == whole.normalizers and result.normalizer_deg == whole.normalizer_deg
    assert result.params == whole.params and result.label_version == whole.label_version
    streamed = {df.drive_id: df for df in per_drive(db)}
    assert sorted(streamed) == [d.id for d in drives]
    for d in drives:
        a, b = whole.drives[d.id], streamed[d.id]
        np.testing.assert_array_equal(a.frames, b.frames)
        np.testing.assert_allclose(a.f, b.f, atol=1e-12)
        np.testing.assert_allclose(a.correction_deg, b.correction_deg)
    assert len(whole.drives[drives[2].id].frames) == 0  # the unlabeled drive exports nothing


def test_export_in_blocks_matches_the_per_frame_feedback(db, project, monkeypatch):
    storage, drives = project
    monkeypatch.setattr(export_service, "BLOCK_ROWS", 7)  # many blocks, one boundary mid-drive
    params = feedback_service.get_setting(db, db.get(Project, drives[0].project_id)).params
    body = b"".join(
        export_service.export(
            db, storage, fmt="csv", drives=drives, params=params, snapshot=None, split=None, flip=True
        )
    )
    rows = list(csv.DictReader(io.StringIO(body.decode())))
    whole = feedback_service.compute(db, drives, params)
    want = [(d.id, int(i)) for d in drives for i in whole.drives[d.id].frames for _ in (0, 1)]
    assert [(int(r["drive_id"]), int(r["frame"])) for r in rows] == want
    assert [r["flipped"] for r in rows[:4]] == ["0", "1", "0", "1"]
    first = [r for r in rows if int(r["drive_id"]) == drives[0].id and r["flipped"] == "0"]
    # frames 0-19: only a labeled them; 20-29: both; 30-39: only b
    assert (
        first[5]["c_b"] == "" and first[5]["c_a"] != "" and first[35]["c_a"] == "" and first[35]["c_b"] != ""
    )
    f = whole.drives[drives[0].id].f
    np.testing.assert_allclose([float(r["f"]) for r in first], f, atol=1e-6)
    both = [float(r["c_agg"]) for r in first[20:30]]
    np.testing.assert_allclose(
        both, [(float(r["c_a"]) + float(r["c_b"])) / 2 for r in first[20:30]], atol=1e-3
    )
    mirrored = [r for r in rows if int(r["drive_id"]) == drives[0].id and r["flipped"] == "1"]
    assert [float(r["theta"]) for r in mirrored] == [-float(r["theta"]) for r in first]


@pytest.mark.parametrize("fmt", ["csv", "jsonl", "parquet"])
def test_per_annotator_rows_carry_pass_and_review_status(db, project, monkeypatch, fmt):
    """rows="annotators": one row per annotator's label of a frame, with the pass it came from
    and that pass's review status, beside the frame's aggregated c and f."""
    import json

    import pyarrow.parquet as pq

    from backend.models import LabelingPass, User

    storage, drives = project
    monkeypatch.setattr(export_service, "BLOCK_ROWS", 7)
    passes = {(lp.drive_id, db.get(User, lp.user_id).username): lp for lp in db.query(LabelingPass)}
    passes[(drives[0].id, "a")].review_status = "approved"
    passes[(drives[1].id, "b")].review_status = "rejected"
    db.commit()
    params = feedback_service.get_setting(db, db.get(Project, drives[0].project_id)).params
    body = b"".join(
        export_service.export(
            db,
            storage,
            fmt=fmt,
            drives=drives,
            params=params,
            snapshot=None,
            split=None,
            flip=False,
            rows="annotators",
        )
    )
    if fmt == "csv":
        rows = list(csv.DictReader(io.StringIO(body.decode())))
        assert list(rows[0]) == export_service.ANNOTATOR_COLUMNS
    elif fmt == "jsonl":
        rows = [json.loads(line) for line in body.decode().splitlines()]
    else:
        rows = pq.read_table(io.BytesIO(body)).to_pylist()
    # a labeled 30 frames of drive 0 and b 20; both all 25 of drive 1; nobody drive 2
    assert len(rows) == 30 + 20 + 25 + 25
    whole = feedback_service.compute(db, drives, params)
    for r in rows:
        d, who = int(r["drive_id"]), r["annotator"]
        lp = passes[(d, who)]
        assert int(r["pass_id"]) == lp.id
        assert (r["review_status"] or None) == lp.review_status  # empty cell / null: not reviewed
        k = int(np.flatnonzero(whole.drives[d].frames == int(r["frame"]))[0])
        assert float(r["c_agg"]) == pytest.approx(whole.drives[d].correction_deg[k], abs=1e-3)
    d0 = [r for r in rows if int(r["drive_id"]) == drives[0].id]
    assert [(int(r["frame"]), r["annotator"]) for r in d0[19:23]] == [
        (19, "a"),
        (20, "a"),
        (20, "b"),
        (21, "a"),
    ]
    assert {r["review_status"] or None for r in d0 if r["annotator"] == "a"} == {"approved"}
    with pytest.raises(ValueError, match="aggregated rows only"):
        export_service.export(
            db,
            storage,
            fmt="webdataset",
            drives=drives,
            params=params,
            snapshot=None,
            split=None,
            flip=False,
            rows="annotators",
        )


def test_per_annotator_rows_flip_negates_each_annotators_c(db, project):
    storage, drives = project
    params = feedback_service.get_setting(db, db.get(Project, drives[0].project_id)).params
    body = b"".join(
        export_service.export(
            db,
            storage,
            fmt="csv",
            drives=drives[:1],
            params=params,
            snapshot=None,
            split=None,
            flip=True,
            rows="annotators",
        )
    )
    rows = list(csv.DictReader(io.StringIO(body.decode())))
    assert len(rows) == 2 * (30 + 20)
    plain = {(r["frame"], r["annotator"]): float(r["c"]) for r in rows if r["flipped"] == "0"}
    mirrored = {(r["frame"], r["annotator"]): float(r["c"]) for r in rows if r["flipped"] == "1"}
    assert mirrored == {k: -v for k, v in plain.items()}
