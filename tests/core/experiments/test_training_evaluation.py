"""One experiment model end to end on a tiny budget: trained and recorded as the benchmarks
record it, then tested on held-out tracks with each failure located."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest
import torch

from backseat.datasets import PREPROCESS, FeedbackDataset
from backseat.experiments.demos import record_demo_mix
from backseat.experiments.evaluation import failure_location, run_eval
from backseat.experiments.parts import feedback_parts
from backseat.experiments.training import fit_recorded, policy_of
from backseat.train import TrainConfig, Trainer


@pytest.fixture
def one_thread() -> Iterator[None]:
    """One torch thread, as the benchmarks train (two spin against each other on a busy machine)."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.mark.usefixtures("one_thread")
def test_a_model_is_trained_recorded_and_tested() -> None:
    parts = feedback_parts(record_demo_mix(0.004, 10.0))
    ds = FeedbackDataset.from_drives(
        [p.drive for p in parts], [p.f for p in parts], corrections_deg=[p.c for p in parts], fps=None
    )
    tr, va = ds.split(val_frac=0.15, how="blocks", block_len=20, seed=0)
    cfg = TrainConfig(loss="corrected", lr=1e-3, seed=0, batch_size=8, epochs=1, max_steps=2, device="cpu")
    trainer = Trainer(cfg, tr, va)
    rec = fit_recorded(trainer, tr, "train tiny")
    assert rec["lr"] == 1e-3 and rec["seed"] == 0 and rec["steps"] == 2
    assert rec["train_examples"] == len(tr) and rec["approved_examples_left_out"] == 0
    assert math.isfinite(rec["val_loss"]) and rec["history"]
    policy = policy_of(trainer)
    assert policy.preprocess == PREPROCESS["pilotnet"]
    ev = run_eval(policy, "paper-like", trials=2, seed=1, cap=2.0, reneg_track=None)
    assert len(ev["trials"]) == 2
    for t in ev["trials"]:
        assert t["time_lasted_s"] <= 2.0 + 1e-6 and t["location"] == failure_location(t, None)
    # a lap's worth of failing: full lock leaves the road, and the place is named
    ev = run_eval(lambda obs: 1.0, "paper-like", trials=1, seed=1, cap=20.0, reneg_track=None)
    (t,) = ev["trials"]
    assert t["reason"] == "off_road"
    assert t["location"] in {"corner, outside", "corner, inside", "straight"}
    assert failure_location({**t, "reason": "time_limit"}, None) == "none"
    assert np.isfinite(ev["summary"]["time_lasted_s"]["mean"])
