"""Helpers of the written reports (report.md) experiments make from their results."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any


def fmt(v: Any, nd: int = 1) -> str:
    """``v`` with ``nd`` decimals; a dash for a missing or non-finite value."""
    return "–" if v is None or not math.isfinite(float(v)) else f"{float(v):.{nd}f}"


def interpretation(out: Path) -> list[str]:
    """The report's Interpretation section: ``out/interpretation.md``, written by a person after
    reading the results (kept when the report is rewritten); none when there is no such file."""
    notes = out / "interpretation.md"
    return ["## Interpretation", "", notes.read_text().strip(), ""] if notes.is_file() else []


def write_markdown(path: Path, lines: list[str]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
