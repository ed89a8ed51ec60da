"""The two wheels of this checkout: the core's (``pip install .``) holds ``backseat/`` alone, and
the service's, backseat-server (``server/pyproject.toml``), holds ``backend/`` and ``worker/``
and adds the server's commands to the ``backseat`` CLI through its entry point.

Both are built offline from a copy of the sources (``pip wheel --no-build-isolation`` with this
venv's setuptools), so the checkout gets no ``build/`` or egg-info from the test."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
import tomllib
import zipfile
from pathlib import Path

import pytest

from tests.conftest import ROOT


def _pyproject(path: str) -> dict:
    return tomllib.loads((ROOT / path).read_text())["project"]


CORE, SERVER = _pyproject("pyproject.toml"), _pyproject("server/pyproject.toml")


@pytest.fixture(scope="module")
def wheels(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("wheels")
    src, out = tmp / "src", tmp / "out"
    skip = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "build")
    for package in ("backseat", "backend", "worker"):
        shutil.copytree(ROOT / package, src / package, ignore=skip)
    for name in ("pyproject.toml", "README.md", "server/pyproject.toml"):
        (src / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / name, src / name)
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--disable-pip-version-check", "--no-deps"]
        + ["--no-build-isolation", "--no-index", "--wheel-dir", str(out), str(src), str(src / "server")],
        check=True,
        capture_output=True,
        timeout=180,
    )
    return {"core": out / f"backseat-{CORE['version']}-py3-none-any.whl"} | {
        "server": out / f"backseat_server-{SERVER['version']}-py3-none-any.whl"
    }


def _top_level(wheel: Path) -> set[str]:
    return {name.split("/")[0] for name in zipfile.ZipFile(wheel).namelist()}


def _sources(*packages: str) -> set[str]:
    return {
        p.relative_to(ROOT).as_posix()
        for package in packages
        for p in (ROOT / package).rglob("*.py")
        if "__pycache__" not in p.parts
    }


def test_the_core_wheel_holds_backseat_alone(wheels: dict[str, Path]) -> None:
    assert _top_level(wheels["core"]) == {"backseat", f"backseat-{CORE['version']}.dist-info"}
    names = set(zipfile.ZipFile(wheels["core"]).namelist())
    assert _sources("backseat") <= names
    # `pip install 'backseat[server]'` brings the service with it
    metadata = zipfile.ZipFile(wheels["core"]).read(f"backseat-{CORE['version']}.dist-info/METADATA")
    assert f'Requires-Dist: backseat-server=={SERVER["version"]}; extra == "server"' in metadata.decode()


def test_the_server_wheel_holds_backend_and_worker_and_their_entry_point(wheels: dict[str, Path]) -> None:
    dist_info = f"backseat_server-{SERVER['version']}.dist-info"
    assert _top_level(wheels["server"]) == {"backend", "worker", dist_info}
    wheel = zipfile.ZipFile(wheels["server"])
    assert _sources("backend", "worker") <= set(wheel.namelist())
    entry_points = wheel.read(f"{dist_info}/entry_points.txt").decode()
    assert "[backseat.commands]\nserver = backend.cli:register" in entry_points


INSTALLED = textwrap.dedent(
    """
    import json, sys
    from importlib.metadata import distribution
    from typer.testing import CliRunner

    import backend, backseat
    from backseat.cli import app

    result = CliRunner().invoke(app, ["serve", "--help"], prog_name="backseat")
    print(json.dumps({
        "files": [backseat.__file__, backend.__file__],
        "server_dist": str(distribution("backseat-server").locate_file("")),
        "exit": result.exit_code,
        "help": result.output,
    }))
    """
)


def test_the_installed_wheels_give_backseat_serve(wheels: dict[str, Path], tmp_path: Path) -> None:
    # Unpacked side by side (all a pure wheel's install is, bar the scripts) and found first on
    # PYTHONPATH, ahead of this venv's editable installs; their dependencies come from the venv.
    site = tmp_path / "site"
    for wheel in wheels.values():
        zipfile.ZipFile(wheel).extractall(site)
    env = {**os.environ, "PYTHONPATH": str(site)}
    proc = subprocess.run(
        [sys.executable, "-c", INSTALLED], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert all(Path(f).is_relative_to(site) for f in out["files"]), out["files"]
    assert Path(out["server_dist"]) == site
    assert out["exit"] == 0 and "Usage: backseat serve" in out["help"], out["help"]


def test_the_two_distributions_share_one_version() -> None:
    from backseat import __version__

    pin = f"backseat[server]=={CORE['version']}"
    assert CORE["version"] == SERVER["version"] == __version__ and SERVER["dependencies"] == [pin]
    assert f"backseat-server=={SERVER['version']}" in CORE["optional-dependencies"]["server"]
