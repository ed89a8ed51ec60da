"""Rules checked over the source so a new file cannot quietly break them: model files are
never unpickled, nothing deserializes pickle, and Celery speaks JSON only."""

from __future__ import annotations

import ast
from pathlib import Path

from tests.conftest import ROOT

PACKAGES = ("backseat", "backend", "worker")


def _sources() -> list[Path]:
    return [p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))]


def _calls(tree: ast.AST, dotted: str) -> list[ast.Call]:
    mod, _, fn = dotted.rpartition(".")
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == fn:
            value = node.func.value
            if isinstance(value, ast.Name) and value.id == mod:
                found.append(node)
    return found


def _kwarg(call: ast.Call, name: str) -> object:
    for kw in call.keywords:
        if kw.arg == name and isinstance(kw.value, ast.Constant):
            return kw.value.value
    return None


def test_every_torch_load_uses_weights_only():
    offenders = []
    for path in _sources():
        tree = ast.parse(path.read_text())
        for call in _calls(tree, "torch.load"):
            if _kwarg(call, "weights_only") is not True:
                offenders.append(f"{path.relative_to(ROOT)}:{call.lineno}")
    assert not offenders, (
        f"torch.load without weights_only=True (arbitrary code from a model file): {offenders}"
    )


def test_nothing_unpickles():
    offenders = []
    for path in _sources():
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom):
                names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
                if any(n in ("pickle", "cPickle", "dill", "joblib") for n in names):
                    offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
        for call in _calls(tree, "np.load"):
            if _kwarg(call, "allow_pickle") is True:
                offenders.append(f"{path.relative_to(ROOT)}:{call.lineno} np.load(allow_pickle=True)")
        for call in _calls(tree, "yaml.load"):
            offenders.append(f"{path.relative_to(ROOT)}:{call.lineno} yaml.load")
    assert not offenders, offenders


def test_celery_accepts_json_only():
    from backend.queue import make_celery

    conf = make_celery().conf
    assert conf.accept_content == ["json"]
    assert conf.task_serializer == "json" and conf.result_serializer == "json"
