"""Calibrate the synthetic backseat driver against the paper authors' real labels.

Records the four scripted drives (swerve and lane change, left and right) on the authors'
own track (``reneg-unity``, rebuilt from their logged poses and driven in their direction, at
their speed), labels each with the default :class:`~backseat.sim.labeler.Annotator` (with the
authors' 5° dead zone), computes feedback the paper's way (eps 5°, normalized by the largest
|c|) and prints the share of negative feedback and the mean |c| outside the dead zone beside
the same numbers computed from the authors' own columns.

    .venv/bin/python -m bench.calibrate_labeler [--seconds 120] [--json PATH]

Needs the authors' files in ``../shared/data/reneg-authors`` (not shipped with the project).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np

from backseat.drive import Drive
from backseat.feedback import compute_feedback, feedback_summary
from backseat.sim.demonstrators import make_driver
from backseat.sim.env import LaneFollowEnv
from backseat.sim.labeler import Annotator
from backseat.sim.record import record
from backseat.sim.reneg_unity import MPH, load_authors_drives

EPS_DEG = 5.0
KINDS = (("swerve", "left"), ("swerve", "right"), ("lane_change", "left"), ("lane_change", "right"))
AUTHORS_SPEED_MPH = 15.2
"""The authors' logged speed (≈ 6.8 m/s)."""
SWERVE_LIKE_AUTHORS: dict[str, dict[str, float]] = {
    "left": {"period_s": 4.5, "inner_m": 0.0, "outer_m": 2.6},
    "right": {"period_s": 4.5, "inner_m": 0.5, "outer_m": 2.6},
}
"""The authors' swerves, measured on their logged poses: a period of about 4–5 s out to about
2.6 m from the middle; on the left they came back to the middle (5th percentile of the
offset 0.0 m), on the right to about 0.5 m (their road is wider than the procedural tracks
the demonstrator's defaults are made for)."""
CRITERION_PP = 5.0


def _stats(theta: np.ndarray, c: np.ndarray) -> dict[str, float]:
    f = compute_feedback(theta, c, eps_deg=EPS_DEG, normalize="max")
    s = feedback_summary(f)
    out = np.abs(c) > EPS_DEG
    return {
        "negative": s["negative"],
        "positive": s["positive"],
        "mean_abs_c_outside_eps_deg": float(np.abs(c[out]).mean()) if out.any() else 0.0,
        "share_outside_eps": float(out.mean()),
        "n": int(len(c)),
    }


def authors_stats(data_dir: str | None = None) -> dict[str, dict[str, float]]:
    """Per drive kind, the authors' own feedback shares from their columns 3 and 4."""
    drives = load_authors_drives(data_dir)
    return {
        f"{kind}_{side}": _stats(drives[f"{kind}_{side}"].theta, drives[f"{kind}_{side}"].correction_deg)
        for kind, side in KINDS
    }


def record_drives(seconds: float, seed: int = 1) -> dict[str, Drive]:
    """The four scripted drives on reneg-unity (telemetry only)."""
    env = LaneFollowEnv(track="reneg-unity", time_limit_s=seconds, speed=AUTHORS_SPEED_MPH * MPH)
    out = {}
    for kind, side in KINDS:
        params = SWERVE_LIKE_AUTHORS[side] if kind == "swerve" else {}
        out[f"{kind}_{side}"] = record(
            make_driver(kind, side, **params), env=env, seconds=seconds, seed=seed, frames=False
        )
    return out


def calibrate(seconds: float = 120.0, seed: int = 1, annotator: Annotator | None = None) -> dict[str, Any]:
    """Ours beside the authors' per drive kind, plus the annotator and demonstrator settings."""
    ann = annotator or replace(Annotator(), deadzone_deg=EPS_DEG)
    authors = authors_stats()
    drives = record_drives(seconds, seed)
    env = LaneFollowEnv(track="reneg-unity")
    assert env.track is not None
    rows: dict[str, dict[str, Any]] = {}
    for name, drive in drives.items():
        ours: dict[str, Any] = {**_stats(drive.theta, ann.label(drive, env.track))}
        ours["reason"] = drive.meta["reason"]
        rows[name] = {
            "ours": ours,
            "authors": authors[name],
            "negative_diff_pp": 100 * (ours["negative"] - authors[name]["negative"]),
        }
    return {
        "annotator": asdict(ann),
        "swerve_params": SWERVE_LIKE_AUTHORS,
        "lane_change_params": "defaults",
        "track": "reneg-unity",
        "speed_mps": AUTHORS_SPEED_MPH * MPH,
        "seconds_per_drive": seconds,
        "seed": seed,
        "feedback": {"eps_deg": EPS_DEG, "normalize": "max"},
        "criterion_pp": CRITERION_PP,
        "kinds": rows,
        "all_within": all(abs(r["negative_diff_pp"]) <= CRITERION_PP for r in rows.values()),
    }


def table(result: dict[str, Any]) -> str:
    lines = [
        f"{'drive':<18} {'neg ours':>9} {'neg authors':>12} {'diff pp':>8} "
        f"{'|c|>5 ours':>11} {'|c|>5 authors':>14} {'out ours':>9} {'out authors':>12}"
    ]
    for name, r in result["kinds"].items():
        o, a = r["ours"], r["authors"]
        lines.append(
            f"{name:<18} {o['negative']:>9.3f} {a['negative']:>12.3f} {r['negative_diff_pp']:>+8.1f} "
            f"{o['mean_abs_c_outside_eps_deg']:>10.1f}° {a['mean_abs_c_outside_eps_deg']:>13.1f}° "
            f"{o['share_outside_eps']:>9.2f} {a['share_outside_eps']:>12.2f}"
        )
    lines.append(f"all within {result['criterion_pp']:.0f} pp: {result['all_within']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    ap.add_argument("--seconds", type=float, default=120.0, help="simulated seconds per drive")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", default="bench/results/labeler_calibration.json")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    result = calibrate(args.seconds, args.seed)
    result["wall_s"] = round(time.perf_counter() - t0, 1)
    print(table(result))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.json}", file=sys.stderr)
    return 0 if result["all_within"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
