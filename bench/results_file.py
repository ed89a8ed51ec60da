"""Writing a benchmark's results.json: atomically (an interrupted run never leaves half a
file) and with numpy values as plain JSON."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np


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
