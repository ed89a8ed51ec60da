"""``bench/reproduce.py`` split over child processes (``--jobs``, the default for
``--standard``): each job's runs are merged into one results.json and report, which end
complete when every job finished."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_two_jobs_merge_into_one_complete_result(tmp_path: Path) -> None:
    out = tmp_path / "jobs"
    cmd = [sys.executable, str(ROOT / "bench" / "reproduce.py"), "--quick", "--out", str(out)]
    cmd += ["--parts", "synthetic", "--jobs", "2", "--variants", "bc,corrected", "--seeds", "0"]
    cmd += ["--conditions", "none"]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    doc = json.loads((out / "results.json").read_text())
    assert doc["jobs"] == ["job-0", "job-1"]
    # the synthetic part alone: its phase is the last, so the merged result is complete
    assert doc["complete"] is True
    tested = {r["variant"] for r in doc["experiments"]["synthetic"]["runs"] if "test" in r}
    assert tested == {"bc", "corrected"}  # one variant from each job
    assert "expert" in doc["references"]  # run once, by the last job
    assert "Status: complete" in (out / "report.md").read_text()
