"""Property-based: malformed CSVs, catalogs, manifests, drive folders, videos and archives
in every format, uploaded over REST (plain and streamed). Whatever the input: never a
5xx, never a partial drive (a refusal leaves the database and storage as they were), never
a file outside the new drive's folder, and never a frame copied from outside the upload."""

from __future__ import annotations

import io
import json
import os
import tarfile
import tempfile
import zipfile
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sqlalchemy import func, select

from backend.models import Drive
from backseat.formats import FORMATS

BUDGET = settings(
    max_examples=8, deadline=None, derandomize=True, database=None, suppress_health_check=list(HealthCheck)
)
# A file outside every upload that hostile names point at; one per pytest worker process.
SECRET = Path(tempfile.gettempdir()) / f"backseat-property-secret-{os.getpid()}" / "secret.jpg"
JPEG = cv2.imencode(".jpg", np.full((24, 32, 3), 128, np.uint8))[1].tobytes()
SECRET_BYTES = cv2.imencode(".jpg", np.full((24, 32, 3), 7, np.uint8))[1].tobytes()
IMAGE = st.sampled_from([JPEG, JPEG[: len(JPEG) // 2], b"", b"\xff\xd8\xff", b"\x89PNG\r\n\x1a\n", b"GIF89a"])
NUMBER = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**30), 10**30).map(str),
    st.sampled_from(["", "nan", "1e309", "0.1", "-0.5", "0", "°", '"', "1,5"]),
)
HOSTILE = st.sampled_from(
    [
        str(SECRET),
        "../" * 20 + str(SECRET).lstrip("/"),
        "..%2F" * 8 + "secret.jpg",
        "",
        "/",
        "..",
        "a\\..\\..\\b",
    ]
)
STAMP = "center_2016_12_01_13_30_{:02d}_287.jpg"


def encode(text: str, how: str) -> bytes:
    """The text as a recorder or a hostile client might write it."""
    return {
        "utf8": text.encode(),
        "bom": b"\xef\xbb\xbf" + text.encode(),
        "latin1": text.encode() + "\xe9\n".encode("latin-1"),
        "nul": text.encode()[:10] + b"\0" + text.encode()[10:],
        "long": text.encode() + b"x" * 140_000,
    }[how]


ENCODING = st.sampled_from(["utf8", "utf8", "bom", "latin1", "nul", "long"])


