"""``backseat drives import`` from the command line: the same validation as REST (one
pydantic model), messages naming the CLI's options, and clear errors, never a traceback."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from backend.cli.drives import app
from tests.backend.drive_helpers import core_drive, udacity_zip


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
        return CliRunner().invoke(app, ["import", *args])

    yield run
    get_engine().dispose()
    get_settings.cache_clear()
    get_engine.cache_clear()


def test_cli_import_and_error(cli, tmp_path):
    core_drive(12).save(tmp_path / "d")
    r = cli(str(tmp_path / "d"), "--project", "CLI")
    assert r.exit_code == 0, r.output
    assert "12 frames" in r.output
    (tmp_path / "bad.zip").write_bytes(udacity_zip(4, corrupt_row=1))
    r = cli(str(tmp_path / "bad.zip"), "--format", "udacity")
    assert r.exit_code == 1 and "row 2" in r.output


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (
            ["--steering-units", "furlongs"],
            "--steering-units: Input should be 'normalized', 'degrees' or 'radians'",
        ),
        (["--steering-sign", "0"], "--steering-sign: must be 1 or -1"),
        (["--steering-sign", "-5"], "--steering-sign: must be 1 or -1"),
        (["--fps", "-1"], "--fps: Input should be greater than or equal to 0"),
        (["--theta-max-deg", "120"], "--theta-max-deg: Input should be less than or equal to 90"),
        (["--format", "tesla"], "--format: Input should be 'backseat', 'udacity'"),
    ],
)
def test_cli_options_are_validated_like_rest(cli, tmp_path, args, says):
    (tmp_path / "d.zip").write_bytes(udacity_zip(4))
    r = cli(str(tmp_path / "d.zip"), "--format", "udacity", *args)
    assert r.exit_code == 2, r.output
    assert says in r.output and "body." not in r.output, r.output


def test_cli_refusals_name_cli_options(cli, tmp_path):
    core_drive(4).save(tmp_path / "d")
    r = cli(str(tmp_path / "d"), "--theta-max-deg", "30", "--fps", "5")
    assert r.exit_code == 2, r.output
    assert "--theta-max-deg: the core format records theta_max_deg" in r.output and "--fps: " in r.output
    (tmp_path / "u.zip").write_bytes(udacity_zip(4))
    r = cli(str(tmp_path / "u.zip"), "--format", "udacity", "--fps", "10")  # found while reading
    assert r.exit_code == 1 and "--fps: every image name carries its timestamp" in r.output, r.output
    assert "body." not in r.output


def test_cli_reads_a_non_utf8_csv_without_a_traceback(cli, tmp_path):
    (tmp_path / "driving_log.csv").write_bytes("IMG/caf\xe9.jpg,,,0.1,0,0,1\n".encode("latin-1"))
    r = cli(str(tmp_path / "driving_log.csv"), "--format", "udacity")
    assert r.exit_code == 1, r.output
    assert "driving_log.csv, row 1: not UTF-8 text" in r.output and "Traceback" not in r.output
    assert r.exception is None or isinstance(r.exception, SystemExit)


def test_cli_telemetry_only_is_explicit(cli, tmp_path):
    (tmp_path / "driving_log.csv").write_text("IMG/center_2016_12_01_13_30_10_287.jpg,,,0.1,0,0,1\n" * 1)
    r = cli(str(tmp_path / "driving_log.csv"), "--format", "udacity")
    assert r.exit_code == 1 and "1 of the 1 images it names are not in the upload" in r.output, r.output
    r = cli(str(tmp_path / "driving_log.csv"), "--format", "udacity", "--telemetry-only")
    assert r.exit_code == 0, r.output
