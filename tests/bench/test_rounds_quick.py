"""``bench/rounds.py --quick`` end to end on tiny budgets: every arm's every round trains, is
tested with finite results, the rollouts are recorded, the report and chart are written, and
``--resume`` keeps the finished models. It does not assert which arm wins (that is what the
benchmark measures, not a property of the code)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _run(out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(ROOT / "bench" / "rounds.py"), "--quick", "--out", str(out), *extra],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.mark.slow
def test_rounds_quick(tmp_path: Path) -> None:
    out = tmp_path / "rounds"
    proc = _run(out)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    doc = json.loads((out / "results.json").read_text())
    assert doc["complete"] is True
    rounds = doc["mode_config"]["rounds"]
    models = doc["models"]
    assert set(models) == {
        f"{arm}-r{k}" for arm in ("feedback", "bc", "dagger", "demos") for k in range(rounds + 1)
    }
    for name, m in models.items():
        assert math.isfinite(m["train"]["val_loss"]), name
        assert len(m["test"]["trials"]) == doc["mode_config"]["trials"], name
        for metric, s in m["test"]["summary"].items():
            assert all(math.isfinite(v) for v in s.values()), (name, metric)
        assert math.isfinite(m["time_mean"]) and 0.0 <= m["share_at_cap"] <= 1.0, name
    # every arm gets the same minutes of driving per round; later rounds have more of it
    for k in range(rounds + 1):
        minutes = {models[f"{arm}-r{k}"]["minutes"] for arm in ("feedback", "bc", "dagger", "demos")}
        assert max(minutes) - min(minutes) < 0.02, (k, minutes)
    assert models["feedback-r1"]["minutes"] > models["feedback-r0"]["minutes"]
    assert models["feedback-r1"]["rollout"]["minutes"] > 0
    assert models["dagger-r1"]["rollout"]["minutes"] > 0
    report = (out / "report.md").read_text()
    assert "DAgger" in report and "BC on more demonstrations" in report and "## Target" in report
    assert (out / "rounds.png").stat().st_size > 1000

    again = _run(out, "--resume")
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    # dagger-r0 and demos-r0 are feedback-r0
    assert again.stdout.count("kept from results.json") == len(models) - 2
    assert json.loads((out / "results.json").read_text())["models"] == models
