"""The paper's demonstrations: scripted optimal, swerve and lane-change drives in its
proportions of minutes, on training-split ``paper-like`` tracks, labeled by the synthetic
backseat driver (the optimal drives get no labels: feedback 1)."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import replace

import numpy as np

from backseat.drive import Drive
from backseat.experiments.parts import LabeledDrive, Render, rendered_by
from backseat.sim.camera import CameraParams
from backseat.sim.demonstrators import OptimalDriver, make_driver
from backseat.sim.env import LaneFollowEnv
from backseat.sim.labeler import Annotator
from backseat.sim.record import record

PAPER_MINUTES = {
    "optimal": 20.0,
    "swerve_left": 10.0,
    "swerve_right": 10.0,
    "lane_change_left": 10.0,
    "lane_change_right": 10.0,
}
"""Minutes of each kind of drive in the paper's data (an hour in all)."""
DEMO_TRACK = "paper-like"


def paper_track_seed(kind_index: int, segment: int) -> int:
    """The track seeds bench/reproduce.py records the paper's drives on."""
    return 1000 * (kind_index + 1) + segment


def record_demo_mix(
    scale: float,
    segment_s: float,
    *,
    track_base: int | None = None,
    seed_base: int = 0,
    labeler: Annotator | None = None,
    log: Callable[[str], None] = lambda _: None,
    progress: Callable[[Iterable[tuple[int, str, int, float]]], Iterable[tuple[int, str, int, float]]]
    | None = None,
    camera: CameraParams | None = None,
    render: Callable[[LaneFollowEnv, Drive, int], Render] | None = None,
) -> list[LabeledDrive]:
    """``scale`` x the paper's minutes of each kind (``PAPER_MINUTES``), in segments of about
    ``segment_s`` seconds, each on its own track: :func:`paper_track_seed` (``track_base``
    None) or ``track_base + 100 * kind + segment``. Segment ``n`` (counted from 1 over all
    kinds) drives with seed ``seed_base + n`` and is labeled by ``labeler`` (default the
    calibrated :class:`Annotator`) with that seed. ``progress`` wraps the segments (a bar);
    ``camera`` is the env's camera; ``render(env, drive, n)`` gives a segment's frames
    (default: ``env`` renders them at the logged poses)."""
    labeler = labeler or Annotator()
    jobs: list[tuple[int, str, int, float]] = []
    for j, (kind, minutes) in enumerate(PAPER_MINUTES.items()):
        total = minutes * 60.0 * scale
        n_seg = max(1, int(round(total / segment_s)))
        jobs += [(j, kind, s, total / n_seg) for s in range(n_seg)]
    raw: list[LabeledDrive] = []
    for n, (j, kind, s, seconds) in enumerate(progress(jobs) if progress else jobs, start=1):
        track_seed = paper_track_seed(j, s) if track_base is None else track_base + 100 * j + s
        seed = seed_base + n
        env = LaneFollowEnv(track=DEMO_TRACK, track_seed=track_seed, time_limit_s=seconds + 1, camera=camera)
        name, _, side = kind.rpartition("_") if kind != "optimal" else ("optimal", "", "")
        driver = OptimalDriver() if kind == "optimal" else make_driver(name, side)
        d = record(driver, env=env, seconds=seconds, seed=seed, frames=False)
        d.meta["name"] = f"{kind}-{track_seed}"
        if d.meta.get("reason") == "off_road":
            log(f"  note: {kind} on track {track_seed} left the road after {d.duration_s:.0f} s (kept)")
        assert env.track is not None
        c = (
            np.zeros(len(d), np.float32)
            if kind == "optimal"
            else replace(labeler, seed=seed).label(d, env.track, env.vehicle)
        )
        raw.append(LabeledDrive(kind, d, c, render(env, d, n) if render else rendered_by(env)))
    return raw
