"""Nothing imports a private name from another package (a static check, by ``ast``).

The rule, precisely:

- A *private* name is an identifier that starts with ``_`` and is not a dunder (``__all__``,
  ``__version__`` are public): a function, class or constant ``_x`` of a module, or a module
  ``_m`` of a package.
- Its *owner* is the package it lives in: for ``a.b.c._x`` (``_x`` defined in module
  ``a.b.c``) that is ``a.b``; for the module ``a.b._m`` it is ``a.b`` too.
- A module's *own package* is the folder it is in (``a/b/c.py`` and ``a/b/__init__.py`` are
  both in ``a.b``); subpackages and parents are other packages. ``bench/`` is a folder of
  entry points, not one package: each of its modules is a package of its own there (a helper
  two scripts share is public, or lives in the core).
- A module may reach a private name only when the name's owner is its own package: by
  ``from M import _x``, ``from M._m import x``, ``import M._m`` (relative imports resolved
  first), or by an attribute of an imported module (``import a.b.c as m; m._x``). Anything
  else, a third-party library's private names included, fails the test.

So siblings in one package may share helpers they keep from the outside, while a script, a
test or another package uses a public name, and a helper two packages need becomes public
where it lives. The check covers every Python file of the project (``backseat``, ``backend``,
``worker``, ``server``, ``bench``, ``tests``, ``migrations``).
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

from tests.conftest import ROOT

PACKAGES = ("backseat", "backend", "worker", "server", "bench", "tests", "migrations")
ENTRY_POINTS = ("bench",)
"""Folders of scripts whose modules share nothing private with each other."""

KNOWN_EXCEPTIONS: dict[tuple[str, str], str] = {
    ("backend/importers/archive.py", "zipfile._EndRecData"): "the zip's member count from its end "
    "record before anything is listed (zipfile has no public way); guarded, falls back to None",
    ("backend/importers/archive.py", "zipfile._ECD_ENTRIES_TOTAL"): "the same",
    ("tests/backend/test_import_write_lock.py", "backend.services.datasets._write_files"): "the test "
    "holds the import's write step to race it; to fix: a public seam in the service",
    ("tests/backend/test_login_throttle.py", "backend.core.security._hasher"): "a spy on the password "
    "hasher; to fix: a public seam in backend.core.security",
    ("tests/core/test_field_parity.py", "backseat.commands.train._train_config"): "being written with "
    "backseat/commands/train.py (the CLI generated from TrainConfig); to fix: make it public there",
}
"""(file, private name) pairs still breaking the rule, each with why; the list only shrinks."""


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _module_of(path: Path) -> tuple[str, str]:
    """(module, own package) of a project file, dotted."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
        return ".".join(parts), ".".join(parts)
    if parts[0] in ENTRY_POINTS:
        return ".".join(parts), ".".join(parts)
    return ".".join(parts), ".".join(parts[:-1])


@functools.cache
def _is_module(dotted: str) -> bool:
    p = ROOT.joinpath(*dotted.split("."))
    return p.with_suffix(".py").is_file() or (p / "__init__.py").is_file()


@functools.cache
def _is_package(dotted: str) -> bool:
    return ROOT.joinpath(*dotted.split(".")).is_dir()


def _owner(target: str) -> str | None:
    """The package owning ``target``'s first private component; None when all are public."""
    parts = target.split(".")
    for i, name in enumerate(parts):
        if _private(name):
            holder = ".".join(parts[:i])
            # a name defined in a module belongs to the module's package
            return holder if _is_package(holder) or not _is_module(holder) else ".".join(parts[: i - 1])
    return None


def _resolve(module: str | None, level: int, importer: str, package: str) -> str:
    if level == 0:
        return module or ""
    base = package.split(".")
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join([*base, module] if module else base)


