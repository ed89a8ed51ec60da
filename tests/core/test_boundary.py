"""The core boundary: ``backseat/`` imports no web, database or queue package, and
``pip install .`` (no ``server`` extra) is enough to import every core module, run the CLI
and train.

Installing into a fresh venv for each run would take minutes, so the runtime check imports
the core in a subprocess whose import system refuses the server's packages, as if they were
not installed (a ``sys.meta_path`` finder raising ``ModuleNotFoundError``)."""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

from tests.conftest import ROOT

SERVER_PACKAGES = frozenset(
    {
        # web
        "fastapi",
        "starlette",
        "uvicorn",
        "multipart",
        "python_multipart",
        "itsdangerous",
        "argon2",
        "httpx",
        # database
        "sqlalchemy",
        "alembic",
        "psycopg",
        "psycopg2",
        "pydantic_settings",
        # queue
        "celery",
        "kombu",
        "billiard",
        "redis",
        # the service's storage and export
        "fsspec",
        "s3fs",
        "pyarrow",
        # the service and the workers themselves
        "backend",
        "worker",
    }
)
"""Top-level packages the core must never import."""

MOVING_TO_BACKEND: dict[str, str] = {}
"""Core files that still import the server, each with why; the list only shrinks."""


def _imports(tree: ast.AST) -> list[tuple[int, str]]:
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
    return found


