"""Drive import options per format: an option a format honours changes the import; one it
cannot honour is a 422 naming the form field and why, never dropped silently. Also the
NDJSON progress line's schema in the OpenAPI document."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import pytest
from sqlalchemy import func, select

from backend.models import Drive
from backseat.formats import FORMATS, ImportOptions, OptionRefused, Ticker, check_options
from tests.backend.drive_helpers import authors_csv, core_zip, donkey_zip, jpeg, udacity_zip, video_files


def upload(c, data: bytes, fmt: str, filename: str = "drive.zip", stream: bool = False, **form):
    """``form``: the upload's form fields (``name`` is the drive's name)."""
    return c.post(
        f"/api/projects/{c.project_id}/drives" + ("?stream=true" if stream else ""),
        files=[("file", (filename, data))],
        data={"format": fmt, **{k: str(v) for k, v in form.items()}},
    )


def upload_video(c, video: bytes, tel: bytes, **form):
    return c.post(
        f"/api/projects/{c.project_id}/drives",
        data={"format": "video", **{k: str(v) for k, v in form.items()}},
        files=[("file", ("drive.avi", video)), ("file", ("telemetry.csv", tel))],
    )


def frames_of(c, drive_id: int) -> list[dict]:
    return c.get(f"/api/drives/{drive_id}/frames").json()["items"]


def assert_refused(r, field: str, why: str) -> None:
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert err["code"] == "validation_error", err
    assert f"body.{field}: " in err["message"] and why in err["message"], err
    assert {"field": f"body.{field}", "message": err["details"][0]["message"]} in err["details"]
    assert why in err["details"][0]["message"]


def assert_nothing_stored(db, settings) -> None:
    assert db.scalar(select(func.count()).select_from(Drive)) == 0
    store = Path(settings.storage_url)
    assert not any(p.is_file() for p in store.rglob("*") if ".health" not in p.parts)


def udacity_zip_unstamped(n: int = 6) -> bytes:
    """Image names without the recorder's timestamp: times come from fps."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        lines = []
        for i in range(n):
            lines.append(f"IMG/center_{i}.jpg,,,0.1,0.5,0,20.1")
            zf.writestr(f"IMG/center_{i}.jpg", jpeg(i))
        zf.writestr("driving_log.csv", "\n".join(lines) + "\n")
    return buf.getvalue()


def donkey_zip_unstamped(n: int = 5) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        recs = []
        for i in range(n):
            zf.writestr(f"tub/images/{i}.jpg", jpeg(i))
            recs.append(json.dumps({"_index": i, "cam/image_array": f"{i}.jpg", "user/angle": 0.5}))
        zf.writestr("tub/catalog_0.catalog", "\n".join(recs) + "\n")
        zf.writestr("tub/manifest.json", json.dumps({"paths": ["catalog_0.catalog"], "deleted_indexes": []}))
    return buf.getvalue()


def video_tel_without_t(n: int = 8) -> bytes:
    return ("steering,speed\n" + "".join(f"{0.5 if i == 0 else 0.0},3.0\n" for i in range(n))).encode()


# ---------------------------------------------------------------- refused


CORE_REFUSALS = [
    ("theta_max_deg", "30", "records theta_max_deg in drive.json"),
    ("steering_units", "normalized", "the core format records its own units"),
    ("steering_units", "degrees", "leave it empty"),
    ("steering_sign", "-1", "sign convention"),
    ("fps", "10", "every frame's timestamp in telemetry.csv"),
    ("annotator", "jake", "labels/<annotator>.csv"),
]


@pytest.mark.parametrize(("field", "value", "why"), CORE_REFUSALS)
def test_core_format_refuses_what_drive_json_records(admin, db, settings, tmp_path, field, value, why):
    data = core_zip(tmp_path, n=4)
    assert_refused(upload(admin, data, "backseat", **{field: value}), field, why)
    # the streamed upload is refused before it streams: a plain 422, not an NDJSON error line
    r = upload(admin, data, "backseat", stream=True, **{field: value})
    assert r.headers["content-type"].startswith("application/json")
    assert_refused(r, field, why)
    assert_nothing_stored(db, settings)


