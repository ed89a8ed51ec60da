"""A run's results document: saved after every step with its report, resumable, and the
report rewritten from results.json alone."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from backseat.experiments.report import fmt, interpretation, write_markdown
from backseat.experiments.results import RunState, read_results, rewrite_report, write_results


@dataclass(frozen=True)
class Mode:
    name: str = "quick"
    trials: int = 2


def report(out: Path, doc: dict[str, Any]) -> None:
    write_markdown(
        out / "report.md", [f"# {doc['mode']}: {len(doc['models'])} models", "", *interpretation(out)]
    )


def test_a_run_saves_its_results_and_report_after_every_step(tmp_path: Path) -> None:
    state = RunState(
        tmp_path, format="test/1", mode=Mode(), args={"x": "1"}, report=report, sections={"models": {}}
    )
    state.doc["models"]["a"] = {"time": np.float32(1.5), "trials": np.arange(2)}  # numpy: plain JSON
    state.save()
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc["format"] == "test/1" and doc["mode_config"] == {"name": "quick", "trials": 2}
    assert doc["models"] == {"a": {"time": 1.5, "trials": [0, 1]}} and doc["complete"] is False
    assert {"machine", "started", "elapsed_s"} <= set(doc)
    assert not (tmp_path / "results.json.tmp").exists()
    assert (tmp_path / "report.md").read_text() == "# quick: 1 models\n\n"


def test_a_resumed_run_keeps_the_models_the_start_and_the_elapsed_time(tmp_path: Path) -> None:
    old = {"models": {"a": {}}, "started": "2026-01-01 00:00:00", "elapsed_s": 60.0, "other": 1}
    state = RunState(tmp_path, format="test/1", mode=Mode(), args={}, report=report, sections={"models": {}})
    state.resume(old, keep=("models",))
    state.save()
    doc = read_results(tmp_path)
    assert doc["models"] == {"a": {}} and doc["started"] == "2026-01-01 00:00:00"
    assert doc["elapsed_s"] >= 60.0 and "resumed" in doc and "other" not in doc


def test_the_report_is_rewritten_from_results_json_with_the_interpretation(tmp_path: Path) -> None:
    write_results(tmp_path, {"mode": "standard", "models": {"a": {}, "b": {}}})
    (tmp_path / "interpretation.md").write_text("Read this.\n")
    rewrite_report(tmp_path, report)
    assert (
        tmp_path / "report.md"
    ).read_text() == "# standard: 2 models\n\n## Interpretation\n\nRead this.\n\n"


def test_fmt_dashes_missing_and_non_finite_values() -> None:
    assert fmt(None) == fmt(float("nan")) == fmt(float("inf")) == "–"
    assert fmt(1.234, 2) == "1.23" and fmt(3) == "3.0" and fmt(np.float32(0.5), 3) == "0.500"
