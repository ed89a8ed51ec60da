"""Issue #23 item 3: a burst-written Donkeycar tub imports. Donkeycar's ``Tub`` stamps
each record with the wall clock in whole milliseconds, so a fast loop writes records that
share a millisecond; they are re-timed from the record index at the tub's median rate (or
at ``fps`` when given), and the import says how many were.

The tub in ``data/donkey_burst_tub`` was written by Donkeycar's own ``Tub`` class
(donkeycar 5.3.0, ``donkeycar/parts/tub_v2.py``): ``data/make_donkey_burst_tub.py`` wrote
it, and says why it is committed rather than written here (the project does not depend on
donkeycar). The other tubs here are built by hand in the same on-disk format."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tests.backend.drive_helpers import jpeg, zip_dir

TUB = Path(__file__).parent / "data" / "donkey_burst_tub"


def upload(c, data: bytes, **form):
    return c.post(
        f"/api/projects/{c.project_id}/drives",
        files=[("file", ("tub.zip", data))],
        data={"format": "donkey", **{k: str(v) for k, v in form.items()}},
    )


def stamps_of_tub() -> list[int]:
    """The live records' _timestamp_ms, in catalog order (what the importer keeps)."""
    lines = (TUB / "manifest.json").read_text().splitlines()
    info = json.loads(lines[4])
    out = []
    for cat in info["paths"]:
        for ln in (TUB / cat).read_text().splitlines():
            rec = json.loads(ln)
            if rec["_index"] not in info["deleted_indexes"]:
                out.append(rec["_timestamp_ms"])
    return out


def frame_times(c, drive_id: int) -> np.ndarray:
    return np.asarray([f["t"] for f in c.get(f"/api/drives/{drive_id}/frames").json()["items"]])


def test_donkeycars_own_burst_written_tub_imports_with_ties_retimed(admin):
    ms = np.asarray(stamps_of_tub(), dtype=float)
    ties = int(np.sum(np.diff(ms) == 0))
    assert ties >= 3, "the fixture must have records sharing a millisecond"
    r = upload(admin, zip_dir(TUB))
    assert r.status_code == 201, r.text
    d = r.json()
    assert d["n_frames"] == len(ms) == 35  # 36 written, record 5 deleted
    assert d["meta"]["skipped"] == 1
    # every tie is re-timed (and any record its re-timed predecessor overtook)
    assert d["meta"]["retimed"] >= ties
    rate = 1000.0 / np.median(np.diff(ms)[np.diff(ms) > 0])
    assert d["meta"]["retime_fps"] == pytest.approx(rate, rel=1e-3)
    t = frame_times(admin, d["id"])
    assert np.all(np.diff(t) > 0)
    # records before the burst keep their own stamps
    first_tie = int(np.flatnonzero(np.diff(ms) == 0)[0]) + 1
    assert t[:first_tie] == pytest.approx((ms[:first_tie] - ms[0]) / 1000.0)
    # a tied record comes one median interval after its predecessor
    assert t[first_tie] - t[first_tie - 1] == pytest.approx(1.0 / rate, rel=1e-3)


def test_fps_sets_the_rate_of_retimed_records(admin):
    r = upload(admin, zip_dir(TUB), fps=10)
    assert r.status_code == 201, r.text
    d = r.json()
    assert d["meta"]["retime_fps"] == 10
    ms = np.asarray(stamps_of_tub(), dtype=float)
    first_tie = int(np.flatnonzero(np.diff(ms) == 0)[0]) + 1
    t = frame_times(admin, d["id"])
    assert t[first_tie] - t[first_tie - 1] == pytest.approx(0.1)


def tub_zip(stamps: list[int], *, line: str | None = None) -> bytes:
    """A tub in Donkeycar's tub v2 layout (manifest.json's five lines, one catalog,
    images/<index>_cam_image_array_.jpg), records stamped ``stamps``; ``line`` replaces
    the last record's line."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        recs = []
        for i, ms in enumerate(stamps):
            name = f"{i}_cam_image_array_.jpg"
            zf.writestr(f"tub/images/{name}", jpeg(i))
            recs.append(
                json.dumps(
                    {
                        "_index": i,
                        "_session_id": "s0",
                        "_timestamp_ms": ms,
                        "cam/image_array": name,
                        "user/angle": 0.1,
                    },
                    sort_keys=True,
                )
            )
        if line is not None:
            recs[-1] = line
        zf.writestr("tub/catalog_0.catalog", "\n".join(recs) + "\n")
        manifest = [
            ["cam/image_array", "user/angle"],
            ["image_array", "float"],
            {},
            {"created_at": 0, "sessions": {}},
            {
                "paths": ["catalog_0.catalog"],
                "current_index": len(stamps),
                "max_len": 1000,
                "deleted_indexes": [],
            },
        ]
        zf.writestr("tub/manifest.json", "\n".join(json.dumps(x) for x in manifest) + "\n")
    return buf.getvalue()


def test_a_tub_written_within_one_millisecond_gets_donkeycars_default_rate(admin):
    r = upload(admin, tub_zip([5000] * 6))
    assert r.status_code == 201, r.text
    d = r.json()
    assert d["meta"]["retimed"] == 5 and d["meta"]["retime_fps"] == 20
    assert frame_times(admin, d["id"]) == pytest.approx(np.arange(6) / 20.0)


def test_a_tub_without_ties_says_none_were_retimed(admin):
    r = upload(admin, tub_zip([1000 + 50 * i for i in range(5)]))
    assert r.status_code == 201, r.text
    assert r.json()["meta"]["retimed"] == 0 and "retime_fps" not in r.json()["meta"]


def test_a_stamp_that_goes_back_is_refused_naming_the_record(admin):
    r = upload(admin, tub_zip([1000, 1050, 1100, 1040, 1150]))
    assert r.status_code == 422, r.text
    msg = r.json()["error"]["message"]
    assert msg.startswith("tub/catalog_0.catalog, row 4, field '_timestamp_ms': timestamp 1040 ms is before")


def test_a_catalog_line_over_the_limit_is_refused_naming_it(admin):
    """Issue #23 item 18: a 289 MB catalog line was read whole (+1.65 GB) and accepted."""
    huge = json.dumps(
        {
            "_index": 2,
            "_timestamp_ms": 1100,
            "cam/image_array": "2_cam_image_array_.jpg",
            "user/angle": 0.1,
            "junk": "x" * (1024**2),
        }
    )
    r = upload(admin, tub_zip([1000, 1050, 1100], line=huge))
    assert r.status_code == 413, r.text
    assert r.json()["error"]["message"] == (
        "tub/catalog_0.catalog, row 3: a line longer than 1048576 bytes (the limit for one Donkeycar record)"
    )