def test_the_core_imports_no_web_database_or_queue_package() -> None:
    offenders = []
    for path in sorted((ROOT / "backseat").rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel in MOVING_TO_BACKEND:
            continue
        for line, module in _imports(ast.parse(path.read_text())):
            if module.split(".")[0] in SERVER_PACKAGES:
                offenders.append(f"{rel}:{line} imports {module}")
    assert not offenders, "the core (backseat/) must install and run without backseat[server]:\n" + "\n".join(
        offenders
    )
    gone = [rel for rel in MOVING_TO_BACKEND if not (ROOT / rel).is_file()]
    assert not gone, f"{gone} moved: take them off MOVING_TO_BACKEND"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _core_imports(tree: ast.Module, known: set[str]) -> set[str]:
    """Core modules this one imports, at the top or inside a function (a lazy import only
    hides a cycle), but not under ``if TYPE_CHECKING``; ``from a import b`` is ``a.b`` when
    that is a module."""
    out: set[str] = set()

    class Visitor(ast.NodeVisitor):
        def visit_If(self, node: ast.If) -> None:
            if isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
                for stmt in node.orelse:
                    self.visit(stmt)
            else:
                self.generic_visit(node)

        def visit_Import(self, node: ast.Import) -> None:
            out.update(a.name for a in node.names if a.name in known)

        def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
            if node.level == 0 and node.module in known:
                for a in node.names:
                    sub = f"{node.module}.{a.name}"
                    out.add(sub if sub in known else node.module)

    Visitor().visit(tree)
    return out


def test_core_modules_import_each_other_without_a_cycle() -> None:
    paths = {_module_name(p): p for p in (ROOT / "backseat").rglob("*.py")}
    graph = {name: _core_imports(ast.parse(p.read_text()), set(paths)) - {name} for name, p in paths.items()}
    cycles = []
    state: dict[str, int] = {}  # 1 on the path, 2 done

    def walk(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append(" -> ".join([*path[path.index(nxt) :], nxt]))
            elif nxt not in state:
                walk(nxt, [*path, nxt])
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            walk(name, [name])
    assert not cycles, "import cycles between core modules:\n" + "\n".join(cycles)


def _requirement_name(req: str) -> str:
    return re.split(r"[\[<>=!~; ]", req, maxsplit=1)[0].lower().replace("-", "_")


def test_pip_install_dot_pulls_in_no_server_package() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    core = {_requirement_name(r) for r in project["dependencies"]}
    server = {_requirement_name(r) for r in project["optional-dependencies"]["server"]}
    installs_as = {"psycopg": "psycopg", "argon2_cffi": "argon2", "python_multipart": "multipart"}
    assert not {installs_as.get(r, r) for r in core} & SERVER_PACKAGES
    assert {"fastapi", "uvicorn", "sqlalchemy", "alembic", "celery", "redis", "psycopg"} <= server
    assert "torch" in core and "gymnasium" in core and "typer" in core
    # what backend/cli checks before it offers the server's commands is in the extra
    # (read from its source: this test runs where the server is not installed, too)
    tree = ast.parse((ROOT / "backend" / "cli" / "__init__.py").read_text())
    (stack,) = [
        ast.literal_eval(node.value)
        for node in tree.body
        if isinstance(node, ast.Assign) and [getattr(t, "id", "") for t in node.targets] == ["SERVER_STACK"]
    ]
    assert set(stack) <= server


CORE_ONLY = textwrap.dedent(
    """
    import importlib, json, pkgutil, sys

    BLOCKED = set(json.loads(sys.argv[1]))

    class NotInstalled:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ModuleNotFoundError(f"No module named {name!r} (blocked by the test)", name=name)
            return None

    sys.meta_path.insert(0, NotInstalled())

    import backseat

    modules = sorted(m.name for m in pkgutil.walk_packages(backseat.__path__, "backseat."))
    for name in modules:
        if name != "backseat.cli":  # the CLI below, with the backend package present
            importlib.import_module(name)

    # A training step and a simulator episode, as a notebook would run them.
    import numpy as np, torch
    from backseat.datasets import FeedbackDataset
    from backseat.train import TrainConfig, Trainer
    from backseat.sim.env import LaneFollowEnv

    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    images = torch.from_numpy(rng.integers(0, 255, (16, 3, 66, 200), dtype=np.uint8))
    ds = FeedbackDataset(images, rng.uniform(-0.5, 0.5, 16).astype(np.float32), np.ones(16, np.float32))
    trainer = Trainer(TrainConfig(batch_size=8, epochs=1, seed=0, threads=1), ds)
    result = trainer.fit()
    env = LaneFollowEnv(track="easy", time_limit_s=1.0)
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(np.zeros(1, np.float32))

    # The backend package is there (this venv has backseat-server) but not its stack: its entry
    # point fails to load and the CLI leaves the server's commands out.
    BLOCKED.discard("backend")
    from typer.testing import CliRunner
    from backseat.cli import app

    runner = CliRunner()
    help_text = runner.invoke(app, ["--help"]).output
    serve = runner.invoke(app, ["serve"])
    leaked = sorted({m.split(".")[0] for m in sys.modules} & (BLOCKED | {"backend"}) - {"backend"})
    print(json.dumps({
        "modules": len(modules),
        "steps": [result.step, trainer.total_steps],
        "t": info["t"],
        "help": help_text,
        "serve": [serve.exit_code, serve.output],
        "backend_modules": sorted(m for m in sys.modules if m.startswith("backend")),
        "leaked": leaked,
    }))
    """
)


def test_the_core_imports_trains_and_runs_its_cli_without_the_server_stack() -> None:
    blocked = sorted(SERVER_PACKAGES)
    proc = subprocess.run(
        [sys.executable, "-c", CORE_ONLY, json.dumps(blocked)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["modules"] > 20 and out["steps"][0] == out["steps"][1] > 0 and out["t"] > 0
    commands = set(re.findall(r"│ (\w[\w-]*)\s", out["help"]))
    assert {"train", "evaluate", "sim", "feedback"} <= commands, out["help"]
    assert not commands & {"serve", "setup", "admin", "db", "worker", "openapi"}, out["help"]
    assert out["serve"] == [1, "backseat serve needs the server: pip install 'backseat[server]'\n"]
    # backend.cli refused to load (its check found no server stack; a failed import leaves
    # only the package behind), and nothing else of the server was imported
    assert out["backend_modules"] == ["backend"] and out["leaked"] == []


def test_with_the_server_installed_the_cli_has_the_server_commands() -> None:
    from typer.testing import CliRunner

    from backseat.cli import app

    help_text = CliRunner().invoke(app, ["--help"]).output
    assert {"serve", "setup", "admin", "db", "worker", "openapi", "train", "sim"} <= set(
        re.findall(r"│ (\w[\w-]*)\s", help_text)
    )
