"""What simulators in a second process would give closed-loop evaluation on 2 CPU cores: a
measurement of a design option, not code the product runs.

    .venv/bin/python bench/eval_sim_subprocess.py [--reps 3] [--steps 600]

The loop of ``backseat.evaluate`` with 8 trials side by side (one batched PilotNet pass a step
on 2 torch threads, interventions on), stepped two ways: all 8 simulators in this process, or
4 here and 4 in a child process at the same time (frames through shared memory, actions over
a pipe). Each way runs with OpenMP's default wait policy, with ``OMP_WAIT_POLICY=PASSIVE``
and with a short spin (``GOMP_SPINCOUNT``), set before torch loads, so every run is a fresh
interpreter; the runs alternate, so the machine's swings fall on all of them alike. Writes
bench/results/eval_sim_subprocess.json.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import machine  # noqa: E402

WAIT_POLICIES: dict[str, dict[str, str]] = {
    "default": {},
    "PASSIVE": {"OMP_WAIT_POLICY": "PASSIVE"},  # idle OpenMP threads sleep at once
    "spin 20k": {"GOMP_SPINCOUNT": "20000"},  # libgomp: spin briefly (~10 µs), then sleep
}
"""How torch's idle OpenMP threads wait: by default libgomp spins for a while after each
parallel region, on the core a second simulator process would use."""
FRAME = (120, 160, 3)
TRIALS = 8


def _envs(seeds: list[int]) -> tuple[list[Any], list[Any]]:
    from backseat.sim.env import LaneFollowEnv

    envs = [LaneFollowEnv(track="paper-like", split="eval") for _ in seeds]
    return envs, [e.reset(seed=s)[0] for e, s in zip(envs, seeds, strict=True)]


def _step(envs: list[Any], actions: Any, out: Any) -> None:
    import numpy as np

    for i, (env, a) in enumerate(zip(envs, actions, strict=True)):
        obs, _, terminated, _, _ = env.step(np.array([a], np.float32))
        if terminated:
            obs = env.intervene()
        out[i] = obs


def _child(conn: Any, seeds: list[int], shm_name: str) -> None:
    from multiprocessing.shared_memory import SharedMemory

    import cv2
    import numpy as np

    cv2.setNumThreads(1)
    shm = SharedMemory(shm_name)
    frames = np.ndarray((len(seeds), *FRAME), np.uint8, buffer=shm.buf)
    envs, first = _envs(seeds)
    frames[:] = np.stack(first)
    conn.send("ready")
    while (actions := conn.recv()) is not None:
        _step(envs, actions, frames)
        conn.send("stepped")
    del frames
    shm.close()


def run_one(way: str, steps: int) -> dict[str, float]:
    """One timed run in this interpreter: ``way`` is 'one process' or 'two processes'."""
    import multiprocessing as mp
    from multiprocessing.shared_memory import SharedMemory

    import cv2
    import numpy as np
    import torch

    from backseat.datasets import PREPROCESS
    from backseat.evaluate import trial_seeds
    from backseat.nets import build_net
    from backseat.policy import Policy
    from backseat.train import TrainConfig

    torch.set_num_threads(2)
    cv2.setNumThreads(1)
    torch.manual_seed(0)
    policy = Policy(build_net("pilotnet"), TrainConfig(), PREPROCESS["pilotnet"])
    seeds = trial_seeds(0, TRIALS)
    frames = np.empty((TRIALS, *FRAME), np.uint8)
    here = TRIALS if way == "one process" else TRIALS // 2
    envs, first = _envs(seeds[:here])
    frames[:here] = np.stack(first)
    child = shm = conn = None
    if here < TRIALS:
        shm = SharedMemory(create=True, size=(TRIALS - here) * int(np.prod(FRAME)))
        far = np.ndarray((TRIALS - here, *FRAME), np.uint8, buffer=shm.buf)
        conn, child_conn = mp.Pipe()
        child = mp.get_context("spawn").Process(target=_child, args=(child_conn, seeds[here:], shm.name))
        child.start()
        conn.recv()
    net_s = 0.0
    t0 = time.perf_counter()
    for _ in range(steps):
        if conn is not None:
            frames[here:] = far
        t1 = time.perf_counter()
        actions = policy.steer_batch(frames)
        net_s += time.perf_counter() - t1
        if conn is not None:
            conn.send(actions[here:].tolist())
        _step(envs, actions[:here], frames)
        if conn is not None:
            conn.recv()
    wall = time.perf_counter() - t0
    if conn is not None and child is not None and shm is not None:
        conn.send(None)
        child.join()
        del far
        shm.close()
        shm.unlink()
    n = steps * TRIALS
    return {
        "steps_per_s": round(n / wall, 1),
        "network_ms_per_step": round(net_s / n * 1e3, 3),
        "rest_ms_per_step": round((wall - net_s) / n * 1e3, 3),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--steps", type=int, default=600, help="batched steps per run (x8 trials)")
    ap.add_argument("--run", choices=["one process", "two processes"], help=argparse.SUPPRESS)
    ap.add_argument(
        "--out", type=Path, default=Path(__file__).parent / "results" / "eval_sim_subprocess.json"
    )
    args = ap.parse_args(argv)
    if args.run:  # a child run: one measurement, as JSON on the last line
        print(json.dumps(run_one(args.run, args.steps)))
        return 0
    ways = [(w, p) for w in ("one process", "two processes") for p in WAIT_POLICIES]
    runs: dict[str, list[dict[str, float]]] = {f"{w}, OMP wait {p}": [] for w, p in ways}
    for rep in range(args.reps):
        for way, policy in ways:
            env = dict(os.environ)
            for name in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT"):
                env.pop(name, None)
            env.update(WAIT_POLICIES[policy])
            out = subprocess.run(
                [sys.executable, __file__, "--run", way, "--steps", str(args.steps)],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            ).stdout
            r = json.loads(out.strip().splitlines()[-1])
            runs[f"{way}, OMP wait {policy}"].append(r)
            print(
                f"rep {rep + 1}: {way:>13}, OMP wait {policy:>8}: {r['steps_per_s']:6.0f} steps/s "
                f"(network {r['network_ms_per_step']:.2f} ms, rest {r['rest_ms_per_step']:.2f} ms a step)",
                flush=True,
            )
    summary = {k: round(sum(r["steps_per_s"] for r in v) / len(v), 1) for k, v in runs.items()}
    for k, v in summary.items():
        print(f"mean {k}: {v:.0f} steps/s")
    doc = {
        "when": time.strftime("%Y-%m-%d %H:%M:%S"),
        "machine": machine(),
        "args": {"reps": args.reps, "steps": args.steps, "trials": TRIALS},
        "runs": runs,
        "mean_steps_per_s": summary,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