def test_every_refused_option_is_named_at_once(admin, tmp_path):
    r = upload(admin, core_zip(tmp_path, n=4), "backseat", fps=10, annotator="jake", steering_sign=-1)
    assert r.status_code == 422
    fields = [d["field"] for d in r.json()["error"]["details"]]
    assert fields == ["body.steering_sign", "body.fps", "body.annotator"]


def test_core_format_honours_the_name_and_neutral_values(admin, tmp_path):
    r = upload(
        admin, core_zip(tmp_path, n=4), "backseat", name="renamed", steering_sign=1, fps=0, annotator=""
    )
    assert r.status_code == 201, r.text
    assert r.json()["name"] == "renamed" and r.json()["theta_max_deg"] == 50.0


@pytest.mark.parametrize(
    ("fmt", "field", "value", "why"),
    [
        ("authors", "steering_units", "degrees", "the authors' CSV records its own units"),
        ("authors", "fps", "10", "image name's timestamp"),
        ("udacity", "annotator", "jake", "a 7-column driving_log.csv carries no labels"),
        ("udacity", "fps", "10", "every image name carries its timestamp"),
        ("donkey", "annotator", "jake", "a Donkeycar tub carries no labels"),
    ],
)
def test_formats_refuse_what_they_cannot_use(admin, db, settings, fmt, field, value, why):
    data = {"authors": authors_csv(8), "udacity": udacity_zip(6), "donkey": donkey_zip(6)}[fmt]
    filename = "a.csv" if fmt == "authors" else "d.zip"
    assert_refused(upload(admin, data, fmt, filename=filename, **{field: value}), field, why)
    assert_nothing_stored(db, settings)


def test_video_refuses_annotator_and_fps_beside_a_t_column(admin, db, settings, tmp_path):
    video, tel = video_files(tmp_path, n=8)
    assert_refused(upload_video(admin, video, tel, annotator="jake"), "annotator", "carry no labels")
    assert_refused(upload_video(admin, video, tel, fps=5), "fps", "telemetry.csv has a 't' column")
    assert_nothing_stored(db, settings)


def test_a_refusal_found_while_reading_is_the_streams_error_line(admin, db, settings):
    r = upload(admin, udacity_zip(6), "udacity", stream=True, fps=10)
    assert r.status_code == 200
    last = json.loads(r.text.splitlines()[-1])
    assert last["stage"] == "error" and last["error"]["code"] == "validation_error"
    assert last["error"]["details"][0]["field"] == "body.fps"
    assert "body.fps: every image name carries its timestamp" in last["error"]["message"]
    assert_nothing_stored(db, settings)


def test_udacity_with_the_authors_15_columns_follows_the_authors_rules(admin):
    r = upload(admin, authors_csv(8), "udacity", filename="driving_log.csv", steering_units="degrees")
    assert_refused(r, "steering_units", "the authors' CSV records its own units")
    r = upload(admin, authors_csv(8), "udacity", filename="driving_log.csv", annotator="jake")
    assert r.status_code == 201, r.text
    assert list(admin.get(f"/api/drives/{r.json()['id']}/labels").json()["annotators"]) == ["jake"]


# ---------------------------------------------------------------- honoured


def test_udacity_honours_theta_max_units_sign_and_fps_without_stamps(admin):
    r = upload(
        admin,
        udacity_zip(6, steering=[10, -20, 0, 5, 25, -25]),
        "udacity",
        theta_max_deg=25,
        steering_units="degrees",
        steering_sign=-1,
        name="u",
    )
    assert r.status_code == 201, r.text
    assert r.json()["theta_max_deg"] == 25.0 and r.json()["name"] == "u"
    theta = [f["theta"] for f in frames_of(admin, r.json()["id"])]
    assert theta[:2] == pytest.approx([-0.4, 0.8]) and theta[4] == pytest.approx(-1.0)
    r = upload(admin, udacity_zip_unstamped(6), "udacity", fps=4)
    assert r.status_code == 201, r.text
    assert r.json()["fps"] == pytest.approx(4.0) and r.json()["duration_s"] == pytest.approx(1.25)


