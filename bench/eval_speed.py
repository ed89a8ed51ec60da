"""Closed-loop evaluation speed: a PilotNet policy driven one trial at a time against all
trials side by side (one batched forward pass per step), in the same run, and the levers for
a faster step side by side: the forward pass on eager torch against onnxruntime (the policy's
``inference`` option), at the batch of trials asked for and at a larger one. Target: >= 1,000
steps/s on 2 CPU cores, and >= 0.8 of the floor-derived ceiling.

    nice -n 10 .venv/bin/python bench/eval_speed.py [--trials 8] [--large 32] [--seconds 30] [--threads 2]

Each run splits a step's time into the network's batched forward pass and the rest (the
simulator and the loop). Beside each run, the floor measured in the same run: the forward pass
alone at that batch (on the run's own frames) and the simulator and loop alone (the same
trials replayed from the run's recorded steering, no network), their ceiling
1 / (forward + simulator) per step and the ratio achieved / ceiling. The machine's state is a
fixed reference loop's time (``bench.timing.reference_loop_ms``) and the load average, before
and after. Tracks are built once before the timed runs (a warm-up evaluation). Trials run with
interventions (the car is put back after each failure), so every trial drives its whole length
whatever the untrained network does. Every path's trials must equal eager torch's within 1e-4
(asserted). Writes bench/results/eval_speed.json.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import machine  # noqa: E402
from bench.timing import Replay, Timed, forward_alone_s_per_frame, reference_loop_ms  # noqa: E402

TOLERANCE = 1e-4
"""How far any path's trials may differ from eager torch's (time lasted, distance, ...)."""


def trial_rows(res: Any) -> list[tuple[float, ...]]:
    return [(t.time_lasted_s, t.distance_m, t.interventions, t.mean_abs_lateral_m) for t in res.trials]


def max_difference(a: list[tuple[float, ...]], b: list[tuple[float, ...]]) -> float:
    return max(abs(x - y) for ra, rb in zip(a, b, strict=True) for x, y in zip(ra, rb, strict=True))


def paths(policy: Any) -> dict[str, Any]:
    """The forward passes to compare, by name: eager torch (already in inference_mode) and,
    where installed, onnxruntime on the same network."""
    from backseat.policy import Policy, ort_available

    out = {"torch": policy}
    if ort_available():
        out["onnxruntime"] = Policy(policy.net, policy.config, policy.preprocess, inference="onnxruntime")
    return out


def run(steer: Any, parallel: int, common: dict[str, Any], evaluate: Any, keep_inputs: int = 0):
    timed = Timed(steer.steer_batch, keep_inputs=keep_inputs)
    t0 = time.perf_counter()
    res = evaluate(timed, parallel=parallel, **common)
    wall = time.perf_counter() - t0
    steps = sum(t.steps for t in res.trials)
    row = {
        "parallel": parallel,
        "steps": steps,
        "wall_s": round(wall, 2),
        "steps_per_s": round(steps / wall, 1),
        "network_ms_per_step": round(timed.seconds / steps * 1e3, 3),
        "rest_ms_per_step": round((wall - timed.seconds) / steps * 1e3, 3),
    }
    return row, res, timed


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--large", type=int, default=32, help="the larger batch of trials (0: none)")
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

    torch.set_num_threads(args.threads)
    cv2.setNumThreads(1)
    torch.manual_seed(0)
    from backseat.train import TrainConfig

    policy = Policy(build_net("pilotnet"), TrainConfig(), PREPROCESS["pilotnet"], inference="torch")
    forwards = paths(policy)
    common = dict(seed=0, max_seconds=args.seconds, interventions=True, track="paper-like", split="eval")
    state_before = {"reference_loop_ms": reference_loop_ms(), "load_avg_1min": round(os.getloadavg()[0], 2)}
    batches = [args.trials] + ([args.large] if args.large > args.trials else [])
    evaluate(policy, trials=max(batches), parallel=max(batches), **common)  # builds every track
    for steer in forwards.values():
        steer.steer_batch(policy_frames(max(batches)))  # onnxruntime builds its session here

    runs: dict[str, dict[str, Any]] = {}
    rows: dict[str, list] = {}
    # one at a time against side by side, eager torch (the file's original comparison)
    runs["one_at_a_time"], res, _ = run(policy, 1, common | {"trials": args.trials}, evaluate)
    rows["one_at_a_time"] = trial_rows(res)
    levers: dict[str, dict[str, Any]] = {}
    for batch in batches:
        c = common | {"trials": batch}
        sim_s = None
        for name, steer in forwards.items():
            row, res, timed = run(steer, batch, c, evaluate, keep_inputs=16)
            rows[f"{name}_b{batch}"] = trial_rows(res)
            fwd = forward_alone_s_per_frame(steer.steer_batch, timed.inputs)
            if sim_s is None:  # the simulator and loop alone: eager torch's trials replayed
                t0 = time.perf_counter()
                replayed = evaluate(Replay(timed.outputs), parallel=batch, **c)
                sim_s = (time.perf_counter() - t0) / row["steps"]
                assert trial_rows(replayed) == rows[f"{name}_b{batch}"], "the replay drove other trials"
            ceiling = 1.0 / (fwd + sim_s)
            row |= {
                "path": name,
                "forward_alone_ms_per_step": round(fwd * 1e3, 3),
                "sim_alone_ms_per_step": round(sim_s * 1e3, 3),
                "ceiling_steps_per_s": round(ceiling, 1),
                "achieved_over_ceiling": round(row["steps_per_s"] / ceiling, 3),
                "load_avg_1min": round(os.getloadavg()[0], 2),
            }
            levers[f"{name}_b{batch}"] = row
            print(
                f"{name:>11} batch {batch:>3}: {row['steps_per_s']:.0f} steps/s (network "
                f"{row['network_ms_per_step']:.2f} + rest {row['rest_ms_per_step']:.2f} ms a step); floor: "
                f"forward {fwd * 1e3:.2f} + simulator {sim_s * 1e3:.2f} ms -> ceiling {ceiling:.0f} steps/s, "
                f"achieved {row['achieved_over_ceiling']:.2f} of it; load {row['load_avg_1min']}",
                flush=True,
            )
    runs["side_by_side"] = {k: levers[f"torch_b{args.trials}"][k] for k in runs["one_at_a_time"]}
    base = rows[f"torch_b{args.trials}"]
    a = rows["one_at_a_time"]
    max_diff = max_difference(a, base)
    path_diff = {
        name: max_difference(rows[f"torch_b{name.rsplit('_b', 1)[1]}"], r)
        for name, r in rows.items()
        if name != "one_at_a_time"
    }
    state_after = {"reference_loop_ms": reference_loop_ms(), "load_avg_1min": round(os.getloadavg()[0], 2)}
    best = max(levers.values(), key=lambda r: r["steps_per_s"])
    doc = {
        "when": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
        "load_avg_1min": state_before["load_avg_1min"],
        "machine": machine(),
        "machine_state": {"before": state_before, "after": state_after},
        "command": shlex.join(["bench/eval_speed.py", *(sys.argv[1:] if argv is None else argv)]),
        "args": vars(args) | {"out": str(args.out)},
        "runs": runs,
        "speedup": round(runs["side_by_side"]["steps_per_s"] / runs["one_at_a_time"]["steps_per_s"], 2),
        "identical_results": a == base,
        "max_abs_difference": max_diff,
        "levers": levers,
        "max_trial_difference_from_torch": path_diff,
        "best": {k: best[k] for k in ("path", "parallel", "steps_per_s", "achieved_over_ceiling")},
        "target_met": best["steps_per_s"] >= 1000 and best["achieved_over_ceiling"] >= 0.8,
    }
    print(
        f"one at a time -> side by side: {doc['speedup']}x (max difference {max_diff:.3g}); "
        f"paths' max difference from torch: {json.dumps(path_diff)}; machine state before "
        f"{state_before}, after {state_after}"
    )
    assert max_diff <= TOLERANCE and all(d <= TOLERANCE for d in path_diff.values()), path_diff
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1) + "\n")
    return 0


def policy_frames(n: int):  # type: ignore[no-untyped-def]
    """``n`` simulator frames, to warm a forward pass before it is timed."""
    import numpy as np

    from backseat.sim.env import LaneFollowEnv

    obs, _ = LaneFollowEnv(track="paper-like").reset(seed=0)
    return np.repeat(obs[None], n, axis=0)


if __name__ == "__main__":
    raise SystemExit(main())
