"""Storage through fsspec: local by default, S3-compatible in production (tested against
moto's real S3 HTTP server, since there is no cloud here)."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from backend.core.config import Settings
from backend.storage import Storage
from tests.conftest import free_port


def _exercise(storage: Storage) -> None:
    storage.write_bytes("drives/1/frames/000000.jpg", b"\xff\xd8jpeg")
    assert storage.read_bytes("drives/1/frames/000000.jpg") == b"\xff\xd8jpeg"
    assert storage.exists("drives/1/frames/000000.jpg")
    # Keys cannot climb out of the storage root.
    assert storage.path("../../etc/passwd") == f"{storage.root}/etc/passwd"
    assert storage.probe()


def test_local_storage(tmp_path):
    storage = Storage.from_settings(Settings(data_dir=tmp_path, storage_url=str(tmp_path / "store")))
    _exercise(storage)
    assert (tmp_path / "store" / "drives" / "1" / "frames" / "000000.jpg").read_bytes() == b"\xff\xd8jpeg"


@pytest.fixture
def s3_endpoint():
    pytest.importorskip("moto")
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "moto.server", "-p", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    url = f"http://127.0.0.1:{port}"
    import urllib.request

    for _ in range(100):
        try:
            urllib.request.urlopen(url, timeout=0.5)
            break
        except Exception:
            time.sleep(0.1)
    yield url
    proc.terminate()
    proc.wait(10)


def test_s3_storage(tmp_path, s3_endpoint, monkeypatch):
    import boto3

    monkeypatch.setenv("AWS_ACCESS_KEY_ID", "test")
    monkeypatch.setenv("AWS_SECRET_ACCESS_KEY", "test")
    monkeypatch.setenv("AWS_DEFAULT_REGION", "us-east-1")
    boto3.client("s3", endpoint_url=s3_endpoint).create_bucket(Bucket="backseat")
    settings = Settings(
        data_dir=tmp_path,
        storage_url="s3://backseat/prod",
        storage_options={"endpoint_url": s3_endpoint},
    )
    storage = Storage.from_settings(settings)
    _exercise(storage)
    keys = boto3.client("s3", endpoint_url=s3_endpoint).list_objects_v2(Bucket="backseat")["Contents"]
    assert "prod/drives/1/frames/000000.jpg" in {k["Key"] for k in keys}


def test_directories_round_trip_through_s3_into_a_local_cache(tmp_path, s3_endpoint, monkeypatch):
    import boto3

    monkeypatch.setenv("AWS_ACCESS_KEY_ID", "test")
    monkeypatch.setenv("AWS_SECRET_ACCESS_KEY", "test")
    monkeypatch.setenv("AWS_DEFAULT_REGION", "us-east-1")
    boto3.client("s3", endpoint_url=s3_endpoint).create_bucket(Bucket="backseat")
    storage = Storage.from_settings(
        Settings(
            data_dir=tmp_path, storage_url="s3://backseat/p", storage_options={"endpoint_url": s3_endpoint}
        )
    )
    src = tmp_path / "drive"
    (src / "frames").mkdir(parents=True)
    (src / "drive.json").write_text("{}")
    (src / "frames" / "000000.jpg").write_bytes(b"jpg")
    storage.put_dir(src, "drives/7")
    local = storage.local_dir("drives/7", tmp_path / "cache")
    assert (local / "frames" / "000000.jpg").read_bytes() == b"jpg"
    assert (local / "drive.json").read_text() == "{}"
