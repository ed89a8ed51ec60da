"""``backseat drives import`` from the command line."""

from __future__ import annotations

from typer.testing import CliRunner

from backseat.commands.drives import app
from tests.backend.drive_helpers import core_drive, udacity_zip


def test_cli_import_and_error(settings, tmp_path, monkeypatch):
    monkeypatch.setenv("BACKSEAT_DATABASE_URL", settings.database_url)
    monkeypatch.setenv("BACKSEAT_STORAGE_URL", settings.storage_url)
    monkeypatch.setenv("BACKSEAT_DATA_DIR", str(settings.data_dir))
    from backend.core.config import get_settings
    from backend.db import get_engine

    get_settings.cache_clear()
    get_engine.cache_clear()
    try:
        core_drive(12).save(tmp_path / "d")
        r = CliRunner().invoke(app, ["import", str(tmp_path / "d"), "--project", "CLI"])
        assert r.exit_code == 0, r.output
        assert "12 frames" in r.output
        (tmp_path / "bad.zip").write_bytes(udacity_zip(4, corrupt_row=1))
        r = CliRunner().invoke(app, ["import", str(tmp_path / "bad.zip"), "--format", "udacity"])
        assert r.exit_code == 1 and "row 2" in r.output
    finally:
        get_engine().dispose()
        get_settings.cache_clear()
        get_engine.cache_clear()
