"""What an evaluation job reports while it runs, and what it records (issue #23 items 12-13):
trials driven side by side all end near the end, so progress follows the simulated time
driven, not finished trials; videos are recorded for the first ``video_trials`` trials only
(encoding was most of an evaluation's time)."""

from __future__ import annotations

import numpy as np

from backend.schemas.jobs import EvalSpec
from backseat.evaluate import evaluate


class Straight:
    """Steers every trial straight, all at once (a batchable policy, like the network's)."""

    def steer_batch(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros(len(obs))


def test_progress_moves_every_step_before_any_trial_ends(tmp_path):
    fractions: list[float] = []
    trials_done: list[int] = []
    res = evaluate(
        Straight(),
        trials=3,
        seed=0,
        max_seconds=2.0,
        interventions=True,  # every trial drives its whole 2 s, so all three end together
        track="easy",
        on_step=fractions.append,
        progress=lambda done, total: trials_done.append(done),
    )
    assert len(res.trials) == 3
    before_first_trial = fractions[: res.trials[0].steps - 1]
    assert before_first_trial and 0 < before_first_trial[len(before_first_trial) // 2] < 1
    assert fractions == sorted(fractions) and fractions[-1] == 1.0
    assert trials_done == [1, 2, 3]


def test_videos_only_for_the_first_video_trials(tmp_path):
    res = evaluate(
        Straight(), trials=3, seed=0, max_seconds=1.0, track="easy", video_dir=tmp_path, video_trials=1
    )
    assert [t.video is not None for t in res.trials] == [True, False, False]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trial-00.webm"]
    assert (tmp_path / "trial-00.webm").stat().st_size > 0


def test_the_default_evaluation_records_one_video():
    assert EvalSpec().video and EvalSpec().video_trials == 1
