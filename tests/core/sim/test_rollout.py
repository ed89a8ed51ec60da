"""A rollout with interventions: the policy drives, a safety driver puts the car back after
each failure, and the rollout is cut into drives there."""

from __future__ import annotations

import numpy as np
import pytest

from backseat.sim.env import LaneFollowEnv
from backseat.sim.rollout import rollout


def test_intervene_returns_the_observation_from_the_new_pose() -> None:
    env = LaneFollowEnv(track_seed=0, disturbances=None, render_mode="rgb_array")
    env.reset(seed=0)
    te = False
    while not te:
        _, _, te, _, _ = env.step(np.ones(1, np.float32))  # full lock: off the road
    obs = env.intervene()
    assert obs.shape == env.observation_space.shape
    np.testing.assert_array_equal(obs, env.render())  # what the next step sees
    np.testing.assert_array_equal(obs, env.render_pose(env.car.x, env.car.y, env.car.yaw))
    _, _, te, _, info = env.step(np.zeros(1, np.float32))
    assert not te and abs(info["lateral"]) < 0.2  # back on the centreline


def test_a_failing_policy_drives_on_and_its_rollout_is_cut_at_each_failure() -> None:
    env = LaneFollowEnv(track_seed=3, time_limit_s=31.0)
    r = rollout(lambda obs: 1.0, env, seconds=30.0, seed=5, name="rollout-3")
    assert r.interventions >= 2  # full lock leaves the road again and again, and goes on
    assert len(r.drives) >= r.interventions  # one drive up to each failure, and the rest
    assert env.time_s == pytest.approx(30.0, abs=0.06)  # the clock went on through them
    assert [d.meta["name"] for d in r.drives] == [f"rollout-3-{k}" for k in range(len(r.drives))]
    frames = sum(len(d) for d in r.drives)
    assert 30 * 20 - 2 * r.interventions <= frames <= 30 * 20  # only 1-frame pieces are left out
    for d in r.drives:
        assert np.all(np.diff(d.t) > 0) and d.frames is None
        assert np.all(np.abs(d.theta) <= 1.0)  # the steering driven, after the rate limit
        assert d.meta["driver"] == "policy" and d.meta["track_seed"] == 3


def test_a_rollout_is_the_same_at_the_same_seed() -> None:
    def drive() -> list[np.ndarray]:
        r = rollout(lambda obs: 0.6, LaneFollowEnv(track_seed=4, time_limit_s=11.0), 10.0, seed=1)
        return [d.pose for d in r.drives]

    a, b = drive(), drive()
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
