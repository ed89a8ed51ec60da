"""The named-track registry: one builder per name, read by the environment and the labeler."""

from __future__ import annotations

import numpy as np
import pytest

from backseat.sim import reneg_unity as ru
from backseat.sim.env import LaneFollowEnv, make_track
from backseat.sim.track import PRESETS
from backseat.sim.tracks import build_track, get_track, register_track, track_names
from tests.conftest import need


def test_every_preset_and_the_authors_track_is_named() -> None:
    assert track_names() == (*PRESETS, "reneg-unity")
    assert all(get_track(p).seeded for p in PRESETS) and not get_track("reneg-unity").seeded


def test_a_preset_builds_one_track_per_seed() -> None:
    a, b = build_track("paper-like", 3), build_track("paper-like", 4)
    assert not np.array_equal(a.centre, b.centre)
    assert np.array_equal(make_track("paper-like", 3).centre, a.centre)


def test_an_unknown_track_names_the_known_ones() -> None:
    with pytest.raises(ValueError, match="'moon' is not one of easy, paper-like, hard, reneg-unity"):
        LaneFollowEnv(track="moon")
    with pytest.raises(ValueError, match="registered twice"):
        register_track("easy", lambda seed: build_track("hard", seed), seeded=True, description="")


def test_the_authors_track_is_built_by_the_one_environment() -> None:
    need(ru.default_data_dir().is_dir(), f"{ru.default_data_dir()} is missing (the authors' labels)")
    env = LaneFollowEnv(track="reneg-unity", time_limit_s=1.0)
    _, info = env.reset(seed=0)
    assert info["track"] == "reneg-unity" and env.track is ru.reneg_unity_track()


def test_the_web_offers_exactly_the_registered_tracks() -> None:
    schemas = pytest.importorskip("backend.schemas.jobs", reason="the server extra is not installed")
    assert tuple(schemas.TRACKS) == track_names()
