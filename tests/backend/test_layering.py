"""The server's layers, checked statically (no database, no app):

- the services speak the domain, not HTTP: no module under ``backend/services`` imports
  fastapi or starlette (directly, or through the HTTP error module ``backend.errors``), even
  transitively, and none names a request path such as ``body.x`` (the API adds that prefix
  when it maps a domain error, :func:`backend.errors.api_error`);
- the backend never imports the worker: the worker imports the backend, and both send and
  receive through ``backend.queue``."""

from __future__ import annotations

import ast
from pathlib import Path

from tests.conftest import ROOT

SERVICES = ROOT / "backend" / "services"

HTTP_PACKAGES = ("fastapi", "starlette")


def _services() -> list[Path]:
    return sorted(SERVICES.glob("*.py"))


def _imported(tree: ast.AST) -> list[tuple[int, str]]:
    """(line, module) of every import in the tree, function-level ones included, and of
    ``importlib.import_module("...")`` with a literal name."""
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module))
            out += [(node.lineno, f"{node.module}.{a.name}") for a in node.names]
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute | ast.Name)
            and getattr(node.func, "attr", getattr(node.func, "id", "")) == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            out.append((node.lineno, node.args[0].value))
    return out


def _top(module: str) -> str:
    return module.split(".")[0]


def test_no_service_imports_the_web_framework_or_the_http_errors() -> None:
    found = [
        f"{p.relative_to(ROOT)}:{line} imports {mod}"
        for p in _services()
        for line, mod in _imported(ast.parse(p.read_text(), str(p)))
        if _top(mod) in HTTP_PACKAGES or mod == "backend.errors" or mod.startswith("backend.errors.")
    ]
    assert not found, "services raise backend.domain_errors and know nothing of HTTP:\n" + "\n".join(found)


def _module_file(module: str) -> Path | None:
    """The file of a ``backend`` module in this checkout, or None (not ours, or not a module)."""
    base = ROOT.joinpath(*module.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def test_no_service_imports_the_web_framework_even_transitively() -> None:
    """Following the imports (lazy ones included) from each service through the backend's
    own modules reaches neither fastapi nor starlette. Read from the sources, not run."""
    found = []
    for service in _services():
        seen: set[Path] = set()
        todo = [(service, [service.relative_to(ROOT).as_posix()])]
        while todo:
            path, chain = todo.pop()
            if path in seen:
                continue
            seen.add(path)
            for _, mod in _imported(ast.parse(path.read_text(), str(path))):
                if _top(mod) in HTTP_PACKAGES:
                    found.append(" -> ".join([*chain, mod]))
                elif _top(mod) == "backend" and (nxt := _module_file(mod)) is not None:
                    todo.append((nxt, [*chain, mod]))
    assert not found, "a service reaches the web framework:\n" + "\n".join(sorted(set(found)))


def test_no_service_names_a_request_path() -> None:
    """Fields in domain errors are paths into the service's own arguments (``config.lr``)."""
    found = [
        f"{p.relative_to(ROOT)}:{node.lineno} {node.value!r}"
        for p in _services()
        for node in ast.walk(ast.parse(p.read_text(), str(p)))
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and "body." in node.value
    ]
    assert not found, "the API adds body. when it maps a domain error:\n" + "\n".join(found)


def test_the_backend_never_imports_the_worker() -> None:
    found = [
        f"{p.relative_to(ROOT)}:{line} imports {mod}"
        for p in sorted((ROOT / "backend").rglob("*.py"))
        for line, mod in _imported(ast.parse(p.read_text(), str(p)))
        if _top(mod) == "worker"
    ]
    assert not found, "the worker depends on the backend, never the reverse:\n" + "\n".join(found)
