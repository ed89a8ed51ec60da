"""Frame delivery: chunk index + chunks with ETag, immutable caching and Range; frames; thumbnails."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from backend.models import Role
from tests.backend.drive_helpers import core_zip


@pytest.fixture
def drive(login, tmp_path):
    c = login("root", Role.admin)
    pid = c.post("/api/projects", json={"name": "P"}).json()["id"]
    r = c.post(
        f"/api/projects/{pid}/drives",
        data={"format": "backseat"},
        files=[("file", ("d.zip", core_zip(tmp_path, n=40)))],
    )
    assert r.status_code == 201, r.text
    return c, r.json()["id"]


def test_chunks_cover_every_frame_and_decode(drive):
    c, did = drive
    idx = c.get(f"/api/drives/{did}/chunks").json()
    assert idx["n_frames"] == 40 and idx["chunk_frames"] == 32 and len(idx["chunks"]) == 2
    assert [(k["start"], k["count"]) for k in idx["chunks"]] == [(0, 32), (32, 8)]
    ch = idx["chunks"][1]
    r = c.get(ch["url"])
    assert r.status_code == 200 and len(r.content) == ch["bytes"] == ch["offsets"][-1]
    assert r.headers["cache-control"].endswith("immutable") and r.headers["etag"] == f'"{ch["etag"]}"'
    one = r.content[ch["offsets"][3] : ch["offsets"][4]]  # frame 35
    assert one == c.get(f"/api/drives/{did}/frames/35/image").content
    assert cv2.imdecode(np.frombuffer(one, np.uint8), cv2.IMREAD_COLOR).shape == (24, 32, 3)


def test_etag_revalidation_and_range(drive):
    c, did = drive
    url = f"/api/drives/{did}/chunks/0"
    full = c.get(url)
    assert c.get(url, headers={"If-None-Match": full.headers["etag"]}).status_code == 304
    r = c.get(url, headers={"Range": "bytes=10-19"})
    assert r.status_code == 206 and r.content == full.content[10:20]
    assert r.headers["content-range"] == f"bytes 10-19/{len(full.content)}"
    assert c.get(url, headers={"Range": "bytes=-5"}).content == full.content[-5:]
    assert c.get(url, headers={"Range": f"bytes={len(full.content)}-"}).status_code == 416
    assert c.get(f"/api/drives/{did}/chunks/2").status_code == 404
    assert c.get(f"/api/drives/{did}/frames/40/image").status_code == 404


def test_thumbnail_strip(drive):
    c, did = drive
    th = c.get(f"/api/drives/{did}/chunks").json()["thumbnails"]
    r = c.get(th["url"])
    img = cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_COLOR)
    assert img.shape[1] == th["count"] * th["width"] and th["count"] == 40 and th["every"] == 1
    assert r.headers["cache-control"].endswith("immutable")
    tel = c.get(f"/api/drives/{did}/frames?start=38&count=10").json()["items"]
    assert [f["index"] for f in tel] == [38, 39]
