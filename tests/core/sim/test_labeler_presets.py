"""The named synthetic labelers: "people-like" gives as much under-correcting positive feedback
as the authors' real labels (25–45% of frames with f > 0 although |c| > 5°; we accept 20–45%
per drive kind), the calibrated default far less; every preset labels reproducibly."""

from __future__ import annotations

import numpy as np
import pytest

from backseat.feedback import compute_feedback
from backseat.sim.demonstrators import make_driver
from backseat.sim.env import LaneFollowEnv
from backseat.sim.labeler import LABELER_PRESETS
from backseat.sim.record import record


def _under_correcting(name: str, side: str, preset: str, j: int) -> float:
    env = LaneFollowEnv(track="paper-like", track_seed=1000 * (j + 1), time_limit_s=61)
    d = record(make_driver(name, side), env=env, seconds=60, seed=j + 1, frames=False)
    c = LABELER_PRESETS[preset].label(d, env.track, env.vehicle)
    assert np.array_equal(c, LABELER_PRESETS[preset].label(d, env.track, env.vehicle))
    f = np.asarray(compute_feedback(d.theta, c, eps_deg=5.0, normalize="max"))
    return float(((f > 0) & (np.abs(c) > 5.0)).mean())


@pytest.mark.parametrize(
    ("j", "name", "side"), [(0, "swerve", "left"), (1, "swerve", "right"), (2, "lane_change", "left")]
)
def test_people_like_under_corrects_as_the_authors_labels_do(j, name, side):
    assert 0.20 <= _under_correcting(name, side, "people-like", j) <= 0.45
    assert _under_correcting(name, side, "calibrated", j) < 0.15
