"""The policy an evaluation job drives: all trials side by side (one batched forward pass per
step, as bench/eval_speed.py measures) while it still stops on the job's cancel flag."""

from __future__ import annotations

import numpy as np
import pytest

from backseat.evaluate import evaluate
from worker.evaluation import CheckedPolicy
from worker.jobs import JobCancelled


class Straight:
    """A policy network stand-in that steers straight and counts the frames of each call."""

    def __init__(self) -> None:
        self.batches: list[int] = []

    def __call__(self, obs: np.ndarray) -> float:
        self.batches.append(1)
        return 0.0

    def steer_batch(self, obs: np.ndarray) -> np.ndarray:
        self.batches.append(len(obs))
        return np.zeros(len(obs), np.float32)


class Claim:
    """Stands in for worker.jobs.Claim, of which CheckedPolicy uses check() only."""

    cancelled = False

    def check(self) -> None:
        if self.cancelled:
            raise JobCancelled("job 1 cancelled")


def test_an_evaluation_job_steers_every_trial_in_one_batch_and_stops_when_cancelled():
    inner, claim = Straight(), Claim()
    policy = CheckedPolicy(inner, claim)
    result = evaluate(policy, trials=4, seed=0, max_seconds=2.0, track="paper-like", interventions=True)
    assert len(result.trials) == 4 and all(t.steps == 40 for t in result.trials)
    assert set(inner.batches) == {4}  # 40 steps of 4 frames: never one trial at a time
    claim.cancelled = True
    with pytest.raises(JobCancelled, match="cancelled"):
        evaluate(policy, trials=4, seed=0, max_seconds=2.0, track="paper-like")
