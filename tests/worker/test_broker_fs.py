"""The embedded filesystem broker never shows a reader a message before it is whole.

Kombu's own filesystem transport creates the message file, then writes it, and its readers
take any message file without the writer's lock: a reader in between read an empty message,
its worker stopped with a JSONDecodeError and the task was lost (seen in CI under load)."""

from __future__ import annotations

import os
from pathlib import Path
from queue import Empty
from typing import Any

import pytest
from kombu import Connection
from kombu.transport import filesystem

from backend import broker_fs
from backend.core.config import Settings
from backend.queue import broker_options, make_celery


def _channel(tmp_path: Path, transport: Any) -> Any:
    settings = Settings(env="test", data_dir=tmp_path / "var", database_url="sqlite://")
    conn = Connection("filesystem://", transport=transport, transport_options=broker_options(settings))
    return conn.channel()


def test_a_reader_during_a_write_finds_nothing_then_the_whole_message(tmp_path, monkeypatch):
    channel = _channel(tmp_path, broker_fs.Transport)
    seen_mid_write: list[str] = []
    real_replace = os.replace

    def replace_after_a_read(src: str, dst: str) -> None:
        try:  # another process's worker polls the folder while this message is being written
            seen_mid_write.append(repr(channel._get("eval")))
        except Empty:
            seen_mid_write.append("empty")
        real_replace(src, dst)

    monkeypatch.setattr(broker_fs.os, "replace", replace_after_a_read)
    channel._put("eval", {"body": "x" * 10_000, "n": 1})
    assert seen_mid_write == ["empty"]
    assert channel._get("eval") == {"body": "x" * 10_000, "n": 1}
    with pytest.raises(Empty):
        channel._get("eval")
    assert not [p for p in Path(channel.data_folder_in).iterdir()], "no partial file left behind"


def test_kombus_own_transport_hands_a_reader_a_half_written_message(tmp_path, monkeypatch):
    """Why broker_fs exists: the same reader, timed the same way, against kombu's transport."""
    channel = _channel(tmp_path, filesystem.Transport)
    real_dumps = filesystem.dumps
    errors: list[str] = []

    def dumps_after_a_read(payload: Any) -> str:  # kombu has created the file, not yet written it
        try:
            channel._get("eval")
        except ValueError as exc:  # json.JSONDecodeError
            errors.append(type(exc).__name__)
        return real_dumps(payload)

    monkeypatch.setattr(filesystem, "dumps", dumps_after_a_read)
    channel._put("eval", {"n": 1})
    assert errors == ["JSONDecodeError"]


def test_celery_uses_it_for_filesystem_urls_only(tmp_path):
    fs = Settings(env="test", data_dir=tmp_path / "var", database_url="sqlite://")
    with make_celery(fs).connection_for_write() as conn:
        assert isinstance(conn.transport, broker_fs.Transport)
    redis = Settings(
        env="test", data_dir=tmp_path / "var", database_url="sqlite://", broker_url="redis://127.0.0.1:6379/9"
    )
    assert make_celery(redis).conf.broker_transport is None
