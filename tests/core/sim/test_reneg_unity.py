"""reneg-unity: the authors' track rebuilt from their logged poses, and replay of their drives."""

from __future__ import annotations

import numpy as np
import pytest

from backseat.sim import reneg_unity as ru
from backseat.sim.env import LaneFollowEnv
from tests.conftest import need


@pytest.fixture(scope="module")
def drives():
    need(ru.default_data_dir().is_dir(), f"{ru.default_data_dir()} is missing (the authors' labels)")
    return ru.load_authors_drives()


def test_track_contains_every_logged_pose(drives) -> None:
    track = ru.reneg_unity_track()
    assert 1000 < track.length < 1300  # one lap of the authors' Unity track
    for name in ru.DRIVE_FILES:
        d = ru.to_sim_drive(drives[name])
        lat = track.project(d.pose[:, :2].astype(np.float64)).lateral
        # the drives never left the road, and the left drives stay left of the middle on average
        assert np.all(np.abs(lat) < track.half_width)
        assert (lat.mean() < 0) == name.endswith("left")


def test_yaw_and_steering_conventions(drives) -> None:
    d = ru.to_sim_drive(drives["swerve_left"])
    v = np.diff(d.pose[:, :2], axis=0)
    heading = np.arctan2(v[:, 1], v[:, 0])
    err = np.angle(np.exp(1j * (heading - d.pose[:-1, 2])))
    assert np.median(np.abs(err)) < 0.1
    # positive theta steers right: the car turns clockwise (yaw decreases)
    dyaw = np.angle(np.exp(1j * np.diff(d.pose[:, 2])))
    assert np.corrcoef(d.theta[:-1], dyaw)[0, 1] < -0.9
    assert 6.0 < float(np.median(d.speed)) < 7.5  # 15.2 mph


def test_env_and_replay(drives) -> None:
    env = LaneFollowEnv(track="reneg-unity", time_limit_s=2.0)
    obs, info = env.reset(seed=0)
    assert obs.shape == (120, 160, 3) and info["track"] == "reneg-unity"
    frames = ru.replay_frames(env, ru.to_sim_drive(drives["lane_change_right"]), np.array([0, 100]))
    assert frames.shape == (2, 120, 160, 3) and frames.std() > 5
