"""Closed-loop evaluation speed: a PilotNet policy driven one trial at a time against all
trials side by side (one batched forward pass per step), in the same run, and whether the two
give the same results for the same seeds. Target: >= 1,000 steps/s on 2 CPU cores.

    .venv/bin/python bench/eval_speed.py [--trials 8] [--seconds 30] [--threads 2]

Each run also splits a step's time into the network's batched forward pass and the rest (the
simulator and the loop). Tracks are built once before the timed runs (a warm-up evaluation),
so both loops time driving only. Trials run with interventions (the car is put back after each
failure), so every trial drives its whole length whatever the untrained network does.
Writes bench/results/eval_speed.json.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import machine  # noqa: E402


class TimedPolicy:
    """The policy's batched forward passes, timed: the rest of a step is the simulator and the
    loop around it."""

    def __init__(self, policy) -> None:
        self.policy, self.seconds, self.frames = policy, 0.0, 0

    def steer_batch(self, obs):
        t0 = time.perf_counter()
        out = self.policy.steer_batch(obs)
        self.seconds += time.perf_counter() - t0
        self.frames += len(obs)
        return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=30.0, help="simulated seconds per trial")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "eval_speed.json")
    args = ap.parse_args(argv)

    import cv2
    import torch

    from backseat.datasets import PREPROCESS
    from backseat.evaluate import evaluate
    from backseat.nets import build_net
    from backseat.policy import Policy
    from backseat.train import TrainConfig

    torch.set_num_threads(args.threads)
    cv2.setNumThreads(1)
    torch.manual_seed(0)
    policy = Policy(build_net("pilotnet"), TrainConfig(), PREPROCESS["pilotnet"])
    common = dict(
        trials=args.trials,
        seed=0,
        max_seconds=args.seconds,
        interventions=True,
        track="paper-like",
        split="eval",
    )
    evaluate(policy, parallel=args.trials, **common)  # builds (and caches) every trial's track
    runs = {}
    for name, parallel in (("one_at_a_time", 1), ("side_by_side", args.trials)):
        timed = TimedPolicy(policy)
        t0 = time.perf_counter()
        res = evaluate(timed, parallel=parallel, **common)
        wall = time.perf_counter() - t0
        steps = sum(t.steps for t in res.trials)
        runs[name] = {
            "parallel": parallel,
            "steps": steps,
            "wall_s": round(wall, 2),
            "steps_per_s": round(steps / wall, 1),
            "network_ms_per_step": round(timed.seconds / steps * 1e3, 3),
            "rest_ms_per_step": round((wall - timed.seconds) / steps * 1e3, 3),
        }
        runs[name]["trials"] = [
            (t.time_lasted_s, t.distance_m, t.interventions, t.mean_abs_lateral_m) for t in res.trials
        ]
        r = runs[name]
        print(
            f"{name:>14}: {steps} steps in {wall:.1f} s = {steps / wall:.0f} steps/s "
            f"(network {r['network_ms_per_step']:.2f} ms a step, "
            f"simulator and loop {r['rest_ms_per_step']:.2f} ms)",
            flush=True,
        )
    a, b = runs["one_at_a_time"].pop("trials"), runs["side_by_side"].pop("trials")
    identical = a == b
    max_diff = max(abs(x - y) for ra, rb in zip(a, b, strict=True) for x, y in zip(ra, rb, strict=True))
    doc = {
        "when": time.strftime("%Y-%m-%d %H:%M:%S"),
        "load_avg_1min": os.getloadavg()[0],
        "machine": machine(),
        "args": vars(args) | {"out": str(args.out)},
        "runs": runs,
        "speedup": round(runs["side_by_side"]["steps_per_s"] / runs["one_at_a_time"]["steps_per_s"], 2),
        "identical_results": identical,
        "max_abs_difference": max_diff,
    }
    print(f"speed-up {doc['speedup']}x; results identical: {identical} (max difference {max_diff:.3g})")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
