"""The evaluation worker's forward pass on onnxruntime against eager torch (issue #24 item 4:
"the evaluation worker may use onnxruntime where that is faster, measured on the same trials,
results equal within 1e-4"). The same closed-loop trials (all side by side, one batched
forward pass per step, as the worker runs them) are driven twice: by the eager policy (cv2
preprocessing + torch), by the model's ONNX export (``backseat.export``: crop, resize and
normalization inside the graph) on onnxruntime, and by the network alone on onnxruntime
with cv2's preprocessing, at each thread count asked for.

    nice -n 10 .venv/bin/python bench/eval_onnx_speed.py [--trials 8] [--seconds 30] [--threads 1 2]

Reports steps/s, the network's share, and how far the two backends' trials differ (time
lasted, distance, interventions, mean |offset|) and their steering on the same frames.
Writes bench/results/eval_onnx_speed.json.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import machine  # noqa: E402
from bench.timing import Timed  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=30.0, help="simulated seconds per trial")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "eval_onnx_speed.json")
    args = ap.parse_args(argv)

    import cv2
    import numpy as np
    import onnxruntime as ort
    import torch

    from backseat.datasets import PREPROCESS
    from backseat.evaluate import evaluate
    from backseat.export import export
    from backseat.nets import build_net
    from backseat.policy import Policy
    from backseat.train import TrainConfig

    cv2.setNumThreads(1)
    torch.manual_seed(0)
    pre = PREPROCESS["pilotnet"]
    config = TrainConfig()
    policy = Policy(build_net("pilotnet", input_hw=(pre.height, pre.width)), config, pre)
    tmp = tempfile.mkdtemp(prefix="backseat-eval-onnx-")
    onnx_path = export(policy, Path(tmp) / "model", fmt="onnx").path
    common = dict(
        trials=args.trials,
        seed=0,
        max_seconds=args.seconds,
        interventions=True,
        track="paper-like",
        split="eval",
        parallel=args.trials,
    )
    evaluate(policy, **common)  # builds (and caches) every trial's track

    def onnx_steer(threads: int):  # type: ignore[no-untyped-def]
        opts = ort.SessionOptions()
        opts.intra_op_num_threads, opts.inter_op_num_threads = threads, 1
        session = ort.InferenceSession(str(onnx_path), opts, providers=["CPUExecutionProvider"])

        def steer(obs):  # type: ignore[no-untyped-def]
            deg = session.run(None, {"frames": np.ascontiguousarray(obs)})[0].reshape(-1)
            return np.clip(deg / config.theta_max_deg, -1.0, 1.0).astype(np.float32)

        return steer

    # the network alone on onnxruntime, preprocessing by cv2 as the eager policy does: whether
    # the in-graph preprocessing is what costs
    net_path = Path(tmp) / "net.onnx"
    example = torch.from_numpy(policy.preprocess(np.zeros((1, 120, 160, 3), np.uint8)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            policy.net.eval(),
            (example,),
            str(net_path),
            dynamo=False,
            opset_version=17,
            input_names=["x"],
            output_names=["y"],
            dynamic_axes={"x": {0: "batch"}, "y": {0: "batch"}},
        )

    def net_only_steer(threads: int):  # type: ignore[no-untyped-def]
        opts = ort.SessionOptions()
        opts.intra_op_num_threads, opts.inter_op_num_threads = threads, 1
        session = ort.InferenceSession(str(net_path), opts, providers=["CPUExecutionProvider"])

        def steer(obs):  # type: ignore[no-untyped-def]
            y = session.run(None, {"x": policy.preprocess(obs)})[0].reshape(-1)
            return np.clip(y, -1.0, 1.0).astype(np.float32)

        return steer

    runs: dict[str, dict] = {}
    trials: dict[str, list] = {}
    for threads in args.threads:
        torch.set_num_threads(threads)
        for backend, steer in (
            ("eager_torch", policy.steer_batch),
            ("onnxruntime", onnx_steer(threads)),
            ("onnxruntime_net_only", net_only_steer(threads)),
        ):
            name = f"{backend}_{threads}t"
            timed = Timed(steer)
            load = os.getloadavg()[0]
            t0 = time.perf_counter()
            res = evaluate(timed, **common)
            wall = time.perf_counter() - t0
            steps = sum(t.steps for t in res.trials)
            runs[name] = {
                "backend": backend,
                "threads": threads,
                "steps": steps,
                "wall_s": round(wall, 2),
                "steps_per_s": round(steps / wall, 1),
                "network_ms_per_step": round(timed.seconds / steps * 1e3, 3),
                "rest_ms_per_step": round((wall - timed.seconds) / steps * 1e3, 3),
                "load_before": round(load, 2),
                "load_after": round(os.getloadavg()[0], 2),
            }
            trials[name] = [
                (t.time_lasted_s, t.distance_m, t.interventions, t.mean_abs_lateral_m) for t in res.trials
            ]
            r = runs[name]
            print(
                f"{name:>16}: {steps} steps in {wall:.1f} s = {r['steps_per_s']:.0f} steps/s "
                f"(network {r['network_ms_per_step']:.2f} ms a step, rest {r['rest_ms_per_step']:.2f} ms; "
                f"load {r['load_before']}-{r['load_after']})",
                flush=True,
            )
    # the same frames through both: what the trials' inputs were
    frames = []
    from backseat.sim.env import LaneFollowEnv

    env = LaneFollowEnv(track="paper-like")
    obs, _ = env.reset(seed=0)
    for i in range(256):
        frames.append(obs)
        obs, *_ = env.step(np.array([0.3 * np.sin(i / 9)], np.float32))
    x = np.stack(frames)
    steer_diff_deg = {
        name: float(np.abs(fn(1)(x) - policy.steer_batch(x)).max() * config.theta_max_deg)
        for name, fn in (("onnxruntime", onnx_steer), ("onnxruntime_net_only", net_only_steer))
    }
    base = trials[f"eager_torch_{args.threads[0]}t"]
    trial_diff = {
        name: max(abs(a - b) for ra, rb in zip(base, rows, strict=True) for a, b in zip(ra, rb, strict=True))
        for name, rows in trials.items()
    }
    doc = {
        "when": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
        "machine": machine(),
        "args": vars(args) | {"out": str(args.out)},
        "runs": runs,
        "max_steering_difference_deg_on_256_frames": steer_diff_deg,
        "max_trial_difference_from_eager": trial_diff,
        "versions": {"torch": torch.__version__, "onnxruntime": ort.__version__, "cv2": cv2.__version__},
    }
    for t in args.threads:
        e = runs[f"eager_torch_{t}t"]
        for backend in ("onnxruntime", "onnxruntime_net_only"):
            o = runs[f"{backend}_{t}t"]
            doc[f"{backend}_speedup_{t}t"] = round(o["steps_per_s"] / e["steps_per_s"], 3)
            doc[f"{backend}_network_speedup_{t}t"] = round(
                e["network_ms_per_step"] / o["network_ms_per_step"], 3
            )
    print(json.dumps({k: v for k, v in doc.items() if k not in ("machine", "runs")}, indent=1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
