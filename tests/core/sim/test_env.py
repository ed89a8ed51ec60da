"""The built-in environment: gymnasium's checker, determinism, termination rules."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import backseat.sim  # noqa: F401  (registers the envs)
from backseat.sim.carracing import box2d_available
from backseat.sim.dynamics import CarState, VehicleParams, wheel_positions
from backseat.sim.env import EVAL_SEEDS, NO_PROGRESS_S, TRAIN_SEEDS, Disturbances, LaneFollowEnv

BACKSEAT_IDS = sorted(i for i in gym.registry if i.startswith("backseat/"))


@pytest.mark.parametrize("env_id", BACKSEAT_IDS)
def test_every_registered_env_passes_gymnasiums_checker(env_id):
    if "CarRacing" in env_id and not box2d_available():
        pytest.skip("Box2D is not installed here (gymnasium[box2d]); CarRacing cannot run")
    env = gym.make(env_id, track_seed=1) if "LaneFollow" in env_id else gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


def test_spaces_match_the_paper_setup():
    env = gym.make("backseat/LaneFollow-v0", track_seed=0)
    assert env.action_space == gym.spaces.Box(-1, 1, (1,), np.float32)
    assert env.observation_space.shape == (120, 160, 3)
    assert env.observation_space.dtype == np.uint8
    assert env.unwrapped.vehicle.theta_max_deg == 50.0


def _rollout(seed: int, steps: int = 60, **kw):
    env = LaneFollowEnv(**kw)
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(123)
    frames, infos = [obs], [info]
    for _ in range(steps):
        obs, r, te, tr, info = env.step(rng.uniform(-0.05, 0.05, size=1).astype(np.float32))
        frames.append(obs)
        infos.append(info)
        if te or tr:
            break
    return np.stack(frames), infos


def test_same_seed_same_episode_and_different_seed_differs():
    f1, i1 = _rollout(7)
    f2, i2 = _rollout(7)
    assert np.array_equal(f1, f2)
    assert i1 == i2
    f3, i3 = _rollout(8)
    assert i3[0]["track_seed"] != i1[0]["track_seed"] or i3[0]["s"] != i1[0]["s"]
    assert not np.array_equal(f1[: len(f3)], f3[: len(f1)])


def test_training_and_evaluation_tracks_are_disjoint():
    assert TRAIN_SEEDS[1] <= EVAL_SEEDS[0]
    env = LaneFollowEnv(split="eval", time_limit_s=1)
    _, info = env.reset(seed=0)
    assert EVAL_SEEDS[0] <= info["track_seed"] < EVAL_SEEDS[1]
    env = LaneFollowEnv(split="train", time_limit_s=1)
    _, info = env.reset(seed=0)
    assert TRAIN_SEEDS[0] <= info["track_seed"] < TRAIN_SEEDS[1]


def _brute_force_distance(track, pts):
    """Distance to the centreline polyline by dense sampling of every segment."""
    u = np.linspace(0.0, 1.0, 201)
    a, d = track.centre, track.seg
    dense = (a[:, None, :] + u[None, :, None] * d[:, None, :]).reshape(-1, 2)
    return np.array([np.min(np.hypot(*(dense - p).T)) for p in pts])


def test_on_road_is_the_exact_distance_to_the_centreline():
    env = LaneFollowEnv(track_seed=0, disturbances=None)
    env.reset(seed=0)
    track = env.track
    rng = np.random.default_rng(0)
    s = rng.uniform(0, track.length, 300)
    lat = rng.uniform(-2 * track.half_width, 2 * track.half_width, 300)
    pts = np.array([track.point_at(si, li)[:2] for si, li in zip(s, lat, strict=True)])
    exact = _brute_force_distance(track, pts)
    proj = track.project(pts)
    assert np.allclose(np.abs(proj.lateral), exact, atol=1e-3)
    hinted = track.project(pts[:1], hint=int(proj.index[0]) + 5)
    assert hinted.lateral[0] == pytest.approx(proj.lateral[0])
    clear = np.abs(exact - track.half_width) > 1e-3
    assert np.array_equal(track.on_road(pts)[clear], (exact <= track.half_width)[clear])


def test_off_road_means_all_four_wheels_past_the_road_edge():
    env = LaneFollowEnv(track_seed=0, disturbances=None)
    env.reset(seed=0)
    track, vp = env.track, env.vehicle
    half = vp.track_width_m / 2
    for side in (-1, 1):
        # straddling the edge: the inner wheels on the road, the outer ones off
        x, y, h = track.point_at(100.0, side * (track.half_width + half - 0.3))
        on = track.on_road(wheel_positions(CarState(x=x, y=y, yaw=h), vp))
        assert 0 < on.sum() < 4
        x, y, h = track.point_at(100.0, side * (track.half_width + half + 0.3))
        assert not track.on_road(wheel_positions(CarState(x=x, y=y, yaw=h), vp)).any()


def test_terminates_off_road_and_truncates_at_the_time_limit():
    env = LaneFollowEnv(track_seed=0, time_limit_s=2.0, disturbances=None)
    env.reset(seed=0, options={"lateral": 0.0, "heading": math.radians(25)})
    te = tr = False
    info = {}
    while not (te or tr):
        _, _, te, tr, info = env.step(np.zeros(1, np.float32))
    assert te and info["reason"] == "off_road" and info["wheels_off"] == 4
    env = LaneFollowEnv(track="easy", track_seed=0, time_limit_s=1.0, disturbances=None)
    env.reset(seed=0, options={"lateral": 0.0, "heading": 0.0})
    steps = 0
    te = tr = False
    while not (te or tr):
        _, _, te, tr, info = env.step(np.zeros(1, np.float32))
        steps += 1
    assert tr and not te and info["reason"] == "time_limit" and steps == 20


def test_no_progress_is_a_failure():
    env = LaneFollowEnv(track_seed=0, speed=0.2, disturbances=None)
    env.reset(seed=0, options={"lateral": 0.0, "heading": 0.0})
    te = tr = False
    info = {}
    while not (te or tr):
        _, _, te, tr, info = env.step(np.zeros(1, np.float32))
    assert te and info["reason"] == "no_progress" and info["t"] == pytest.approx(5.0, abs=0.06)


def test_a_car_put_back_on_the_road_gets_the_whole_no_progress_window_again():
    """A safety driver's take-over restarts the no-progress clock: a car that drives on is not
    failed on the next step, and a stuck one fails NO_PROGRESS_S after the take-over."""
    env = LaneFollowEnv(track_seed=0, disturbances=None, time_limit_s=60.0)
    env.reset(seed=0)
    for _ in range(120):  # 6 s, past the first no-progress window
        _, _, te, _, info = env.step(np.zeros(1, np.float32))
        if te:
            env.intervene()
    env.intervene()
    for _ in range(20):  # a second of driving on after the take-over: no failure
        _, _, te, _, info = env.step(np.zeros(1, np.float32))
        assert not te, info["reason"]
    t_stop = info["t"]
    env.intervene()
    env.nominal_speed = 0.2  # now stuck: it fails NO_PROGRESS_S after this take-over
    while not te:
        _, _, te, _, info = env.step(np.zeros(1, np.float32))
    assert info["reason"] == "no_progress"
    assert info["t"] - t_stop == pytest.approx(NO_PROGRESS_S, abs=0.06)


def test_steering_rate_is_limited_and_positive_theta_turns_right():
    env = LaneFollowEnv(track_seed=0, disturbances=None)
    _, info0 = env.reset(seed=0)
    _, _, _, _, info = env.step(np.ones(1, np.float32))
    vp = VehicleParams()
    assert info["theta"] == pytest.approx(vp.steer_rate_deg_s * 0.05 / vp.theta_max_deg)
    for _ in range(5):
        _, _, _, _, info = env.step(np.ones(1, np.float32))
    turned = (info["yaw"] - info0["yaw"] + math.pi) % (2 * math.pi) - math.pi
    assert turned < 0  # clockwise = to the right


def test_disturbances_make_an_uncorrected_car_drift():
    calm = LaneFollowEnv(track_seed=0, disturbances=None)
    windy = LaneFollowEnv(track_seed=0, disturbances=Disturbances(gust_mps=1.0))
    opts = {"lateral": 0.0, "heading": 0.0, "start_s": 0.0}
    calm.reset(seed=3, options=opts)
    windy.reset(seed=3, options=opts)
    th = [calm.vehicle.theta_for_curvature(float(calm.track.curvature[calm.hint]))]
    for _ in range(40):
        _, _, _, _, ic = calm.step(np.array(th, np.float32))
        _, _, _, _, iw = windy.step(np.array(th, np.float32))
    assert iw["lateral"] != pytest.approx(ic["lateral"], abs=0.05)
