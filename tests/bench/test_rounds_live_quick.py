"""``bench/rounds.py --quick`` with the live arms: each round's data are drive-alongs of the
previous model with a synthetic intervener at the stick, labeled by the drive-along, every
engaged minute counted; model 0 is trained without the feedback arm running, and ``--resume``
keeps the finished models. It does not assert which arm wins."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from bench.rounds import ARMS
from tests.bench.test_rounds_quick import _run

LIVE = ("live-human-like", "live-nudging", "live-prompt", "live-takeovers", "live-default")


@pytest.mark.slow
def test_live_rounds_quick(tmp_path: Path) -> None:
    out = tmp_path / "rounds"
    proc = _run(out, "--arms", ",".join(LIVE))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    doc = json.loads((out / "results.json").read_text())
    assert doc["complete"] is True
    models = doc["models"]
    rounds = doc["mode_config"]["rounds"]
    # model 0 is the feedback arm's, shared by both live arms
    assert set(models) == {"feedback-r0"} | {f"{arm}-r{k}" for arm in LIVE for k in range(rounds + 1)}
    assert all(models[f"{arm}-r0"]["same_as"] == "feedback-r0" for arm in LIVE)
    demo_minutes = models["feedback-r0"]["minutes"]
    for arm in LIVE:
        m = models[f"{arm}-r1"]
        assert math.isfinite(m["train"]["val_loss"]) and len(m["test"]["trials"]) == 1
        ro = m["rollout"]
        # every engaged minute counts: the whole drive-along, takeovers or not
        assert ro["minutes"] == pytest.approx(doc["mode_config"]["rollout_minutes"], abs=0.01)
        assert m["minutes"] == pytest.approx(demo_minutes + ro["minutes"], abs=0.01)
        # takeover frames alone are trained on, the rest is dropped but counted
        takeover_only = arm == "live-takeovers"
        assert (ro["unanswered_minutes_dropped"] > 0) == takeover_only
        assert m["data"] is not None
        assert str(ARMS[arm].rollouts).endswith(f":{ro['intervener']['name']}")
        assert ro["takeovers"] >= 1 and 0 < ro["takeover_share"] <= 1
        assert ro["takeover_share"] + ro["approved_share"] <= 1 + 1e-9
        # the product's default training leaves the approved frames out; weighed 1 they train
        left_out = m["train"]["approved_examples_left_out"]
        assert (left_out > 0) == (arm == "live-default"), (arm, left_out)
    report = (out / "report.md").read_text()
    assert "Live rounds + human-like intervener" in report and "takeovers" in report
    assert "Rounds + synthetic backseat driver" not in report  # the feedback arm did not run

    again = _run(out, "--arms", ",".join(LIVE), "--resume")
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    assert again.stdout.count("kept from results.json") == 1 + len(LIVE) * rounds
    assert json.loads((out / "results.json").read_text())["models"] == models
    # resumed for one arm only: the others stay in results.json and the report
    once = _run(out, "--arms", "live-prompt", "--resume")
    assert once.returncode == 0, once.stdout[-3000:] + once.stderr[-3000:]
    assert once.stdout.count("kept from results.json") == 1 + rounds
    doc = json.loads((out / "results.json").read_text())
    assert doc["models"] == models and set(doc["mode_config"]["arms"]) == set(LIVE)
    assert "Live rounds + human-like intervener that nudges" in (out / "report.md").read_text()
