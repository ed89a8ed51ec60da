import pytest
from pydantic import ValidationError

from backend.core.config import Settings


def test_placeholder_secret_is_refused_in_production(tmp_path):
    with pytest.raises(ValidationError, match="SECRET_KEY"):
        Settings(env="production", data_dir=tmp_path)
    assert Settings(env="production", data_dir=tmp_path, secret_key="x" * 40).env == "production"


def test_embedded_defaults_live_under_the_data_dir(tmp_path):
    s = Settings(data_dir=tmp_path)
    assert s.database_url == f"sqlite:///{tmp_path.resolve() / 'backseat.sqlite'}"
    assert s.broker_url == "filesystem://"
    assert s.storage_url.startswith(str(tmp_path.resolve()))


def test_settings_come_from_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("BACKSEAT_THETA_MAX_DEG", "35")
    monkeypatch.setenv("BACKSEAT_DATA_DIR", str(tmp_path))
    assert Settings().theta_max_deg == 35
    monkeypatch.setenv("BACKSEAT_THETA_MAX_DEG", "-1")
    with pytest.raises(ValidationError, match="theta_max_deg"):
        Settings()
