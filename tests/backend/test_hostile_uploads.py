"""Hostile uploads: links inside archives, paths that escape, archives with absurd member
counts, uploads over the size limit, and files that are not what their name says. Each is
a clear 4xx naming the problem, and nothing is stored."""

from __future__ import annotations

import io
import stat
import tarfile
import zipfile

from sqlalchemy import func, select

from backend.models import Drive


def _upload(c, data: bytes, name: str = "d.zip"):
    return c.post(
        f"/api/projects/{c.project_id}/drives", files=[("file", (name, data))], data={"format": "backseat"}
    )


def _nothing_stored(db, settings) -> None:
    from pathlib import Path

    assert db.scalar(select(func.count()).select_from(Drive)) == 0
    store = Path(settings.storage_url)
    assert not any(p.is_file() for p in store.rglob("*") if ".health" not in p.parts)


def test_symlink_in_a_zip_is_refused(admin, db, settings):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        info = zipfile.ZipInfo("drive.json")
        info.external_attr = (stat.S_IFLNK | 0o777) << 16
        zf.writestr(info, "/etc/passwd")
    r = _upload(admin, buf.getvalue())
    assert r.status_code == 400 and "links are not allowed" in r.json()["error"]["message"]
    _nothing_stored(db, settings)


def test_symlink_in_a_tar_is_refused(admin, db, settings):
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tf:
        info = tarfile.TarInfo("drive.json")
        info.type = tarfile.SYMTYPE
        info.linkname = "/etc/passwd"
        tf.addfile(info)
    r = _upload(admin, buf.getvalue(), "d.tar")
    assert r.status_code == 400 and "links and devices are not allowed" in r.json()["error"]["message"]
    _nothing_stored(db, settings)


def test_absolute_and_parent_paths_are_refused(admin, db, settings):
    for member in ("/etc/cron.d/x", "../../x", "a/../../x"):
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w") as zf:
            zf.writestr(member, "x")
        r = _upload(admin, buf.getvalue())
        assert r.status_code == 400 and "escapes" in r.json()["error"]["message"], member
    _nothing_stored(db, settings)


def test_archives_with_too_many_members_or_bytes_are_refused(admin, db, settings, monkeypatch):
    import backend.importers.archive as archive

    monkeypatch.setattr(archive, "MAX_ARCHIVE_MEMBERS", 50)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for i in range(60):
            zf.writestr(f"frames/{i:06d}.jpg", b"x")
    r = _upload(admin, buf.getvalue())
    assert r.status_code == 413 and "more than 50 members" in r.json()["error"]["message"]
    _nothing_stored(db, settings)


def test_uploads_over_the_limit_are_refused(admin, db, settings, monkeypatch):
    import backend.api.routes.drives as drives_route

    monkeypatch.setattr(drives_route, "MAX_UPLOAD_BYTES", 1000)
    r = _upload(admin, b"\0" * 5000)
    assert r.status_code == 413 and r.json()["error"]["code"] == "too_large"
    _nothing_stored(db, settings)


def test_a_file_that_is_not_what_its_name_says_is_refused(admin, db, settings):
    png = b"\x89PNG\r\n\x1a\n" + b"\0" * 100
    r = _upload(admin, png, "drive.zip")
    assert r.status_code in (400, 422)
    assert (
        "not a zip or tar archive" in r.json()["error"]["message"]
        or "drive.json" in r.json()["error"]["message"]
    )
    _nothing_stored(db, settings)