def pack(files: dict[str, bytes], how: str) -> list[tuple[str, bytes]]:
    if how == "parts":
        return list(files.items())
    buf = io.BytesIO()
    if how.startswith("tar"):
        with tarfile.open(fileobj=buf, mode="w") as tf:
            for name, data in files.items():
                info = tarfile.TarInfo(name)
                info.size = len(data)
                tf.addfile(info, io.BytesIO(data))
        return [("d.tar", buf.getvalue())]
    with zipfile.ZipFile(buf, "w") as zf:
        for name, data in files.items():
            zf.writestr(name, data)
    data = buf.getvalue()
    return [("d.zip", data[: len(data) * 2 // 3] if how == "zip-truncated" else data)]


PACKING = st.sampled_from(["zip", "zip", "tar", "parts", "zip-truncated"])


@st.composite
def udacity(draw) -> tuple[str, dict[str, bytes]]:
    rows, files = [], {}
    for i in range(draw(st.integers(0, 4))):
        name = draw(st.one_of(st.just(f"IMG/{STAMP.format(10 + i)}"), HOSTILE))
        cells = [name, "", "", draw(NUMBER), "0.5", "0", draw(NUMBER)]
        rows.append(",".join(cells[: draw(st.sampled_from([7, 7, 7, 3, 8]))]))
        if draw(st.booleans()):
            files[f"IMG/{STAMP.format(10 + i)}"] = draw(IMAGE)
    files["driving_log.csv"] = encode("\n".join(rows) + "\n", draw(ENCODING))
    return "udacity", files


@st.composite
def authors(draw) -> tuple[str, dict[str, bytes]]:
    rows = []
    for i in range(draw(st.integers(0, 4))):
        cells = [f"C:\\x\\center(theta=1)_2018_03_21_19_00_{40 + i:02d}_358.jpg", "null", "null"]
        cells += draw(st.lists(NUMBER, min_size=11, max_size=13))
        rows.append(",".join(cells))
    return "authors", {"swerve_left.csv": encode("\n".join(rows), draw(ENCODING))}


JSONISH = st.recursive(
    st.none() | st.booleans() | st.integers(-(10**20), 10**20) | st.floats() | st.text(max_size=6),
    lambda kids: st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=5), kids, max_size=3),
    max_leaves=5,
)


@st.composite
def donkey(draw) -> tuple[str, dict[str, bytes]]:
    recs = []
    for i in range(draw(st.integers(0, 4))):
        rec = {"_index": i, "_timestamp_ms": 1000 + 50 * i, "user/angle": draw(st.floats(-2, 2) | JSONISH)}
        rec["cam/image_array"] = draw(st.one_of(st.just(f"{i}.jpg"), HOSTILE, JSONISH))
        recs.append(json.dumps(rec))
    catalogs = draw(
        st.sampled_from([["catalog_0.catalog"], [str(SECRET)], ["../" * 20 + "etc/hostname"], "x"])
    )
    manifest = [
        ["cam/image_array"],
        {},
        {"paths": catalogs, "deleted_indexes": draw(st.sampled_from([[], [1], "x"]))},
    ]
    files = {f"tub/images/{i}.jpg": draw(IMAGE) for i in range(4)}
    files["tub/catalog_0.catalog"] = encode("\n".join(recs), draw(ENCODING))
    files["tub/manifest.json"] = encode("\n".join(json.dumps(x) for x in manifest), draw(ENCODING))
    return "donkey", files


@st.composite
def core(draw) -> tuple[str, dict[str, bytes]]:
    n = draw(st.integers(0, 3))
    doc = draw(
        st.one_of(JSONISH, st.just({"format": "backseat-drive/1", "frames": True, "theta_max_deg": 50}))
    )
    rows = ["t,theta,speed,x,y,yaw"] + [
        ",".join([f"{i / 20}", *draw(st.lists(NUMBER, min_size=5, max_size=5))]) for i in range(n)
    ]
    files = {
        "d/drive.json": json.dumps(doc).encode(),
        "d/telemetry.csv": encode("\n".join(rows), draw(ENCODING)),
    }
    files |= {f"d/frames/{i:06d}.jpg": draw(IMAGE) for i in range(n)}
    return "backseat", files


def tiny_video(n: int) -> bytes:
    path = SECRET.parent / "v.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 20.0, (32, 24))
    for i in range(n):
        w.write(np.full((24, 32, 3), i * 20, np.uint8))
    w.release()
    return path.read_bytes()


@st.composite
def video(draw) -> tuple[str, dict[str, bytes]]:
    n = draw(st.integers(0, 3))
    data = draw(st.one_of(st.binary(max_size=300), st.just(tiny_video(max(n, 1)))))
    rows = ["t,steering,speed"] + [",".join([f"{i / 20}", draw(NUMBER), "3"]) for i in range(n)]
    return "video", {"drive.avi": data, "telemetry.csv": encode("\n".join(rows), draw(ENCODING))}


DRIVES = {
    "udacity": udacity(),
    "authors": authors(),
    "donkey": donkey(),
    "backseat": core(),
    "video": video(),
}


def stored(settings_) -> set[str]:
    store = Path(settings_.storage_url)
    return {
        p.relative_to(store).as_posix() for p in store.rglob("*") if p.is_file() and ".health" not in p.parts
    }


def test_every_format_has_a_generator():
    assert set(DRIVES) == set(FORMATS), "a new format needs its malformed-input generator here"


@pytest.mark.parametrize("fmt", sorted(FORMATS))
def test_no_input_gets_a_5xx_a_partial_drive_or_an_outside_file(admin, db, settings, fmt):
    SECRET.parent.mkdir(parents=True, exist_ok=True)
    SECRET.write_bytes(SECRET_BYTES)

    @BUDGET
    @given(drive=DRIVES[fmt], packing=PACKING, stream=st.booleans())
    def run(drive: tuple[str, dict[str, bytes]], packing: str, stream: bool) -> None:
        fmt_, files = drive
        parts = pack(files, packing)
        before = stored(settings)
        n_before = db.scalar(select(func.count()).select_from(Drive))
        db.rollback()
        url = f"/api/projects/{admin.project_id}/drives" + ("?stream=true" if stream else "")
        r = admin.post(url, files=[("file", p) for p in parts], data={"format": fmt_})
        assert r.status_code < 500, r.text
        if r.status_code == 200:  # streamed: the last line is the outcome
            last = json.loads(r.text.splitlines()[-1])
            assert last["stage"] in ("done", "error"), last
            ok = last["stage"] == "done"
            if not ok:
                assert set(last["error"]) == {"code", "message", "details"}, last
                assert last["error"]["code"] in (
                    "invalid_drive",
                    "bad_request",
                    "too_large",
                    "validation_error",
                )
            drive_id = last["drive"]["id"] if ok else None
        else:
            ok = r.status_code == 201
            if not ok:
                assert set(r.json()["error"]) == {"code", "message", "details"}, r.text
            drive_id = r.json()["id"] if ok else None
        after = stored(settings)
        n_after = db.scalar(select(func.count()).select_from(Drive))
        db.rollback()
        if not ok:
            assert after == before and n_after == n_before, "a refused import left something behind"
            return
        new = after - before
        assert new and all(p.startswith(f"drives/{drive_id}/") for p in new), new
        store = Path(settings.storage_url)
        for p in new:
            assert (store / p).read_bytes() != SECRET_BYTES, f"{p} is a copy of a file outside the upload"

    run()
