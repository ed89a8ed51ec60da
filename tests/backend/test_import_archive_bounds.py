"""Issue #23 item 18: what one archive upload can cost is bounded before it is paid, and
each refusal names its limit.

- members are counted before any is listed (a 500,001-member tar was listed whole, 21.5 s
  and +223 MB, before it was refused);
- only the members the drive uses are unpacked (a 100,000-member tar of 1-byte junk was
  unpacked for a 20-frame drive), and an archive of mostly unused members is refused."""

from __future__ import annotations

import io
import tarfile
import zipfile

import pytest
from sqlalchemy import func, select

import backend.importers.archive as archive
from backend.importers import ImportOptions, TooLarge, open_archive, read_drive
from backend.models import Drive
from tests.backend.drive_helpers import donkey_zip, jpeg


def upload(c, data: bytes, name: str = "d.zip", fmt: str = "donkey"):
    return c.post(
        f"/api/projects/{c.project_id}/drives", files=[("file", (name, data))], data={"format": fmt}
    )


def nothing_stored(db) -> None:
    assert db.scalar(select(func.count()).select_from(Drive)) == 0


def tub_members(n: int = 20) -> dict[str, bytes]:
    with zipfile.ZipFile(io.BytesIO(donkey_zip(n, deleted=()))) as zf:
        return {i.filename: zf.read(i) for i in zf.infolist()}


def as_zip(files: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, data in files.items():
            zf.writestr(name, data)
    return buf.getvalue()


def as_tar(files: dict[str, bytes], mode: str = "w") -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode=mode) as tf:
        for name, data in files.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tf.addfile(info, io.BytesIO(data))
    return buf.getvalue()


def junk(n: int) -> dict[str, bytes]:
    return {f"tub/junk/{i}.bin": b"x" for i in range(n)}


@pytest.mark.parametrize(("name", "mode"), [("d.zip", None), ("d.tar", "w"), ("d.tgz", "w:gz")])
def test_members_are_counted_before_any_is_listed(admin, db, monkeypatch, name, mode):
    files = {**tub_members(3), **junk(60)}
    data = as_zip(files) if mode is None else as_tar(files, mode)
    monkeypatch.setattr(archive, "MAX_ARCHIVE_MEMBERS", 50)

    def never(*a, **k):
        raise AssertionError("the archive was listed before its members were counted")

    monkeypatch.setattr(zipfile.ZipFile, "_RealGetContents", never)  # reads the whole central directory
    monkeypatch.setattr(tarfile.TarFile, "getmembers", never)
    r = upload(admin, data, name)
    assert r.status_code == 413, r.text
    msg = r.json()["error"]["message"]
    assert msg.startswith(f"{name}: more than 50 members (") and "counted before unpacking" in msg, msg
    nothing_stored(db)


def test_members_the_drive_does_not_use_are_never_unpacked(tmp_path):
    files = {**tub_members(20), **junk(80), "tub/README.txt": b"notes"}
    (tmp_path / "up.tar").write_bytes(as_tar(files))
    src = open_archive(tmp_path / "up.tar", tmp_path / "src")
    imp = read_drive(src, tmp_path / "drive", ImportOptions(format="donkey"))
    assert len(imp.drive) == 20
    on_disk = sorted(
        p.relative_to(tmp_path / "src").as_posix() for p in (tmp_path / "src").rglob("*") if p.is_file()
    )
    assert on_disk == sorted(k for k in files if "junk" not in k and "README" not in k)


def test_an_archive_of_mostly_unused_members_is_refused_naming_the_limit(admin, db, tmp_path):
    files = {**tub_members(20), **junk(2000)}
    r = upload(admin, as_zip(files))
    assert r.status_code == 413, r.text
    assert r.json()["error"]["message"] == (
        "d.zip: 2000 of its 2022 files are not part of the drive (it uses 22); at most 100 + 4 per "
        "used file may be unused: upload the drive's own files"
    )
    nothing_stored(db)
    # and the junk was never written while finding out
    (tmp_path / "up.zip").write_bytes(as_zip(files))
    src = open_archive(tmp_path / "up.zip", tmp_path / "src")
    with pytest.raises(TooLarge):
        read_drive(src, tmp_path / "drive", ImportOptions(format="donkey"))
    assert not (tmp_path / "src/tub/junk").exists()


def test_a_udacity_log_with_its_side_cameras_imports(admin):
    """The side camera images a Udacity log names are unused (2 per frame): within bounds."""
    files: dict[str, bytes] = {}
    lines = []
    for i in range(6):
        stamp = f"2016_12_01_13_30_{10 + i:02d}_287"
        for cam in ("center", "left", "right"):
            files[f"IMG/{cam}_{stamp}.jpg"] = jpeg(i)
        lines.append(f"IMG/center_{stamp}.jpg, IMG/left_{stamp}.jpg, IMG/right_{stamp}.jpg,0.1,0.5,0,20")
    files["driving_log.csv"] = ("\n".join(lines) + "\n").encode()
    r = upload(admin, as_zip(files), fmt="udacity")
    assert r.status_code == 201, r.text
    assert r.json()["n_frames"] == 6


def test_a_gzipped_tar_imports_reading_members_in_any_order(admin):
    files = tub_members(12)
    # images first in reverse order, the catalog and manifest last: the reader asks in record order
    order = sorted(files, key=lambda k: ("images" not in k, -len(k), k), reverse=False)
    r = upload(admin, as_tar({k: files[k] for k in reversed(order)}, "w:gz"), "tub.tgz")
    assert r.status_code == 201, r.text
    assert r.json()["n_frames"] == 12
