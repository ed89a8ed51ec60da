"""What a benchmark ran on: the core's record of it (``backseat.experiments.machine``), which
every bench script keeps in its results, and the checkout's root."""

from __future__ import annotations

from pathlib import Path

from backseat.experiments.machine import cpu_text, machine

ROOT = Path(__file__).resolve().parents[1]

__all__ = ["ROOT", "cpu_text", "machine"]
