"""The synthetic intervener (backseat.sim.intervener) drives the product's drive-along state
machine: it keeps a bad model on the road, takes over after its reaction delay, hands back
after recovering, and approves the frames it lets be."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from backseat.sim.drive_along import DriveAlong, TakeoverSettings
from backseat.sim.intervener import INTERVENER_PRESETS, Intervener
from backseat.sim.live import LiveDrive


def straight(obs: np.ndarray) -> float:
    """A model that never steers: it leaves the road at the first bend."""
    return 0.0


def run(preset: str, seconds: float = 30.0, seed: int = 0, policy=straight):
    iv = INTERVENER_PRESETS[preset]
    da = DriveAlong(LiveDrive(track="paper-like", seed=seed, time_limit_s=seconds), TakeoverSettings())
    watch = iv.watch(da)
    watch.seen = []  # what the car was doing when the person looked, step by step
    while not da.ended:
        info = da.live.info
        watch.seen.append((abs(info["lateral"]), abs(math.degrees(info["heading_error"]))))
        stick, button = watch.inputs()
        da.step(policy(da.live.obs), stick, button)
    return da, watch


def test_alone_the_model_leaves_the_road():
    live = LiveDrive(track="paper-like", seed=0, time_limit_s=30)
    while not live.step(0.0):
        pass
    assert live.reason == "off_road"


@pytest.mark.parametrize("preset", ["prompt", "human-like"])
def test_the_intervener_keeps_a_bad_model_on_the_road(preset):
    da, watch = run(preset)
    assert da.live.reason == "time_limit"
    kinds = da.kinds()
    assert da.takeovers() >= 2 and "approved" in kinds
    assert "nudge" not in kinds  # it watches with the stick at rest
    # the person steered exactly while the intervener was steering or handing back
    steering = [p in ("steering", "handing_back") for p in watch.phases]
    assert steering == [r.who == "person" for r in da.records]
    # every wrong moment seen led to a takeover (but one the drive ended before)
    assert len(watch.wrong_at) - (watch.phase == "reacting") == da.takeovers()


def test_takeover_comes_after_the_reaction_delay():
    for preset, lo, hi in [("prompt", 0, 0), ("human-like", 10, 16)]:  # steps at 20 Hz
        da, watch = run(preset)
        who = [r.who for r in da.records]
        starts = [i for i in range(len(who)) if who[i] == "person" and (i == 0 or who[i - 1] == "model")]
        delays = [s - w for s, w in zip(starts, watch.wrong_at, strict=False)]
        assert all(lo <= d <= hi for d in delays), (preset, delays)
        # the person saw it going wrong on the first frame past a bound, not before
        iv = INTERVENER_PRESETS[preset]
        past = [lat > iv.takeover_lateral_m or head > iv.takeover_heading_deg for lat, head in watch.seen]
        for w in watch.wrong_at:
            assert past[w] and not past[w - 1]
    human = INTERVENER_PRESETS["human-like"]
    assert (human.delay_s, human.delay_s + human.delay_spread_s) == (0.5, 0.8)


def test_hand_back_waits_for_recovery_and_the_hold():
    da, watch = run("prompt")
    iv = INTERVENER_PRESETS["prompt"]
    who = [r.who for r in da.records]
    hold = round(da.settings.hold_s * 20)
    # every hand-back: the button was released `hold` steps before the model steered again
    for i in range(1, len(who)):
        if who[i] == "model" and who[i - 1] == "person":
            assert watch.phases[i - 1] == "handing_back"
            assert all(p == "handing_back" for p in watch.phases[i - hold : i])
    # the takeover frames' labels are the expert's steering minus the model's (0 here)
    labels = da.labels()
    applied = np.asarray([r.applied_theta for r in da.records])
    person = np.asarray(who) == "person"
    np.testing.assert_allclose(labels[person], applied[person] * 50.0, rtol=1e-6)
    assert iv.recovered_s == 0.5


def test_a_good_model_is_left_alone():
    live = LiveDrive(track="paper-like", seed=0, time_limit_s=20)
    from backseat.sim.demonstrators import make_driver

    expert = make_driver("optimal").bind(live.env)
    da = INTERVENER_PRESETS["human-like"].drive_along(expert, live)
    assert da.takeovers() == 0 and set(da.kinds()) == {"approved"}


def test_same_seed_same_drive_along():
    a, _ = run("human-like", seconds=15)
    b, _ = run("human-like", seconds=15)
    assert a.kinds() == b.kinds() and np.array_equal(a.labels(), b.labels())


def test_bad_parameters_name_the_field():
    with pytest.raises(ValueError, match="delay_s"):
        Intervener(delay_s=-0.1)
    with pytest.raises(ValueError, match="takeover_lateral_m"):
        Intervener(takeover_lateral_m=math.nan)
    with pytest.raises(ValueError, match="recovered_lateral_m"):
        replace(Intervener(), recovered_lateral_m=2.0)


def test_the_nudging_intervener_corrects_a_sluggish_model_without_steering_it():
    live = LiveDrive(track="paper-like", seed=3, time_limit_s=30)
    from backseat.sim.demonstrators import make_driver

    expert = make_driver("optimal").bind(live.env)
    sluggish = lambda obs: 0.6 * expert(obs)  # noqa: E731 - under-steers in every bend
    da = INTERVENER_PRESETS["human-like-nudging"].drive_along(sluggish, live)
    kinds, labels = da.kinds(), da.labels()
    nudges = [i for i, k in enumerate(kinds) if k == "nudge"]
    assert da.takeovers() == 0 and len(nudges) > 50
    for i in nudges:
        r = da.records[i]
        assert r.applied_theta == r.model_theta  # recorded, never applied
        assert abs(labels[i]) <= da.settings.threshold * da.settings.nudge_range_deg + 1e-4
    # more steering into the bend: the nudges have the sign of the model's steering 0.8 s before
    model = np.asarray([r.model_theta for r in da.records])
    delay = 16  # 0.8 s at 20 Hz
    late = [i for i in nudges if i >= delay and abs(model[i - delay]) > 0.05]
    agree = np.mean([np.sign(labels[i]) == np.sign(model[i - delay]) for i in late])
    assert agree > 0.8
    # the same model driven along by the preset that does not nudge: every frame approved
    live2 = LiveDrive(track="paper-like", seed=3, time_limit_s=30)
    expert2 = make_driver("optimal").bind(live2.env)
    plain = INTERVENER_PRESETS["human-like"].drive_along(lambda obs: 0.6 * expert2(obs), live2)
    assert set(plain.kinds()) == {"approved"}
