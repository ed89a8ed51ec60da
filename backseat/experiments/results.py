"""A run's results document: written atomically as ``results.json`` (an interrupted run never
leaves half a file, numpy values become plain JSON) and, with its report, after every step, so
a run cut short still leaves results and ``--report`` rewrites the report from them alone."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from backseat.experiments.machine import machine

ReportWriter = Callable[[Path, dict[str, Any]], None]
"""Writes ``out``'s report (report.md, charts) from a results document alone."""


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serializable: {type(o)}")


def write_results(out: Path, doc: dict[str, Any]) -> None:
    """``out/results.json``, replaced in one step."""
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / "results.json.tmp"
    tmp.write_text(json.dumps(doc, indent=1, default=_json_default))
    tmp.replace(out / "results.json")


def read_results(out: Path) -> dict[str, Any]:
    return dict(json.loads((out / "results.json").read_text()))


def rewrite_report(out: Path, report: ReportWriter) -> None:
    """The report of ``out`` again, from its results.json (nothing runs)."""
    report(out, read_results(out))


class RunState:
    """Everything a run measured so far, as one JSON document: its format, mode (a dataclass),
    arguments, machine, start, whether it is complete, and the run's own ``sections`` (e.g.
    ``{"models": {}}``). :meth:`save` writes results.json and then the report."""

    def __init__(
        self,
        out: Path,
        *,
        format: str,
        mode: Any,
        args: dict[str, Any],
        report: ReportWriter,
        sections: dict[str, Any],
    ) -> None:
        self.out = out
        self.report = report
        self.doc: dict[str, Any] = {
            "format": format,
            "mode": mode.name,
            "mode_config": asdict(mode),
            "args": args,
            "machine": machine(),
            "started": time.strftime("%Y-%m-%d %H:%M:%S"),
            "complete": False,
            **sections,
        }
        self.t0 = time.perf_counter()
        self.elapsed0 = 0.0

    def resume(self, old: dict[str, Any], keep: tuple[str, ...]) -> None:
        """Go on from an earlier run's document: its ``keep`` sections, start and elapsed time."""
        for k in keep:
            self.doc[k] = old.get(k, self.doc[k])
        self.doc["started"] = old.get("started", self.doc["started"])
        self.doc["resumed"] = time.strftime("%Y-%m-%d %H:%M:%S")
        self.elapsed0 = float(old.get("elapsed_s", 0.0))

    def save(self) -> None:
        self.doc["elapsed_s"] = round(self.elapsed0 + time.perf_counter() - self.t0, 1)
        write_results(self.out, self.doc)
        self.report(self.out, self.doc)
