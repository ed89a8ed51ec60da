"""``bench/reproduce.py --quick`` end to end on tiny budgets: every variant x seed trains,
is evaluated with finite results, and the report and charts are written. It does not assert
which loss wins (that is what the benchmark measures, not a property of the code)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_reproduce_quick(tmp_path: Path) -> None:
    out = tmp_path / "quick"
    proc = subprocess.run(
        # an imperfect labeler preset, so the flag's path runs too (the default is the same code),
        # and the lr swept on the authors' labels
        [sys.executable, str(ROOT / "bench" / "reproduce.py"), "--quick", "--out", str(out)]
        + ["--labeler", "people-like", "--authors-sweep"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    doc = json.loads((out / "results.json").read_text())
    assert doc["complete"] is True
    mode = doc["mode_config"]
    exp = doc["experiments"]["synthetic"]
    assert set(exp["selected_lr"]) == set(mode["variants"])
    for variant in mode["variants"]:
        lr = exp["selected_lr"][variant]
        finals = [r for r in exp["runs"] if r["variant"] == variant and r["lr"] == lr]
        assert sorted(r["seed"] for r in finals) == sorted(mode["seeds"]), variant
        for r in finals:
            assert math.isfinite(r["val_loss"]), (variant, r["seed"])
            for where, ev in r["test"].items():
                assert len(ev["trials"]) >= 1, (variant, where)
                for metric, s in ev["summary"].items():
                    assert all(math.isfinite(v) for v in s.values()), (variant, where, metric)
    assert "expert" in doc["references"]
    report = (out / "report.md").read_text()
    assert "Behavioral cloning" in report and "113.4" in report
    assert doc["experiments"]["synthetic"]["annotator"]["preset"] == "people-like"
    assert "synthetic backseat driver `people-like` (gain 2.5" in report
    assert (out / "synthetic-paper-like.png").stat().st_size > 1000
    authors = doc["experiments"]["authors"]
    if authors.get("skipped"):
        assert "reneg-authors" in authors["skipped"]
    else:
        assert {r["variant"] for r in authors["runs"]} == set(authors["selected_lr"])
        swept = {(r["variant"], r["lr"]) for r in authors["runs"] if "tune" in r}
        assert swept == {(v, lr) for v in authors["selected_lr"] for lr in mode["lrs"]}
