"""No 5xx on any input: encodings, over-long fields, empty and all-zero files, mixed frame
sizes, images too large to decode, corrupt archives, and images named but missing. Each
is a 4xx in the documented error shape naming file, row and field (with ``stream=true``,
a final NDJSON error line with the same fields), and nothing is stored."""

from __future__ import annotations

import io
import json
import struct
import zipfile
from pathlib import Path

import cv2
import numpy as np
import pytest
from sqlalchemy import func, select

from backend.models import Drive
from tests.backend.drive_helpers import authors_csv, jpeg, udacity_zip


def upload(c, data, fmt: str, filename: str = "d.zip", stream: bool = False, **form):
    files = [("file", (filename, data))] if isinstance(data, bytes) else [("file", f) for f in data]
    url = f"/api/projects/{c.project_id}/drives" + ("?stream=true" if stream else "")
    return c.post(url, files=files, data={"format": fmt, **{k: str(v) for k, v in form.items()}})


def zipped(files: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, data in files.items():
            zf.writestr(name, data)
    return buf.getvalue()


def refused(r, status: int = 422, *, starts: str = "", has: str = "") -> dict:
    assert r.status_code == status, r.text
    assert r.headers["content-type"].startswith("application/json")
    err = r.json()["error"]
    assert set(err) == {"code", "message", "details"} and err["details"][0]["field"], err
    assert err["message"].startswith(starts), err["message"]
    assert has in err["message"], err["message"]
    return err


def nothing_stored(db, settings) -> None:
    assert db.scalar(select(func.count()).select_from(Drive)) == 0
    store = Path(settings.storage_url)
    assert not any(p.is_file() for p in store.rglob("*") if ".health" not in p.parts)
    db.rollback()  # end the read, or SQLite keeps the next upload's writer waiting


def streamed_error(c, data, fmt: str, filename: str = "d.zip", **form) -> dict:
    r = upload(c, data, fmt, filename, stream=True, **form)
    assert r.status_code == 200, r.text
    last = json.loads(r.text.splitlines()[-1])
    assert last["stage"] == "error", last
    return last["error"]


STAMPED = [f"center_2016_12_01_13_30_{10 + i}_287.jpg" for i in range(3)]


def udacity_log(rows: list[str]) -> bytes:
    return "".join(r + "\n" for r in rows).encode()


# ---------------------------------------------------------------- text


def test_non_utf8_csv_and_manifest_are_refused_naming_the_line(admin, db, settings):
    log = udacity_log([f"IMG/{STAMPED[0]},,,0.1,0,0,1"]) + "IMG/caf\xe9.jpg,,,0.1,0,0,1\n".encode("latin-1")
    data = zipped({"driving_log.csv": log, f"IMG/{STAMPED[0]}": jpeg(0)})
    err = refused(upload(admin, data, "udacity"), starts="driving_log.csv, row 2: not UTF-8 text (byte 0xe9")
    assert streamed_error(admin, data, "udacity") == err  # the stream's last line: the same fields
    tub = {"tub/manifest.json": '{"paths": ["c\xe9.catalog"]}'.encode("latin-1")}
    refused(upload(admin, zipped(tub), "donkey"), starts="tub/manifest.json, row 1: not UTF-8 text")
    refused(upload(admin, b"\xff\xfe" + "x".encode("utf-16-le"), "authors", "a.csv"), has="not UTF-8 text")
    nothing_stored(db, settings)


def test_a_byte_order_mark_is_not_an_error(admin):
    data = zipped({"driving_log.csv": b"\xef\xbb\xbf" + udacity_log([f"IMG/{STAMPED[0]},,,0.1,0,0,1"]),
                   f"IMG/{STAMPED[0]}": jpeg(0)})  # fmt: skip
    assert upload(admin, data, "udacity").status_code == 201


def test_fields_longer_than_csvs_limit_are_refused(admin, db, settings):
    log = udacity_log([f"IMG/{STAMPED[0]},,,0.1,0,0,1", "x" * 140_000 + ",,,0.1,0,0,1"])
    refused(
        upload(admin, log, "udacity", "driving_log.csv"), starts="driving_log.csv, row 2", has="longer than"
    )
    refused(upload(admin, b"a" * 140_000 + b"\n", "authors", "a.csv"), has="not a valid CSV record")
    nothing_stored(db, settings)


@pytest.mark.parametrize(
    ("fmt", "status"), [("udacity", 422), ("authors", 422), ("backseat", 400), ("donkey", 400)]
)
def test_all_zero_files_are_refused(admin, db, settings, fmt, status):
    zero = b"\0" * (4 * 1024**2)  # the review's 200 MB file, smaller: the NUL check reads the first 64 KiB
    err = refused(upload(admin, zero, fmt, "drive.csv" if fmt in ("udacity", "authors") else "d.zip"), status)
    assert "NUL" in err["message"] or "the archive is empty" in err["message"], err  # zeros: an empty tar
    nothing_stored(db, settings)


def test_corrupt_and_truncated_archives_are_refused(admin, db, settings):
    data = udacity_zip(6)
    refused(upload(admin, data[: len(data) // 2], "udacity"), 400)
    broken = bytearray(data)
    broken[40:400] = b"\0" * 360  # inside the first member's compressed bytes
    r = upload(admin, bytes(broken), "udacity")
    assert r.status_code in (400, 422), r.text
    nothing_stored(db, settings)


# ---------------------------------------------------------------- images


def huge_header_jpeg(w: int = 16000, h: int = 16000) -> bytes:
    """A small JPEG whose frame header claims ``w`` x ``h``: decoding it would allocate
    w*h*3 bytes (768 MB for 16000x16000)."""
    data = bytearray(jpeg(0))
    i = 2
    while data[i + 1] not in (0xC0, 0xC2):
        i += 2 + struct.unpack(">H", data[i + 2 : i + 4])[0]
    data[i + 5 : i + 9] = struct.pack(">HH", h, w)
    return bytes(data)


def test_images_over_the_pixel_limit_are_refused_before_decoding(admin, db, settings):
    files = {"driving_log.csv": udacity_log([f"IMG/{n},,,0.1,0,0,1" for n in STAMPED])}
    files |= {f"IMG/{n}": jpeg(i) for i, n in enumerate(STAMPED)}
    files[f"IMG/{STAMPED[1]}"] = huge_header_jpeg()
    refused(
        upload(admin, zipped(files), "udacity"),
        starts=f"IMG/{STAMPED[1]}, row 2, field 'center'",
        has="16000x16000 pixels",
    )
    nothing_stored(db, settings)


def test_frames_of_different_sizes_are_stored_at_the_first_frames_size(admin, settings):
    big = cv2.imencode(".jpg", np.full((48, 64, 3), 200, np.uint8))[1].tobytes()
    files = {"driving_log.csv": udacity_log([f"IMG/{n},,,0.1,0,0,1" for n in STAMPED])}
    files |= {f"IMG/{STAMPED[0]}": jpeg(0), f"IMG/{STAMPED[1]}": big, f"IMG/{STAMPED[2]}": jpeg(2)}
    r = upload(admin, zipped(files), "udacity")
    assert r.status_code == 201, r.text
    d = r.json()
    assert d["meta"]["resized_frames"] == 1
    for i in range(3):
        img = admin.get(f"/api/drives/{d['id']}/frames/{i}/image").content
        assert cv2.imdecode(np.frombuffer(img, np.uint8), cv2.IMREAD_COLOR).shape == (24, 32, 3)
    assert admin.get(d["meta"]["thumbnails"] and f"/api/drives/{d['id']}/thumbnails").status_code == 200


def test_named_images_never_vanish(admin, db, settings):
    """A log uploaded alone, or a zip without IMG/, names images that are not there: a 422
    with how many and the first names; telemetry only is an explicit option."""
    log = udacity_log([f"IMG/{n},,,0.1,0,0,1" for n in STAMPED])
    for data, name in ((log, "driving_log.csv"), (zipped({"driving_log.csv": log}), "d.zip")):
        refused(
            upload(admin, data, "udacity", name),
            starts="driving_log.csv, row 1, field 'center'",
            has=f"3 of the 3 images it names are not in the upload: IMG/{STAMPED[0]}, IMG/{STAMPED[1]}",
        )
    nothing_stored(db, settings)
    many = [f"center_2016_12_01_13_{30 + i // 60}_{i % 60:02d}_287.jpg" for i in range(300)]
    files = {"driving_log.csv": udacity_log([f"IMG/{n},,,0.1,0,0,1" for n in many])}
    files |= {f"IMG/{n}": jpeg(0) for n in many if n != many[123]}
    refused(
        upload(admin, zipped(files), "udacity"), starts="driving_log.csv, row 124", has="1 of the 300 images"
    )
    r = upload(admin, log, "udacity", "driving_log.csv", telemetry_only="true")
    assert r.status_code == 201, r.text
    assert not r.json()["has_images"] and r.json()["n_frames"] == 3


def test_telemetry_only_is_refused_where_it_means_nothing(admin, tmp_path):
    from tests.backend.drive_helpers import core_zip

    r = upload(admin, core_zip(tmp_path, n=3), "backseat", telemetry_only="true")
    assert r.status_code == 422 and r.json()["error"]["details"][0]["field"] == "body.telemetry_only"
    assert upload(admin, authors_csv(4), "authors", "a.csv", telemetry_only="true").status_code == 201


def test_json_that_python_refuses_to_parse_is_a_422(admin, db, settings):
    """An integer of 5,000 digits (Python's int limit) or nesting deeper than its recursion
    limit: not JSONDecodeErrors, still bad input."""
    big = '{"_index": ' + "9" * 5000 + ', "user/angle": 0, "cam/image_array": "0.jpg"}'
    tub = {
        "tub/manifest.json": b'{"paths": ["c.catalog"]}',
        "tub/c.catalog": big.encode(),
        "tub/images/0.jpg": jpeg(0),
    }
    refused(upload(admin, zipped(tub), "donkey"), starts="tub/c.catalog, row 1: not a JSON line")
    deep = "[" * 100_000 + "]" * 100_000
    refused(upload(admin, zipped({"d/drive.json": deep.encode(), "d/telemetry.csv": b"t\n"}), "backseat"))
    nothing_stored(db, settings)


def test_names_too_long_for_a_file_system_are_refused(admin, db, settings):
    long = "x" * 300 + ".jpg"
    tub = {
        "tub/manifest.json": b'{"paths": ["c.catalog"]}',
        "tub/c.catalog": json.dumps({"_index": 0, "user/angle": 0, "cam/image_array": long}).encode(),
    }
    refused(
        upload(admin, zipped(tub), "donkey"),
        starts="tub/c.catalog, row 1, field 'cam/image_array'",
        has="too long",
    )
    r = upload(admin, [("telemetry.csv", b"t,theta\n0,0\n"), (long, b"x")], "video")
    refused(r, has="relative path")
    nothing_stored(db, settings)


def test_encrypted_and_self_contradicting_archives_are_400s(admin, db, settings):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("a", b"file")
        zf.writestr("a/b", b"then a folder of the same name")
    refused(upload(admin, buf.getvalue(), "backseat"), 400)
    data = bytearray(zipped({"d/drive.json": b"{}"}))
    for sig in (b"PK\x03\x04", b"PK\x01\x02"):  # set the "encrypted" flag in both headers
        i = data.index(sig)
        off = i + (6 if sig == b"PK\x03\x04" else 8)
        data[off] |= 1
    refused(upload(admin, bytes(data), "backseat"), 400, has="encrypted")
    nothing_stored(db, settings)
