"""Frames and artifacts live behind fsspec: a local directory by default, any
S3-compatible store in production (``BACKSEAT_STORAGE_URL=s3://bucket/prefix``
plus ``BACKSEAT_STORAGE_OPTIONS='{"endpoint_url": ...}'``)."""

from __future__ import annotations

import posixpath
from dataclasses import dataclass
from pathlib import Path

import fsspec
from fsspec.core import url_to_fs

from backend.core.config import Settings


@dataclass
class Storage:
    fs: fsspec.AbstractFileSystem
    root: str

    @classmethod
    def from_settings(cls, settings: Settings) -> Storage:
        fs, root = url_to_fs(settings.storage_url, **settings.storage_options)
        if fs.protocol in ("file", ("file", "local")) or "file" in fs.protocol:
            fs.makedirs(root, exist_ok=True)
        return cls(fs=fs, root=root.rstrip("/"))

    def path(self, key: str) -> str:
        clean = posixpath.normpath("/" + key).lstrip("/")  # no escaping the root with ../
        return f"{self.root}/{clean}"

    def write_bytes(self, key: str, data: bytes) -> None:
        path = self.path(key)
        parent = posixpath.dirname(path)
        if parent:
            self.fs.makedirs(parent, exist_ok=True)
        with self.fs.open(path, "wb") as fh:
            fh.write(data)

    def read_bytes(self, key: str) -> bytes:
        with self.fs.open(self.path(key), "rb") as fh:
            data: bytes = fh.read()
        return data

    def exists(self, key: str) -> bool:
        return bool(self.fs.exists(self.path(key)))

    def delete(self, key: str) -> None:
        self.fs.rm(self.path(key), recursive=True)

    def is_local(self) -> bool:
        proto = self.fs.protocol if isinstance(self.fs.protocol, str) else self.fs.protocol[0]
        return proto in ("file", "local")

    def local_dir(self, prefix: str, cache_dir: Path) -> Path:
        """A local directory holding ``prefix``: the storage folder itself when storage is
        local, else a copy downloaded once into ``cache_dir`` (workers read drives this way)."""
        if self.is_local():
            return Path(self.path(prefix))
        target = cache_dir / prefix.strip("/")
        done = target / ".complete"
        if not done.exists():
            target.mkdir(parents=True, exist_ok=True)
            self.fs.get(self.path(prefix).rstrip("/") + "/", str(target) + "/", recursive=True)
            done.touch()
        return target

    def put_dir(self, local: Path, prefix: str) -> None:
        """Upload a local directory tree under ``prefix``."""
        for file in sorted(p for p in local.rglob("*") if p.is_file()):
            self.write_bytes(f"{prefix.strip('/')}/{file.relative_to(local).as_posix()}", file.read_bytes())

    def probe(self) -> str:
        """Round-trip a small object; raises if storage is unusable."""
        self.write_bytes(".health/probe", b"ok")
        if self.read_bytes(".health/probe") != b"ok":
            raise OSError("storage returned different bytes than written")
        return self.settings_label()

    def settings_label(self) -> str:
        proto = self.fs.protocol if isinstance(self.fs.protocol, str) else self.fs.protocol[0]
        return f"{proto}://{self.root}"
