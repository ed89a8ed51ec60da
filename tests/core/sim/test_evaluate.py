"""Evaluation: per-trial metrics, independent trials, videos."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from backseat.evaluate import evaluate, trial_seeds
from backseat.sim.demonstrators import make_driver


def _wobbly(obs):
    return 0.02


def test_trials_are_independent_and_reproducible():
    seeds = trial_seeds(0, 8)
    assert len(set(seeds)) == 8
    res = evaluate(_wobbly, trials=4, seed=0, time_limit_s=20)
    again = evaluate(_wobbly, trials=4, seed=0, time_limit_s=20)
    assert [t.time_lasted_s for t in res.trials] == [t.time_lasted_s for t in again.trials]
    assert len({t.track_seed for t in res.trials}) == 4  # a fresh evaluation track per trial
    assert len({round(t.time_lasted_s, 2) for t in res.trials}) > 1
    other = evaluate(_wobbly, trials=4, seed=1, time_limit_s=20)
    assert [t.seed for t in other.trials] != [t.seed for t in res.trials]


def test_summary_and_metrics():
    res = evaluate(make_driver("optimal"), trials=2, seed=0, time_limit_s=10)
    s = res.summary()
    for m in (
        "time_lasted_s",
        "distance_m",
        "mean_abs_lateral_m",
        "interventions_per_km",
        "smoothness",
        "saturated_share",
    ):
        assert set(s[m]) == {"mean", "std", "min", "max"}
    assert s["time_lasted_s"]["mean"] == pytest.approx(10.0)
    assert s["distance_m"]["mean"] == pytest.approx(100.0, rel=0.1)
    assert s["interventions_per_km"]["max"] == 0.0
    assert "time lasted 10.0 ± 0.0 s" in str(res)
    bang = evaluate(lambda obs: 3.0, trials=1, seed=0, time_limit_s=10)
    assert bang.trials[0].saturated_share == 1.0 and bang.trials[0].reason == "off_road"


def test_interventions_mode_drives_on_and_counts(tmp_path):
    res = evaluate(lambda obs: 0.0, trials=1, seed=0, time_limit_s=15, interventions=True, video_dir=tmp_path)
    t = res.trials[0]
    # each take-over follows real driving off the road: at 10 m/s, leaving it from the centre
    # line takes more than a second (a take-over once counted as a failure on every later step)
    assert 2 <= t.interventions <= 10 and t.steps == 300
    assert t.time_lasted_s < 15 and t.interventions_per_km > 0
    cap = cv2.VideoCapture(str(tmp_path / "trial-00.webm"))
    n = 0
    while cap.read()[0]:
        n += 1
    assert n == 300
    assert t.video is not None and t.video.endswith(".webm")
    assert np.isfinite(t.end_s)


def test_side_by_side_trials_give_the_one_at_a_time_results():
    """A batched policy steps every trial at once; each trial still depends only on its seed."""
    import torch

    from backseat.datasets import PREPROCESS
    from backseat.nets import build_net
    from backseat.policy import Policy
    from backseat.train import TrainConfig

    torch.manual_seed(0)
    policy = Policy(build_net("pilotnet"), TrainConfig(), PREPROCESS["pilotnet"])
    kw = dict(trials=4, seed=3, max_seconds=2.0, interventions=True, track="easy")
    one = evaluate(policy, parallel=1, **kw)
    many = evaluate(policy, **kw)  # all four side by side
    assert [t.trial for t in many.trials] == [0, 1, 2, 3]
    for a, b in zip(one.trials, many.trials, strict=True):
        assert (a.seed, a.steps, a.interventions, a.reason) == (b.seed, b.steps, b.interventions, b.reason)
        assert abs(a.distance_m - b.distance_m) < 1e-6 and abs(a.smoothness - b.smoothness) < 1e-6
