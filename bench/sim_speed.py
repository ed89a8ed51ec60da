"""Simulator speed on one core: camera render fps, physics+render steps/s at 160x120 and
320x240, and evaluation-loop steps/s with PilotNet on CPU (when ``backseat.nets`` has it).

    .venv/bin/python bench/sim_speed.py [--seconds 3]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from backseat.sim.env import LaneFollowEnv  # noqa: E402


def _rate(fn, seconds: float) -> float:
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        fn()
        n += 1
    return n / (time.perf_counter() - t0)


def bench_env(width: int, height: int, supersample: int, seconds: float) -> tuple[float, float]:
    env = LaneFollowEnv(
        track="paper-like",
        track_seed=0,
        width=width,
        height=height,
        supersample=supersample,
        time_limit_s=1e9,
    )
    env.reset(seed=0)
    assert env.camera is not None
    car = env.car
    render = _rate(lambda: env.camera.render(car.x, car.y, car.yaw), seconds)
    from backseat.sim.demonstrators import OptimalDriver

    drv = OptimalDriver().bind(env)
    state = {"obs": env.reset(seed=0)[0]}

    def step():
        obs, _, te, tr, _ = env.step(np.array([drv(state["obs"])], np.float32))
        state["obs"] = env.reset()[0] if te or tr else obs

    return render, _rate(step, seconds)


def bench_pilotnet(seconds: float) -> float | None:
    try:
        import torch

        from backseat import nets
    except ImportError:
        return None
    make = getattr(nets, "PilotNet", None)
    if make is None:
        return None
    torch.set_num_threads(1)
    net = make().eval()
    from backseat.evaluate import evaluate

    def policy(obs: np.ndarray) -> float:
        x = cv2.resize(obs, (200, 66), interpolation=cv2.INTER_AREA)
        t = torch.from_numpy(x).permute(2, 0, 1)[None].float().sub_(128).div_(128)
        with torch.inference_mode():
            return float(net(t).reshape(-1)[0])

    t0 = time.perf_counter()
    res = evaluate(policy, trials=1, seed=0, time_limit_s=seconds * 20, interventions=True)
    return res.trials[0].steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=3.0, help="wall seconds per measurement")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    for w, h, ss in [(160, 120, 1), (160, 120, 2), (320, 240, 1)]:
        render, steps = bench_env(w, h, ss, args.seconds)
        print(
            f"{w}x{h} supersample {ss}: render {render:7.0f} fps   "
            f"physics+render+optimal driver {steps:7.0f} steps/s"
        )
    rate = bench_pilotnet(args.seconds)
    if rate is None:
        print("PilotNet evaluation loop: skipped (backseat.nets.PilotNet not available)")
    else:
        print(f"PilotNet (CPU, 1 thread) evaluation loop: {rate:.0f} steps/s")


if __name__ == "__main__":
    main()
