"""Where and how long to evaluate a model: the settings of an evaluation, declared once
(:func:`backseat.fields.setting`). The API's ``EvalSpec`` is made from this; the runners
(:mod:`backseat.evaluate`, :mod:`backseat.recorded_eval`) take its values as arguments."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from backseat.fields import setting
from backseat.sim.tracks import track_names

Simulator = Literal["auto", "lanefollow", "carracing", "offline", "replay"]
RECORDED_SIMULATORS = ("offline", "replay")
"""Evaluations on a snapshot's recorded drives instead of a simulator (backseat.recorded_eval)."""
INT32_MAX = 2**31 - 1


@dataclass(frozen=True)
class EvalSettings:
    """An evaluation's settings (the trial seeds are spawned from ``seed``)."""

    simulator: Simulator = setting(
        "auto",
        help=(
            "auto: what fits the training data (the built-in simulator for drives recorded in it; "
            "offline and replay for any other drives; all three for a mix); lanefollow: the "
            "built-in LaneFollow-v0; carracing: CarRacing-v3 (Box2D); offline: the model's "
            "steering against the labels of a snapshot's recorded drives; replay: DAVE-2's "
            "closed loop on those drives (needs drives whose camera is known)"
        ),
    )
    track: str = setting(
        "paper-like",
        help=f"built-in simulator: one of {', '.join(track_names())}; CarRacing: 'carracing'",
    )
    track_seed: int | None = setting(
        None, help="a fixed track; null: a new eval-split track per trial", ge=0, le=INT32_MAX
    )
    trials: int = setting(8, help="independent trials (the paper: 8)", ge=1, le=100)
    seed: int = setting(0, help="spawns the per-trial seeds", ge=0, le=INT32_MAX)
    max_seconds: float | None = setting(None, help="cap on each trial (s)", gt=0, le=3600)
    snapshot_id: int | None = setting(
        None,
        help="offline / replay: the snapshot whose recorded drives to use; empty: the model's own",
        ge=1,
    )
    split: Literal["validation", "all"] = setting(
        "validation",
        help=(
            "offline / replay: the frames the model held out when it trained on the snapshot "
            "(validation), or every labeled frame (all: for a snapshot of held-out drives)"
        ),
    )
    video: bool = setting(True, help="record VP8 .webm videos (of the first video_trials trials)")
    video_trials: int = setting(
        1,
        help=(
            "how many trials get a video, from the first: encoding is most of an evaluation's "
            "time (8 videos made it 3-6x slower on 2 cores)"
        ),
        ge=0,
        le=100,
    )
