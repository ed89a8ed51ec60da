"""docker-compose.yml is valid Compose and wires production the way the README says.
There is no Docker engine here, so the file is parsed by a Compose-spec parser."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def compose() -> dict:
    return yaml.safe_load((ROOT / "docker-compose.yml").read_text())


def test_compose_file_passes_the_compose_spec_parser(compose):
    compose_spec = pytest.importorskip("compose_spec")
    # YAML merge keys (<<) are resolved by the YAML loader, as docker compose does.
    parsed = compose_spec.PyCompose.from_json(json.dumps(compose))
    assert {"api", "worker-train", "worker-eval", "postgres", "redis", "minio", "proxy"} <= set(
        parsed.service_names()
    )


def test_every_long_running_service_has_a_healthcheck(compose):
    for name, svc in compose["services"].items():
        if svc.get("restart") != "no":
            assert "healthcheck" in svc or name == "proxy", f"{name} has no healthcheck"


def test_api_migrates_before_serving_and_waits_for_its_dependencies(compose):
    api = compose["services"]["api"]
    assert "backseat db upgrade &&" in " ".join(api["command"])
    assert {"postgres", "redis", "minio"} <= set(api["depends_on"])


def test_secrets_are_required_not_defaulted(compose):
    env = compose["services"]["api"]["environment"]
    assert env["BACKSEAT_SECRET_KEY"].startswith("${BACKSEAT_SECRET_KEY:?")
    assert env["BACKSEAT_ENV"] == "production"
    assert env["BACKSEAT_BROKER_URL"].startswith("redis://")
    assert int(env["BACKSEAT_BROKER_VISIBILITY_TIMEOUT_S"]) >= 12 * 3600


def test_the_gpu_profile_adds_a_train_worker_on_every_gpu(compose):
    services = compose["services"]
    gpu = services["worker-train-gpu"]
    assert gpu["profiles"] == ["gpu"] and "profiles" not in services["worker-train"]
    devices = gpu["deploy"]["resources"]["reservations"]["devices"]
    assert any("gpu" in d["capabilities"] and d["count"] == "all" for d in devices)
    assert "shm_size" in gpu  # NCCL ranks need more shared memory than Docker's default
    for name in ("worker-train", "worker-train-gpu"):
        command = services[name]["command"]
        assert command[command.index("-Q") + 1] == "train"


def test_proxy_terminates_tls_in_front_of_the_api(compose):
    proxy = compose["services"]["proxy"]
    assert "443:443" in proxy["ports"]
    assert "reverse_proxy api:8000" in (ROOT / "deploy" / "Caddyfile").read_text()
