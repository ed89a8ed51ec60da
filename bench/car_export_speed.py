"""A model exported for a car (``backseat.export``): how long the export takes, and onnxruntime
on raw frames (preprocessing inside the graph) against the eager policy (cv2 preprocessing +
torch), on the same 120x160 simulator frames, single-threaded as on a small car computer.

    .venv/bin/python bench/car_export_speed.py [--frames 200] [--repeats 5]

Reports per-frame latency at batch 1 (a car's loop) and throughput at batch 32, and the
largest difference in degrees between the two (the tests require <= 1e-4).
Writes bench/results/car_export_speed.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import machine  # noqa: E402


def _best(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "car_export_speed.json")
    args = ap.parse_args(argv)

    import cv2
    import numpy as np
    import onnxruntime as ort
    import torch

    from backseat.datasets import PREPROCESS
    from backseat.export import export
    from backseat.nets import build_net
    from backseat.policy import Policy
    from backseat.sim.env import LaneFollowEnv
    from backseat.train import TrainConfig

    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    torch.manual_seed(0)
    pre = PREPROCESS["pilotnet"]
    policy = Policy(build_net("pilotnet", input_hw=(pre.height, pre.width)), TrainConfig(), pre)
    env = LaneFollowEnv(track="easy")
    obs, _ = env.reset(seed=0)
    frames = []
    for i in range(args.frames):
        frames.append(obs)
        obs, *_ = env.step(np.array([0.2 * np.sin(i / 10)], np.float32))
    x = np.stack(frames)

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        info = export(policy, Path(tmp) / "model", fmt="onnx")
        export_s = time.perf_counter() - t0
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = opts.inter_op_num_threads = 1
        session = ort.InferenceSession(str(info.path), opts, providers=["CPUExecutionProvider"])
        onnx_mb = info.path.stat().st_size / 1e6

    def run_ort(batch: int) -> np.ndarray:
        return np.concatenate(
            [session.run(None, {"frames": x[i : i + batch]})[0] for i in range(0, len(x), batch)]
        )

    def run_torch(batch: int) -> np.ndarray:
        return np.concatenate([policy.steer_batch(x[i : i + batch]) for i in range(0, len(x), batch)]) * 50.0

    diff = float(np.abs(run_ort(32) - run_torch(32)).max())
    rows = {}
    for batch in (1, 32):
        t_ort = _best(lambda b=batch: run_ort(b), args.repeats)
        t_torch = _best(lambda b=batch: run_torch(b), args.repeats)
        rows[f"batch_{batch}"] = {
            "onnxruntime_ms_per_frame": 1000 * t_ort / len(x),
            "eager_torch_ms_per_frame": 1000 * t_torch / len(x),
            "speedup": t_torch / t_ort,
        }
    doc = {
        "machine": machine(),
        "frames": len(x),
        "frame_hw": list(x.shape[1:3]),
        "net": "pilotnet",
        "threads": 1,
        "export_s": export_s,
        "onnx_mb": onnx_mb,
        "max_abs_diff_deg": diff,
        **rows,
        "versions": {"torch": torch.__version__, "onnxruntime": ort.__version__, "cv2": cv2.__version__},
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1))
    print(json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