def _reached(tree: ast.Module, importer: str, package: str) -> list[tuple[int, str]]:
    """(line, dotted name) of every name this module imports or reads off an imported module."""
    out: list[tuple[int, str]] = []
    modules: dict[str, str] = {}  # local name -> the project module it is bound to
    private_attrs: list[ast.Attribute] = []
    for node in ast.walk(tree):  # one pass: the attributes are resolved once every import is known
        if isinstance(node, ast.Attribute):
            if _private(node.attr):
                private_attrs.append(node)
        elif isinstance(node, ast.Import):
            for a in node.names:
                out.append((node.lineno, a.name))
                top = a.name.split(".")[0]
                modules[a.asname or top] = a.name if a.asname else top
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(node.module, node.level, importer, package)
            for a in node.names:
                if a.name == "*":
                    continue
                out.append((node.lineno, f"{base}.{a.name}"))
                if _is_module(f"{base}.{a.name}"):
                    modules[a.asname or a.name] = f"{base}.{a.name}"
    for node in private_attrs:
        chain, value = [node.attr], node.value
        while isinstance(value, ast.Attribute):
            chain.append(value.attr)
            value = value.value
        if isinstance(value, ast.Name) and value.id in modules:
            out.append((node.lineno, ".".join([modules[value.id], *reversed(chain)])))
    return out


@functools.cache
def _files() -> list[tuple[Path, ast.Module]]:
    """Every project file, parsed once for both checks."""
    return [(p, ast.parse(p.read_text())) for top in PACKAGES for p in sorted((ROOT / top).rglob("*.py"))]


def _offences() -> list[tuple[str, int, str, str]]:
    """(file, line, private name, its owner) of every use breaking the rule."""
    found = []
    for path, tree in _files():
        importer, package = _module_of(path)
        rel = path.relative_to(ROOT).as_posix()
        for line, target in _reached(tree, importer, package):
            owner = _owner(target)
            if owner is not None and owner != package:
                found.append((rel, line, target, owner))
    return found


def test_nothing_imports_a_private_name_from_another_package() -> None:
    offences = _offences()
    new = [
        f"{rel}:{line} reaches {target} (private to {owner})"
        for rel, line, target, owner in offences
        if (rel, target) not in KNOWN_EXCEPTIONS
    ]
    assert not new, (
        "a private name is used outside its package; make it public where it lives:\n" + "\n".join(new)
    )
    reached = {(rel, target) for rel, _, target, _ in offences}
    stale = sorted(k for k in KNOWN_EXCEPTIONS if k not in reached and (ROOT / k[0]).is_file())
    assert not stale, f"fixed: take them off KNOWN_EXCEPTIONS: {stale}"


def test_the_rule_catches_what_it_should() -> None:
    """The rule on snippets, so a change to the check cannot make it pass everything."""

    def reached(src: str, path: str) -> set[str]:
        importer, package = _module_of(ROOT / path)
        return {t for _, t in _reached(ast.parse(src), importer, package) if _owner(t) not in (None, package)}

    sim = "backseat/sim/track.py"
    assert reached("from backseat.sim.env import _x", sim) == set()  # a sibling: same package
    assert reached("from . import _x", sim) == set()
    assert reached("from .._x import y", sim) == {"backseat._x.y"}  # the parent is another package
    assert reached("from backseat.evaluate import _open_video", sim) == {"backseat.evaluate._open_video"}
    assert reached("import backseat.evaluate as ev\nev._open_video", sim) == {"backseat.evaluate._open_video"}
    assert reached("from backseat import evaluate\nevaluate._Trial", sim) == {"backseat.evaluate._Trial"}
    assert reached("from backseat.sim import env\nenv.__name__", sim) == set()  # a dunder is public
    assert reached("from torch._C import x", sim) == {"torch._C.x"}  # a library's private module
    assert reached("from tests.conftest import _port_open", "tests/bench/test_x.py") == {
        "tests.conftest._port_open"
    }
    # bench/ is entry points: even a sibling script's private name is off-limits
    assert reached("from bench.reproduce import _render", "bench/rounds.py") == {"bench.reproduce._render"}
    assert reached("from bench.charts import bar_chart", "bench/rounds.py") == set()


def test_nothing_outside_the_simulator_reads_its_observation() -> None:
    """An env's observation is what ``reset``/``step``/``intervene`` return; ``_obs`` is the
    simulator's own buffer."""
    readers = []
    for path, tree in _files():
        rel = path.relative_to(ROOT).as_posix()
        if not rel.startswith("backseat/sim/") and "_obs" in path.read_text():
            readers += [
                f"{rel}:{node.lineno}"
                for node in ast.walk(tree)
                if isinstance(node, ast.Attribute) and node.attr == "_obs"
            ]
    assert not readers, "read the observation intervene()/step() return instead:\n" + "\n".join(readers)
