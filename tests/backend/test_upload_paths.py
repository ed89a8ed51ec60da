"""Every path a drive names is confined to the upload, in every format, over REST and the
CLI: absolute paths, ``..``, URL-encoded names and symlinks. A path outside the upload is a
422 naming the record and field, and the answer is the same whether the outside file
exists or not (no oracle for the server's files); nothing is stored, and no stored frame
is a copy of an outside file."""

from __future__ import annotations

import io
import json
import os
import zipfile
from pathlib import Path

import pytest
from sqlalchemy import func, select
from typer.testing import CliRunner

from backend.cli.drives import app as drives_cli
from backend.models import Drive
from backseat.formats import FORMATS
from tests.backend.drive_helpers import core_drive, jpeg, video_files

OUTSIDE = "outside must not be read"
UP = "../" * 24  # from any scratch folder up to /


def secret_jpeg(tmp_path: Path) -> Path:
    """A real image outside every upload: a frame equal to it would be a leak."""
    p = tmp_path / "secret" / "secret.jpg"
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_bytes(jpeg(99))
    return p


def hostile_names(secret: Path) -> dict[str, tuple[str, str]]:
    """kind -> (name of the existing outside file, the same kind of name for a missing one)."""
    gone = secret.with_name("gone.jpg")
    return {
        "absolute": (str(secret), str(gone)),
        "dotdot": (UP + str(secret).lstrip("/"), UP + str(gone).lstrip("/")),
    }


def donkey_tub(image_names: list[str], catalog_names: list[str] | None = None) -> dict[str, bytes]:
    recs = [
        json.dumps({"_index": i, "_timestamp_ms": 1000 + 50 * i, "cam/image_array": n, "user/angle": 0.1})
        for i, n in enumerate(image_names)
    ]
    files = {f"tub/images/{i}.jpg": jpeg(i) for i in range(len(image_names))}
    files["tub/catalog_0.catalog"] = ("\n".join(recs) + "\n").encode()
    files["tub/manifest.json"] = json.dumps(
        {"paths": catalog_names or ["catalog_0.catalog"], "deleted_indexes": []}
    ).encode()
    return files


