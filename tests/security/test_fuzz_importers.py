"""Fuzz every importer with malformed input: CSV rows with absurd numbers and wrong
column counts, broken JSON in tub catalogs, truncated and empty JPEGs, garbage videos. An
import either succeeds or raises ImportFailed — the API's clear 4xx naming the file, row
and field — never any other exception (which would be a 500)."""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from backend.importers import ImportFailed, ImportOptions, import_source

FUZZ = settings(
    max_examples=40, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True, database=None
)

NUMBER = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-(10**30), max_value=10**30).map(str),
    st.sampled_from(["", " ", "nan", "-inf", "1e309", "0x10", "1,5", "null", "°", "0.1.2"]),
    st.text(max_size=6),
)
JPEG = cv2.imencode(".jpg", np.full((24, 32, 3), 128, np.uint8))[1].tobytes()
IMAGE = st.sampled_from([JPEG, JPEG[: len(JPEG) // 2], b"", b"\xff\xd8\xff", b"GIF89a....", JPEG + b"junk"])


def _run(fmt: str, build) -> None:  # type: ignore[no-untyped-def]
    root = Path(tempfile.mkdtemp(prefix="fuzz-import-"))
    try:
        src = build(root / "src")
        try:
            imp = import_source(src, root / "out", ImportOptions(format=fmt))  # type: ignore[arg-type]
        except ImportFailed as e:
            assert str(e).strip(), "an import error must say what is wrong"
            return
        assert len(imp.drive) > 0 and np.all(np.isfinite(imp.drive.theta))
        assert np.all(np.abs(imp.drive.theta) <= 1)
    finally:
        shutil.rmtree(root, ignore_errors=True)


@FUZZ
@given(
    rows=st.lists(st.lists(NUMBER, min_size=0, max_size=9), min_size=0, max_size=6),
    images=st.lists(IMAGE, min_size=1, max_size=6),
)
def test_udacity_csv(rows, images):
    def build(src: Path) -> Path:
        (src / "IMG").mkdir(parents=True)
        lines = []
        for i, r in enumerate(rows):
            name = f"center_2016_12_01_13_30_{10 + i:02d}_287.jpg"
            (src / "IMG" / name).write_bytes(images[i % len(images)])
            cells = [f"IMG/{name}", "l.jpg", "r.jpg", *r] if len(r) >= 4 else r
            lines.append(",".join(cells))
        (src / "driving_log.csv").write_text("\n".join(lines))
        return src

    _run("udacity", build)


@FUZZ
@given(
    rows=st.lists(st.lists(NUMBER, min_size=12, max_size=14), min_size=0, max_size=5),
    bom=st.booleans(),
    trailing=st.sampled_from(["", "\n", ",,,,\n,,,,\n"]),
)
def test_authors_csv(rows, bom, trailing):
    def build(src: Path) -> Path:
        src.mkdir(parents=True)
        lines = []
        for i, r in enumerate(rows):
            path = f"C:\\\\x\\\\IMG\\\\center(theta=1)_2018_03_21_19_00_{40 + i:02d}_358.jpg"
            lines.append(",".join([path, "null", "null", *r]))
        p = src / "swerve_left.csv"
        p.write_text(("\ufeff" if bom else "") + "\n".join(lines) + trailing)
        return p

    _run("authors", build)


JSONISH = st.recursive(
    st.none() | st.booleans() | st.integers(-(10**20), 10**20) | st.floats() | st.text(max_size=8),
    lambda kids: st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=6), kids, max_size=3),
    max_leaves=6,
)
RECORD = st.fixed_dictionaries(
    {},
    optional={
        "_index": JSONISH | st.integers(0, 5),
        "_timestamp_ms": JSONISH | st.integers(0, 10**6),
        "cam/image_array": JSONISH | st.just("0_cam.jpg"),
        "user/angle": JSONISH | st.floats(-2, 2),
        "car/speed": JSONISH,
    },
)


@FUZZ
@given(
    records=st.lists(RECORD | JSONISH, max_size=4),
    info=st.dictionaries(
        st.sampled_from(["paths", "deleted_indexes", "current_index"]),
        JSONISH | st.just(["catalog_0.catalog"]),
        max_size=3,
    ),
    broken=st.booleans(),
    image=IMAGE,
)
def test_donkey_tub(records, info, broken, image):
    def build(src: Path) -> Path:
        tub = src / "tub"
        (tub / "images").mkdir(parents=True)
        (tub / "images" / "0_cam.jpg").write_bytes(image)
        lines = [json.dumps(r) for r in records]
        if broken:
            lines.append('{"_index": 1, "user/angle": ')
        (tub / "catalog_0.catalog").write_text("\n".join(lines))
        (tub / "manifest.json").write_text("\n".join(json.dumps(x) for x in [["cam/image_array"], {}, info]))
        return src

    _run("donkey", build)


@FUZZ
@given(
    header=st.sampled_from(["t,theta,speed,x,y,yaw", "t,theta", "", "theta,t,speed,x,y,yaw"]),
    rows=st.lists(st.lists(NUMBER, min_size=5, max_size=7), max_size=5),
    doc=st.one_of(JSONISH, st.just({"format": "backseat-drive/1", "frames": True, "theta_max_deg": 50})),
    image=IMAGE,
)
def test_core_format(header, rows, doc, image):
    def build(src: Path) -> Path:
        (src / "frames").mkdir(parents=True)
        (src / "drive.json").write_text(json.dumps(doc))
        (src / "telemetry.csv").write_text("\n".join([header, *(",".join(r) for r in rows)]))
        for i in range(len(rows)):
            (src / "frames" / f"{i:06d}.jpg").write_bytes(image)
        return src

    _run("backseat", build)


@FUZZ
@given(video=st.binary(max_size=2000), rows=st.lists(st.lists(NUMBER, min_size=1, max_size=3), max_size=4))
def test_video_and_csv(video, rows):
    def build(src: Path) -> Path:
        src.mkdir(parents=True)
        (src / "drive.mp4").write_bytes(video)
        (src / "telemetry.csv").write_text("\n".join(["t,theta,speed", *(",".join(r) for r in rows)]))
        return src

    _run("video", build)
