"""What the synthetic intervener's presets do when they drive along (backseat.sim.intervener).

Drives along with stand-in models that go wrong in the ways a weak model does (one that never
steers and leaves the road at the first bend; the scripted swerve and lane-change drivers, whose
excursions of 2 m and more pass the takeover bound) on training-split ``paper-like`` tracks, and
measures per preset:

- the reaction: seconds from the first frame past a takeover bound to the first frame the person
  steered, against the published figure the preset stands for (``human-like``: 0.5–0.8 s, Green
  2000's fully aware perception-reaction time; ``prompt``: 0);
- takeovers per minute, the share of frames the person steered and approved, how far off the
  middle the car got (the worst |lateral| of each drive-along) and whether it left the road.

    .venv/bin/python -m bench.calibrate_intervener [--seconds 60] [--tracks 4] [--json PATH]

Writes ``bench/results/intervener_calibration.json`` by default.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from backseat.sim.demonstrators import make_driver  # noqa: E402
from backseat.sim.drive_along import DriveAlong, TakeoverSettings  # noqa: E402
from backseat.sim.intervener import INTERVENER_PRESETS  # noqa: E402
from backseat.sim.live import LiveDrive  # noqa: E402
from bench.machine import machine  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MODELS = ("straight", "swerve-left", "lane-change-right")
PUBLISHED_REACTION_S = {"prompt": (0.0, 0.0), "human-like": (0.5, 0.8)}
"""The reaction each preset stands for (see backseat.sim.intervener's docstring for the source)."""
TRACK_SEEDS = 400_000
"""Track seeds of the calibration drives (400000 + i): none of the benchmark's."""


def stand_in(name: str, live: LiveDrive) -> Any:
    if name == "straight":
        return lambda obs: 0.0
    kind, _, side = name.rpartition("-")
    return make_driver(kind, side).bind(live.env)


def drive(preset: str, model: str, track_seed: int, seconds: float) -> dict[str, Any]:
    live = LiveDrive(track="paper-like", seed=track_seed, time_limit_s=seconds)
    iv = replace(INTERVENER_PRESETS[preset], seed=track_seed)
    da = DriveAlong(live, TakeoverSettings())
    watch = iv.watch(da)
    policy = stand_in(model, live)
    lateral = []
    while not da.ended:
        lateral.append(abs(float(live.info["lateral"])))
        stick, button = watch.inputs()
        da.step(float(policy(live.obs)), stick, button)
    who = [r.who for r in da.records]
    starts = [i for i in range(len(who)) if who[i] == "person" and (i == 0 or who[i - 1] == "model")]
    reactions = [(s - w) / live.fps for s, w in zip(starts, watch.wrong_at, strict=False)]
    minutes = len(who) / live.fps / 60.0
    kinds = da.kinds()
    return {
        "preset": preset,
        "model": model,
        "track_seed": track_seed,
        "reason": live.reason,
        "minutes": round(minutes, 3),
        "takeovers": da.takeovers(),
        "takeovers_per_min": round(da.takeovers() / minutes, 2),
        "takeover_share": round(kinds.count("takeover") / len(kinds), 4),
        "approved_share": round(kinds.count("approved") / len(kinds), 4),
        "reaction_s": reactions,
        "worst_lateral_m": round(max(lateral), 2),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="seconds per drive-along")
    ap.add_argument("--tracks", type=int, default=4, help="tracks per stand-in model")
    ap.add_argument("--json", type=Path, default=ROOT / "bench" / "results" / "intervener_calibration.json")
    args = ap.parse_args(argv)
    runs = [
        drive(preset, model, TRACK_SEEDS + i, args.seconds)
        for preset in INTERVENER_PRESETS
        for model in MODELS
        for i in range(args.tracks)
    ]
    presets: dict[str, Any] = {}
    for preset in INTERVENER_PRESETS:
        mine = [r for r in runs if r["preset"] == preset]
        reactions = np.asarray([x for r in mine for x in r["reaction_s"]])
        lo, hi = PUBLISHED_REACTION_S[preset]
        presets[preset] = {
            "published_reaction_s": [lo, hi],
            "reaction_s": {
                "n": int(len(reactions)),
                "mean": float(reactions.mean()),
                "min": float(reactions.min()),
                "max": float(reactions.max()),
            },
            "reaction_within_published": bool(lo - 1e-9 <= reactions.min() and reactions.max() <= hi + 1e-9),
            "takeovers_per_min": float(np.mean([r["takeovers_per_min"] for r in mine])),
            "takeover_share": float(np.mean([r["takeover_share"] for r in mine])),
            "left_the_road": sum(r["reason"] != "time_limit" for r in mine),
            "worst_lateral_m": max(r["worst_lateral_m"] for r in mine),
            "per_model": {
                m: {
                    "takeovers_per_min": float(
                        np.mean([r["takeovers_per_min"] for r in mine if r["model"] == m])
                    ),
                    "takeover_share": float(np.mean([r["takeover_share"] for r in mine if r["model"] == m])),
                    "worst_lateral_m": max(r["worst_lateral_m"] for r in mine if r["model"] == m),
                }
                for m in MODELS
            },
        }
        p = presets[preset]
        print(
            f"{preset}: reaction {p['reaction_s']['mean']:.2f} s ({p['reaction_s']['min']:.2f}–"
            f"{p['reaction_s']['max']:.2f}, published {lo:g}–{hi:g}) over {p['reaction_s']['n']} takeovers; "
            f"{p['takeovers_per_min']:.1f} takeovers/min, {p['takeover_share']:.0%} of frames steered, "
            f"worst |lateral| {p['worst_lateral_m']:.2f} m, left the road {p['left_the_road']} times"
        )
    doc = {
        "format": "backseat-intervener-calibration/1",
        "command": "python -m bench.calibrate_intervener " + " ".join(sys.argv[1:] if argv is None else argv),
        "seconds": args.seconds,
        "tracks": args.tracks,
        "models": list(MODELS),
        "presets": {
            name: {**presets[name], "intervener": iv.describe()} for name, iv in INTERVENER_PRESETS.items()
        },
        "runs": runs,
        "machine": machine(),
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(doc, indent=1) + "\n")
    assert all(math.isfinite(p["takeover_share"]) for p in presets.values())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