def zipped(files: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, data in files.items():
            zf.writestr(name, data)
    return buf.getvalue()


def upload(c, data: bytes | list[tuple[str, bytes]], fmt: str, filename: str = "d.zip", **form):
    files = [("file", (filename, data))] if isinstance(data, bytes) else [("file", f) for f in data]
    return c.post(f"/api/projects/{c.project_id}/drives", files=files, data={"format": fmt, **form})


def assert_refused_inside(r, *, file: str, row: int | None, field: str) -> str:
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert err["code"] == "invalid_drive", err
    where = ", ".join(p for p in (file, f"row {row}" if row else "", f"field {field!r}") if p)
    assert err["message"].startswith(where), err["message"]
    assert "not a path inside the upload" in err["message"], err["message"]
    return err["message"]


def assert_nothing_stored(db, settings, secret: Path) -> None:
    assert db.scalar(select(func.count()).select_from(Drive)) == 0
    store = Path(settings.storage_url)
    assert not any(p.is_file() for p in store.rglob("*") if ".health" not in p.parts)


def same_answer(a: str, b: str, secret: Path) -> None:
    """The answers for an existing and a missing outside file differ only in the name."""
    assert a.replace(secret.name, "X") == b.replace("gone.jpg", "X")


@pytest.mark.parametrize("kind", ["absolute", "dotdot"])
def test_donkey_image_paths_stay_in_the_upload(admin, db, settings, tmp_path, kind):
    secret = secret_jpeg(tmp_path)
    there, gone = hostile_names(secret)[kind]
    answers = []
    for name in (there, gone):
        r = upload(admin, zipped(donkey_tub(["0.jpg", name, "2.jpg"])), "donkey")
        answers.append(assert_refused_inside(r, file="tub/catalog_0.catalog", row=2, field="cam/image_array"))
    same_answer(*answers, secret)
    assert_nothing_stored(db, settings, secret)


def test_donkey_catalog_paths_stay_in_the_upload(admin, db, settings, tmp_path):
    secret = secret_jpeg(tmp_path)
    (secret.parent / "c.catalog").write_text(
        json.dumps({"_index": 0, "cam/image_array": "0.jpg", "user/angle": 0})
    )
    for name in (str(secret.parent / "c.catalog"), UP + str(secret.parent / "c.catalog").lstrip("/")):
        r = upload(admin, zipped(donkey_tub(["0.jpg"], catalog_names=[name])), "donkey")
        assert_refused_inside(r, file="tub/manifest.json", row=None, field="paths[0]")
    assert_nothing_stored(db, settings, secret)


def test_url_encoded_names_are_names_not_paths(admin, db, settings, tmp_path):
    """``..%2F`` is not decoded: it names a file inside the upload, which is not there."""
    secret = secret_jpeg(tmp_path)
    name = "..%2F" * 24 + str(secret).lstrip("/").replace("/", "%2F")
    r = upload(admin, zipped(donkey_tub(["0.jpg", name])), "donkey")
    assert r.status_code == 422, r.text
    msg = r.json()["error"]["message"]
    assert (
        msg.startswith("tub/catalog_0.catalog, row 2, field 'cam/image_array'") and "not in the upload" in msg
    )
    assert_nothing_stored(db, settings, secret)


@pytest.mark.parametrize("kind", ["absolute", "dotdot"])
def test_udacity_uses_only_the_image_name_under_IMG(admin, db, settings, tmp_path, kind):
    """The recorder writes the recording machine's absolute paths: only the file name
    counts, looked up in the upload's IMG/; the outside file is never opened."""
    secret = secret_jpeg(tmp_path)
    there, _ = hostile_names(secret)[kind]
    log = f"IMG/center_2016_12_01_13_30_10_287.jpg,,,0.1,0,0,1\n{there},,,0.1,0,0,1\n"
    data = zipped({"driving_log.csv": log.encode(), "IMG/center_2016_12_01_13_30_10_287.jpg": jpeg(1)})
    r = upload(admin, data, "udacity")
    assert r.status_code == 422, r.text
    msg = r.json()["error"]["message"]
    assert msg.startswith("driving_log.csv, row 2, field 'center'") and "IMG/secret.jpg" in msg, msg
    assert str(secret.parent) not in msg
    assert_nothing_stored(db, settings, secret)


@pytest.mark.parametrize("name", ["/etc/passwd", "../../x.csv", "IMG/../../x.jpg", "a/./../../b.csv"])
def test_multipart_file_names_stay_in_the_upload(admin, db, settings, tmp_path, name):
    video, tel = video_files(tmp_path, n=4)
    r = upload(admin, [("drive.avi", video), (name, tel)], "video")
    assert r.status_code == 422, r.text
    assert r.json()["error"]["details"][0]["field"] == "file"
    assert_nothing_stored(db, settings, tmp_path)


def test_multipart_uploads_keep_their_relative_paths(admin):
    """driving_log.csv and its IMG/ files as separate parts: the images are found."""
    names = [f"center_2016_12_01_13_30_{10 + i}_287.jpg" for i in range(3)]
    log = "".join(f"IMG/{n},,,0.1,0,0,1\n" for n in names).encode()
    parts = [("driving_log.csv", log), *((f"IMG/{n}", jpeg(i)) for i, n in enumerate(names))]
    r = upload(admin, parts, "udacity")
    assert r.status_code == 201, r.text
    assert r.json()["has_images"] and r.json()["n_frames"] == 3


# ---------------------------------------------------------------- the CLI: folders with links


@pytest.fixture
def cli(settings, monkeypatch):
    monkeypatch.setenv("BACKSEAT_DATABASE_URL", settings.database_url)
    monkeypatch.setenv("BACKSEAT_STORAGE_URL", settings.storage_url)
    monkeypatch.setenv("BACKSEAT_DATA_DIR", str(settings.data_dir))
    from backend.core.config import get_settings
    from backend.db import get_engine

    get_settings.cache_clear()
    get_engine.cache_clear()

    def run(*args: str):
        return CliRunner().invoke(drives_cli, ["import", *args])

    yield run
    get_engine().dispose()
    get_settings.cache_clear()
    get_engine.cache_clear()


def write_tree(root: Path, files: dict[str, bytes]) -> Path:
    for name, data in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_bytes(data)
    return root


def linked_sources(tmp: Path, secret: Path) -> dict[str, tuple[Path, str]]:
    """format -> (a folder whose one file is a link to ``secret``-like outside data, the
    name the refusal must give)."""
    out: dict[str, tuple[Path, str]] = {}
    tub = write_tree(tmp / "donkey", donkey_tub(["0.jpg", "1.jpg"]))
    (tub / "tub/images/1.jpg").unlink()
    os.symlink(secret, tub / "tub/images/1.jpg")
    out["donkey"] = (tub, "tub/catalog_0.catalog, row 2, field 'cam/image_array'")
    names = [f"center_2016_12_01_13_30_{10 + i}_287.jpg" for i in range(2)]
    uda = write_tree(
        tmp / "udacity",
        {
            "driving_log.csv": "".join(f"IMG/{n},,,0.1,0,0,1\n" for n in names).encode(),
            f"IMG/{names[0]}": jpeg(0),
        },
    )
    os.symlink(secret, uda / "IMG" / names[1])
    out["udacity"] = (uda, "driving_log.csv, row 2, field 'center'")
    core = tmp / "backseat"
    core_drive(3).save(core)
    (core / "frames/000001.jpg").unlink()
    os.symlink(secret, core / "frames/000001.jpg")
    out["backseat"] = (core, "frames/000001.jpg, row 3, field 'image'")
    vid = tmp / "video"
    vid.mkdir()
    video, tel = video_files(tmp, n=3)
    (vid / "telemetry.csv").write_bytes(tel)
    (tmp / "outside.avi").write_bytes(video)
    os.symlink(tmp / "outside.avi", vid / "drive.avi")
    out["video"] = (vid, "drive.avi")
    au = tmp / "authors"
    au.mkdir()
    from tests.backend.drive_helpers import authors_csv

    (tmp / "outside.csv").write_bytes(authors_csv(4))
    os.symlink(tmp / "outside.csv", au / "swerve_left.csv")
    out["authors"] = (au, "swerve_left.csv")
    return out


def test_every_format_refuses_links_out_of_the_folder_in_the_cli(cli, db, settings, tmp_path):
    secret = secret_jpeg(tmp_path / "elsewhere")
    sources = linked_sources(tmp_path, secret)
    assert set(sources) == set(FORMATS), "a new format needs its linked-path case here"
    for fmt, (folder, where) in sources.items():
        r = cli(str(folder), "--format", fmt, "--project", "P")
        assert r.exit_code == 1, (fmt, r.output)
        assert where in r.output and "not a path inside the upload" in r.output, (fmt, r.output)
        assert str(tmp_path) not in r.output.replace(str(folder), ""), (fmt, r.output)
    assert_nothing_stored(db, settings, secret)


def test_the_cli_refuses_absolute_and_parent_paths_in_a_tub(cli, db, settings, tmp_path):
    secret = secret_jpeg(tmp_path / "elsewhere")
    for kind, (there, _) in hostile_names(secret).items():
        tub = write_tree(tmp_path / kind, donkey_tub(["0.jpg", there]))
        r = cli(str(tub), "--format", "donkey", "--project", "P")
        assert r.exit_code == 1, r.output
        assert "tub/catalog_0.catalog, row 2, field 'cam/image_array'" in r.output, r.output
        assert "not a path inside the upload" in r.output
    assert_nothing_stored(db, settings, secret)


def _member_zip(member: str, *, link: str | None = None) -> bytes:
    import stat

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        info = zipfile.ZipInfo(member)
        if link is not None:
            info.external_attr = (stat.S_IFLNK | 0o777) << 16
        zf.writestr(info, link if link is not None else "x")
    return buf.getvalue()


@pytest.mark.parametrize("fmt", sorted(FORMATS))
def test_archive_members_stay_in_the_upload_in_every_format(admin, db, settings, tmp_path, fmt):
    secret = secret_jpeg(tmp_path)
    for member in (str(secret), UP + "x.jpg", "a/../../x.jpg"):
        r = upload(admin, _member_zip(member), fmt)
        assert r.status_code == 400 and "escapes the archive folder" in r.json()["error"]["message"], (
            member,
            r.text,
        )
    r = upload(admin, _member_zip("IMG/x.jpg", link=str(secret)), fmt)
    assert r.status_code == 400 and "links are not allowed" in r.json()["error"]["message"], r.text
    # an encoded name is a name: unpacked inside the upload as is, and the import goes on
    r = upload(admin, _member_zip("..%2F..%2Fx.jpg"), fmt)
    assert 400 <= r.status_code < 500 and "escapes" not in r.text, r.text
    assert_nothing_stored(db, settings, secret)