def test_authors_honours_theta_max_sign_and_annotator(admin):
    plain = upload(admin, authors_csv(8), "authors", filename="a.csv").json()
    r = upload(
        admin,
        authors_csv(8),
        "authors",
        filename="b.csv",
        theta_max_deg=25,
        steering_sign=-1,
        annotator="amy",
        name="au",
    )
    assert r.status_code == 201, r.text
    d = r.json()
    assert d["theta_max_deg"] == 25.0 and d["name"] == "au"
    assert [f["theta"] for f in frames_of(admin, d["id"])] == pytest.approx(
        [-f["theta"] for f in frames_of(admin, plain["id"])]
    )
    labels = admin.get(f"/api/drives/{d['id']}/labels").json()["annotators"]
    assert list(labels) == ["amy"] and labels["amy"][:3] == [6.0, 3.0, 0.0]


def test_donkey_honours_units_sign_and_fps_without_stamps(admin):
    r = upload(
        admin,
        donkey_zip_unstamped(5),
        "donkey",
        steering_units="radians",
        steering_sign=-1,
        fps=10,
        name="dk",
    )
    assert r.status_code == 201, r.text
    d = r.json()
    assert d["name"] == "dk" and d["fps"] == pytest.approx(10.0) and d["duration_s"] == pytest.approx(0.4)
    # 0.5 rad = 28.65 degrees of theta_max 50
    assert frames_of(admin, d["id"])[0]["theta"] == pytest.approx(-0.5 * 180 / 3.141592653589793 / 50, 1e-4)


def test_video_honours_units_sign_and_fps_without_a_t_column(admin, tmp_path):
    video, _ = video_files(tmp_path, n=8)
    r = upload_video(
        admin, video, video_tel_without_t(8), steering_units="degrees", steering_sign=-1, fps=8, name="v"
    )
    assert r.status_code == 201, r.text
    d = r.json()
    assert d["name"] == "v" and d["fps"] == pytest.approx(8.0) and d["duration_s"] == pytest.approx(7 / 8)
    assert frames_of(admin, d["id"])[0]["theta"] == pytest.approx(-0.01)


# ---------------------------------------------------------------- the table and the helpers


def test_check_options_matches_the_table():
    values = {
        "theta_max_deg": 30.0,
        "steering_units": "degrees",
        "steering_sign": -1,
        "fps": 5.0,
        "annotator": "x",
        "telemetry_only": True,
        "resize_frames": True,
    }
    for fmt in FORMATS.values():
        for field in fmt.refuses:
            opts = ImportOptions(format=fmt.name, **{field: values[field]})  # type: ignore[arg-type]
            with pytest.raises(OptionRefused) as e:
                check_options(opts)
            assert e.value.refused[0][0] == field
    check_options(ImportOptions(format="backseat", default_theta_max_deg=30.0))  # a default is not "given"


def test_ticker_reports_start_every_few_percent_or_quarter_second_and_end():
    lines: list[tuple[str, int, int]] = []
    now = [0.0]
    tick = Ticker(lambda s, d, t: lines.append((s, d, t)), "frames", 1000, clock=lambda: now[0])
    for i in range(1, 101):  # 100 items quickly: every 2% (50 items) reports
        tick(i)
    assert lines == [("frames", 0, 1000), ("frames", 50, 1000), ("frames", 100, 1000)]
    now[0] = 0.3  # slow items: a report after 0.25 s whatever the count
    tick(101)
    assert lines[-1] == ("frames", 101, 1000)
    tick(1000)
    tick.finish()
    assert lines[-1] == ("frames", 1000, 1000) and [d for _, d, _ in lines].count(1000) == 1


def test_the_progress_stream_is_documented(app):
    doc = app.openapi()
    op = doc["paths"]["/api/projects/{project_id}/drives"]["post"]
    content = op["responses"]["200"]["content"]["application/x-ndjson"]
    schema = content["schema"]
    assert content["itemSchema"] == schema and schema["title"] == "DriveImportProgress"
    assert set(schema["properties"]) == {"stage", "done", "total", "drive", "error"}
    assert set(schema["required"]) == {"stage", "done", "total", "drive", "error"}
    refs = []

    def walk(node):
        if isinstance(node, dict):
            refs.extend(v for k, v in node.items() if k == "$ref")
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(schema)
    assert refs and "$defs" not in schema
    for ref in refs:
        assert ref.split("/")[-1] in doc["components"]["schemas"], ref
