"""The CarRacing-v3 adapter ``backseat/CarRacingFourWheel-v0`` (skipped without Box2D/pygame)."""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # headless pygame

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

import backseat.sim  # noqa: E402, F401  (registers the envs)
from backseat.sim import CARRACING_ID  # noqa: E402
from backseat.sim.carracing import CarRacingFourWheel, box2d_available  # noqa: E402

pytestmark = pytest.mark.skipif(
    not box2d_available(), reason="Box2D/pygame not installed (pip install 'gymnasium[box2d]')"
)


class Pursuit:
    """Pure pursuit toward a point ``ahead`` metres along the road at ``lateral`` (right +)."""

    def __init__(self, lateral: float = 0.0, ahead: float = 8.0) -> None:
        self.lateral = lateral
        self.ahead = ahead

    def bind(self, env) -> None:
        self.env = env.unwrapped

    def __call__(self, obs) -> float:
        e = self.env
        x, y, yaw, _ = e.pose()
        s = float(e.track.project(np.array([[x, y]]), hint=e._hint).s[0])
        tx, ty, _ = e.track.point_at(s + self.ahead, self.lateral)
        a = np.angle(np.exp(1j * (np.arctan2(ty - y, tx - x) - yaw)))
        return float(np.clip(3.0 * a, -1.0, 1.0))


def test_registered_id_makes_the_adapter():
    # gymnasium's checker runs on it in test_env.py (every registered id)
    env = gym.make(CARRACING_ID)
    assert isinstance(env.unwrapped, CarRacingFourWheel)
    assert env.observation_space.shape == (120, 160, 3) and env.action_space.shape == (1,)
    assert env.render_mode is None and env.unwrapped.fps == 50.0
    env.close()


def test_topdown_observation_passes_the_checker_and_front_view_skips_pygame_drawing():
    env = CarRacingFourWheel(observation="topdown")
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=1)
    assert obs.shape == (96, 96, 3) and obs.dtype == np.uint8 and obs.std() > 0
    env.close()
    front = CarRacingFourWheel()
    front.reset(seed=1)
    front.step(np.zeros(1, np.float32))
    assert front.carracing.state is None  # CarRacing's own 96x96 image was never drawn
    front.close()


def test_same_seed_same_episode_other_seed_other_track():
    def run(seed: int):
        env = CarRacingFourWheel()
        obs, info = env.reset(seed=seed)
        frames, infos = [obs], [info]
        policy = Pursuit(lateral=2.0)
        policy.bind(env)
        for _ in range(60):
            obs, r, term, trunc, info = env.step(np.array([policy(obs)], np.float32))
            frames.append(obs)
            infos.append({**info, "r": r, "term": term, "trunc": trunc})
        env.close()
        return np.stack(frames), infos, env.track.centre.copy()

    f1, i1, c1 = run(11)
    f2, i2, c2 = run(11)
    assert np.array_equal(f1, f2) and i1 == i2 and np.array_equal(c1, c2)
    _, _, c3 = run(12)
    assert c3.shape != c1.shape or not np.allclose(c3, c1)


def test_front_view_looks_like_a_road_then_grass_when_off_it():
    env = CarRacingFourWheel()
    obs, _ = env.reset(seed=3)
    h, w, _ = obs.shape
    sky = obs[:10].reshape(-1, 3).mean(0)
    road = np.median(obs[-20:, w // 4 : 3 * w // 4].reshape(-1, 3), axis=0)  # (the centre dash aside)
    assert sky[2] > sky[0] + 40  # blue sky on top
    assert abs(road[0] - road[1]) < 12 and 50 < road.mean() < 110  # grey asphalt under the car
    x, y, h_road = env.track.point_at(0.0, 30.0)  # far right of the road, looking along it
    grass = env.render_pose(x, y, h_road)[-20:].reshape(-1, 3).mean(0)
    assert grass[1] > grass[0] + 30 and grass[1] > grass[2] + 30
    env.close()


def test_four_wheel_rule_ends_only_when_all_four_wheels_are_off():
    env = CarRacingFourWheel(target_speed=15.0)
    obs, info = env.reset(seed=5)
    policy = Pursuit(lateral=env.track.half_width)  # ride the right edge: 2 wheels off
    policy.bind(env)
    seen: list[int] = []
    hw = env.track.half_width
    for _ in range(200):
        obs, _, term, trunc, info = env.step(np.array([policy(obs)], np.float32))
        seen.append(info["wheels_off"])
        assert not term and not trunc and info["reason"] is None
        for wheel in env.car.wheels:  # tile contacts agree with the road geometry
            lat = abs(float(env.track.project(np.array([wheel.position])).lateral[0]))
            assert (lat > hw - 0.8) if len(wheel.tiles) == 0 else (lat < hw + 0.8)
    assert set(seen) >= {0, 1, 2} and max(seen) < 4
    policy.lateral = 20.0  # now leave the road
    for _ in range(300):
        obs, reward, term, trunc, info = env.step(np.array([policy(obs)], np.float32))
        if term:
            break
        assert info["wheels_off"] < 4
        seen.append(info["wheels_off"])
    assert 3 in seen  # three wheels off did not end it either
    assert term and info["reason"] == "off_road" and info["wheels_off"] == 4 and reward < -50
    env.close()


def test_evaluate_runs_policies_on_carracing():
    from backseat.evaluate import evaluate

    res = evaluate(Pursuit(), lambda: gym.make(CARRACING_ID), trials=2, seed=0, max_seconds=3.0)
    assert [t.reason for t in res.trials] == ["time_limit", "time_limit"]
    assert all(t.time_lasted_s == pytest.approx(3.0) and t.distance_m > 40 for t in res.trials)
    assert all(t.track == "carracing" and t.steps == 150 for t in res.trials)
    assert res.trials[0].track_seed != res.trials[1].track_seed  # independent trials
    assert "time lasted 3.0" in str(res)

    res = evaluate(lambda obs: 1.0, CarRacingFourWheel, trials=1, max_seconds=20.0)
    assert res.trials[0].reason == "off_road" and res.trials[0].time_lasted_s < 20.0

    res = evaluate(lambda obs: 1.0, CarRacingFourWheel, trials=1, max_seconds=8.0, interventions=True)
    t = res.trials[0]
    assert t.interventions >= 1 and t.reason == "off_road" and t.steps == 400
