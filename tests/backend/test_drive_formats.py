"""The format registry (backseat/formats) is the one list of formats and options: the API
serves it, the REST form and the CLI validate against it, the upload form is built from
it, and nothing else lists them. A format or option added in one place only fails here
(or in the per-format tests: test_import_properties, test_upload_paths)."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import typer

from backend.cli.drives import app as drives_cli
from backend.cli.drives import cli_name
from backend.importers.registry import served
from backseat.formats import FORMAT_NAMES, FORMATS, OPTION_NAMES
from tests.conftest import ROOT

SAMPLE = ROOT / "frontend/src/components/Drives/driveFormats.sample.json"


def test_the_api_serves_the_registry(admin, client):
    r = admin.get("/api/drive-formats")
    assert r.status_code == 200
    body = r.json()
    assert [f["name"] for f in body["items"]] == list(FORMAT_NAMES)
    assert [o["name"] for o in body["options"]] == list(OPTION_NAMES)
    for f in body["items"]:
        assert f["refuses"] == dict(FORMATS[f["name"]].refuses)
        assert set(f["refuses"]) | set(f["notes"]) <= set(OPTION_NAMES), f["name"]
    assert client.get("/api/drive-formats").status_code == 401


def test_the_frontends_sample_is_what_the_server_serves():
    """The upload form's tests run on this copy: regenerate it when the registry changes."""
    assert json.loads(SAMPLE.read_text()) == served().model_dump(mode="json"), (
        "frontend/src/components/Drives/driveFormats.sample.json is stale: regenerate it from "
        "backend.importers.registry.served()"
    )


def test_the_rest_form_is_the_registry(app):
    doc = app.openapi()
    form = doc["components"]["schemas"]["DriveImportForm"]
    assert form["properties"]["format"]["enum"] == list(FORMAT_NAMES)
    assert set(form["properties"]) == {"format", "name", *OPTION_NAMES}
    assert "/api/drive-formats" in doc["paths"]


def test_the_cli_options_are_the_registry():
    cmd = typer.main.get_command(drives_cli)
    opts = {o for p in cmd.commands["import"].params for o in p.opts if o.startswith("--")}  # type: ignore[attr-defined]
    assert {cli_name(n) for n in OPTION_NAMES} | {"--format", "--name", "--project"} <= opts
    assert opts - {"--help"} == {cli_name(n) for n in OPTION_NAMES} | {"--format", "--name", "--project"}


def test_no_other_module_lists_formats_or_options():
    readers = [
        ROOT / "backend/api/routes/drives.py",
        ROOT / "backend/services/drives.py",
        ROOT / "backend/cli/drives.py",
        *(p for p in (ROOT / "backend/importers").glob("*.py")),
        *(p for p in (ROOT / "frontend/src/lib/drives").glob("*.ts*") if ".test." not in p.name),
        *(p for p in (ROOT / "frontend/src/components/Drives").glob("*.ts*") if ".test." not in p.name),
    ]
    names = "|".join(FORMAT_NAMES)
    for path in readers:
        text = path.read_text()
        hits = re.findall(rf"""["'`]({names})["'`]""", text)
        assert not hits, f"{path.relative_to(ROOT)} names formats {hits}: read the registry instead"
        if path.parts[-2] in ("drives", "Drives") and path.suffix in (".ts", ".tsx"):
            opts = re.findall(rf"""["'`]({"|".join(OPTION_NAMES)})["'`]""", text)
            assert not opts, f"{path.relative_to(ROOT)} names options {opts}: read the registry instead"
        assert "driveFormats.sample.json" not in text, f"{path.relative_to(ROOT)}: the sample is for tests"


def test_the_core_reads_drives_without_the_web_stack_and_knows_no_http():
    code = (
        "import sys, backseat.formats, backseat.formats.paths\n"
        "web = ('fastapi', 'sqlalchemy', 'celery', 'starlette', 'pydantic')\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in web]\n"
        "print(bad)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]", out.stdout
    for p in (ROOT / "backseat/formats").glob("*.py"):
        text = p.read_text()
        assert "body." not in text and "status" not in text, (
            f"{p.name}: HTTP statuses and form fields belong to the server"
        )
