"""Testing an experiment's policy on held-out tracks: the closed-loop trials of
``backseat.evaluate`` on a preset's evaluation split (optionally under a covariate-shift
condition) or on reneg-unity, with where each failure happened."""

from __future__ import annotations

from typing import Any

import numpy as np

from backseat.evaluate import EvaluationResult, evaluate
from backseat.sim.conditions import CONDITIONS
from backseat.sim.env import LaneFollowEnv, make_track
from backseat.sim.reneg_unity import UNITY_SPEED_MPS
from backseat.sim.track import Track


def _smoothed_curvature(track: Track, window_m: float = 10.0) -> np.ndarray:
    k = max(1, int(round(window_m / float(np.median(track.seg_len)))))
    c = np.concatenate([track.curvature[-k:], track.curvature, track.curvature[:k]])
    return np.convolve(c, np.ones(k) / k, mode="same")[k:-k]


_TRACKS: dict[tuple[str, int], tuple[Track, np.ndarray]] = {}
"""Tracks (and their smoothed curvature) failures were located on, built once each."""


def failure_location(trial: dict[str, Any], reneg_track: Track | None) -> str:
    """Where a failure happened: 'corner, outside' (under-steered: ran wide),
    'corner, inside' (over-steered), 'straight', or the failure reason."""
    if trial["reason"] == "time_limit":
        return "none"
    if trial["reason"] != "off_road":
        return str(trial["reason"])
    key = (str(trial.get("track")), int(trial.get("track_seed") or 0))
    if key not in _TRACKS:
        track = reneg_track if key[0] == "reneg-unity" and reneg_track is not None else make_track(*key)
        _TRACKS[key] = (track, _smoothed_curvature(track))
    track, curv = _TRACKS[key]
    p = track.project(np.array([trial["end_xy"]], dtype=np.float64))
    i = int(p.index[0])
    back = int(round(20.0 / float(np.median(track.seg_len))))
    window = curv[(i - np.arange(back)) % len(curv)]
    kmax = window[np.argmax(np.abs(window))]
    if abs(kmax) < 1.0 / 40.0:  # no corner tighter than 40 m radius in the last 20 m
        return "straight"
    # left turn (k > 0): running wide means ending right of the road (lateral > 0)
    outside = (kmax > 0) == (float(p.lateral[0]) > 0)
    return "corner, outside" if outside else "corner, inside"


def summarize_eval(res: EvaluationResult, reneg_track: Track | None) -> dict[str, Any]:
    """The evaluation as JSON, each trial with its failure's location."""
    d = res.to_dict()
    for t in d["trials"]:
        t["location"] = failure_location(t, reneg_track)
    return d


def run_eval(
    policy: Any, where: str, trials: int, seed: int, cap: float, reneg_track: Track | None
) -> dict[str, Any]:
    """``trials`` seeded trials of at most ``cap`` seconds. ``where``: 'reneg-unity' (at the
    authors' speed), a track preset (its evaluation split), or '<preset>@<condition>' (a
    covariate-shift condition of backseat.sim.conditions on the preset's tracks)."""
    if where == "reneg-unity":
        res = evaluate(
            policy,
            lambda: LaneFollowEnv(track="reneg-unity", speed=UNITY_SPEED_MPS, time_limit_s=cap),
            trials=trials,
            seed=seed,
        )
    else:
        preset, _, condition = where.partition("@")
        extra: dict[str, Any] = {"disturbances": CONDITIONS[condition].disturbances} if condition else {}
        res = evaluate(
            policy, trials=trials, seed=seed, track=preset, split="eval", time_limit_s=cap, **extra
        )
    return summarize_eval(res, reneg_track)
