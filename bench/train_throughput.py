"""Training throughput and inference latency of PilotNet (the default policy network).

    .venv/bin/python bench/train_throughput.py [--seconds 5] [--device auto|cpu|cuda] [--json PATH]
    .venv/bin/python bench/train_throughput.py --nproc 2 [--steps 300] [--json PATH]

CPU: training samples/s (batch 100, Adam, scalar loss through the core's Trainer.train_step)
at 1 and 2 torch threads, end to end (batches drawn, flipped and assembled from the dataset
every step, as in training) beside forward+backward alone (one prepared batch), so the
difference is what data loading costs; the paper's Inception-v3 trunk at 299x299 the same
way (batch 8; it is meant for GPUs); and single-frame inference latency (what the
evaluation loop pays per step). CUDA, when a GPU is present: the same with bf16 autocast and channels_last.
With ``--device cuda`` on a machine without a GPU it says so and exits cleanly (status 0).

``--nproc N``: one training job (PilotNet, batch 32, a 400-frame snapshot) on N processes with
DistributedDataParallel (:mod:`backseat.distributed`, torchrun; gloo on the CPU, one thread a
process) beside the same job on 1 process through the same launcher: samples/s of each, from
rank 0's progress (the whole fit, its validations included), and the ratio.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import torch  # noqa: E402

from backseat.datasets import FeedbackDataset  # noqa: E402
from backseat.nets import PilotNet  # noqa: E402
from backseat.train import (
    TrainConfig,  # noqa: E402
    Trainer,  # noqa: E402
)


def _dataset(n: int = 400, hw: tuple[int, int] = (66, 200)) -> FeedbackDataset:
    rng = np.random.default_rng(0)
    images = torch.from_numpy(rng.integers(0, 256, size=(n, 3, *hw), dtype=np.uint8))
    return FeedbackDataset(images, rng.uniform(-0.5, 0.5, n), rng.uniform(-1, 1, n), flip=True)


def train_rate(
    device: str,
    threads: int | None,
    seconds: float,
    batch: int = 100,
    *,
    end_to_end: bool = True,
    net: str = "pilotnet",
) -> float:
    """Samples/s of train_step. ``end_to_end``: every step draws its batch from the dataset
    (shuffled indices, flip, gather), as training does; else one prepared batch is reused."""
    if threads:
        torch.set_num_threads(threads)
    ds = _dataset(32 if net == "inception" else 400, (299, 299) if net == "inception" else (66, 200))
    trainer = Trainer(TrainConfig(loss="scalar", batch_size=batch, device=device, net=net), ds)
    fixed = next(iter(ds.batches(batch, seed=0)))
    for _ in range(2):  # warm-up (cudnn autotune, allocator)
        trainer.train_step(fixed)
    if device == "cuda":
        torch.cuda.synchronize()

    def stream():  # type: ignore[no-untyped-def]
        epoch = 0
        while True:
            yield from ds.batches(batch, seed=0, epoch=epoch)
            epoch += 1

    source = stream() if end_to_end else iter(lambda: fixed, None)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        b = next(source)
        trainer.train_step(b)
        n += len(b["theta"])
    if device == "cuda":
        torch.cuda.synchronize()
    return n / (time.perf_counter() - t0)


@torch.inference_mode()
def infer_latency_ms(device: str, threads: int | None, seconds: float, batch: int = 1) -> float:
    if threads:
        torch.set_num_threads(threads)
    net = PilotNet().to(device).eval()
    x = torch.randint(0, 256, (batch, 3, 66, 200), dtype=torch.uint8, device=device)
    ctx: Any = torch.autocast("cuda", dtype=torch.bfloat16) if device == "cuda" else _Null()
    if device == "cuda":
        net = net.to(memory_format=torch.channels_last)  # type: ignore[call-overload]
        x = x.contiguous(memory_format=torch.channels_last)
    with ctx:
        for _ in range(5):
            net(x)
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            float(net(x)[0])  # the evaluation loop needs the value on the host every step
            n += 1
    return (time.perf_counter() - t0) / n * 1000.0


class _Null:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *a: object) -> None:
        return None


def distributed_rates(nproc: int, steps: int, device: str) -> dict[str, Any]:
    """Samples/s of one job on 1 and on ``nproc`` processes (the same snapshot, config and steps)."""
    import tempfile

    from backseat.datasets import PREPROCESS
    from backseat.distributed import RunSpec, launch
    from backseat.drive import Drive
    from backseat.snapshot import SnapshotDrive, write_snapshot

    out: dict[str, Any] = {"nproc": nproc, "steps": steps, "batch_size": 32}
    with tempfile.TemporaryDirectory(prefix="backseat-ddp-") as tmp:
        root = Path(tmp)
        rng = np.random.default_rng(0)
        n = 400
        drive = Drive(
            theta=rng.uniform(-0.5, 0.5, n),
            t=np.arange(n) / 20.0,
            speed=np.full(n, 5.0),
            pose=np.zeros((n, 3)),
            frames=rng.integers(0, 256, (n, 66, 200, 3), dtype=np.uint8),
        )
        drive.save(root / "drives" / "1")
        c = rng.uniform(-10, 10, n).astype(np.float32)
        sd = SnapshotDrive("drives/1", np.arange(n), drive.theta, c, rng.uniform(-1, 1, n), id=1)
        snap = write_snapshot(root / "snap", [sd], feedback_params={}, normalizer_deg=10.0, fps=None)
        cfg = TrainConfig(batch_size=32, epochs=1000, max_steps=steps, patience=None, device=device)
        for k in (1, nproc):
            last: dict[str, Any] = {}

            def on_event(e: dict[str, Any], last: dict[str, Any] = last) -> None:
                if e["kind"] == "step":
                    last.update(e)

            spec = RunSpec(
                config={**cfg.to_dict(), "threads": 1},
                snapshot_dir=str(snap),
                drive_root=str(root),
                preprocess=PREPROCESS["pilotnet"].__dict__,
                work_dir=str(root / f"work{k}"),
                cache=str(root / "cache.npy"),
            )
            t0 = time.perf_counter()
            launch(spec, k, on_event=on_event)
            out[f"{k}proc_samples_per_s"] = round(float(last["samples_per_s"]), 1)
            out[f"{k}proc_wall_s"] = round(time.perf_counter() - t0, 1)
    out["speedup"] = round(out[f"{nproc}proc_samples_per_s"] / out["1proc_samples_per_s"], 2)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=5.0, help="wall seconds per measurement")
    ap.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda"])
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    ap.add_argument("--nproc", type=int, default=0, help="compare one job on N processes with 1 (DDP)")
    ap.add_argument("--steps", type=int, default=300, help="optimizer steps of each --nproc run")
    args = ap.parse_args(argv)
    cuda = torch.cuda.is_available()
    if args.nproc:
        dev = "cpu" if args.device == "cpu" or not cuda else "cuda"
        res = {"torch": torch.__version__, "device": dev, **distributed_rates(args.nproc, args.steps, dev)}
        from bench.machine import machine

        res["machine"] = machine()
        print(
            f"PilotNet on {dev}, batch 32, {args.steps} steps: "
            f"1 process {res['1proc_samples_per_s']} samples/s, "
            f"{args.nproc} processes {res[f'{args.nproc}proc_samples_per_s']} samples/s "
            f"({res['speedup']}x)"
        )
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(res, indent=2))
        return 0
    if args.device == "cuda" and not cuda:
        print("train_throughput: --device cuda, but torch sees no CUDA GPU on this machine; skipped.")
        return 0
    out: dict[str, Any] = {"torch": torch.__version__, "cuda": cuda}
    if args.device in ("auto", "cpu"):
        for th in (1, 2):
            rate = train_rate("cpu", th, args.seconds)
            alone = train_rate("cpu", th, args.seconds, end_to_end=False)
            lat = infer_latency_ms("cpu", th, args.seconds / 2)
            out[f"cpu_{th}t_train_samples_per_s"] = round(rate, 1)
            out[f"cpu_{th}t_fwd_bwd_samples_per_s"] = round(alone, 1)
            out[f"cpu_{th}t_infer_ms"] = round(lat, 2)
            print(
                f"PilotNet CPU {th} thread(s): train {rate:7.1f} samples/s end to end, {alone:7.1f} "
                f"forward+backward alone ({rate / alone:.0%}; batch 100)   inference {lat:6.2f} ms/frame"
            )
        th = 2
        rate = train_rate("cpu", th, args.seconds * 2, batch=8, net="inception")
        alone = train_rate("cpu", th, args.seconds * 2, batch=8, net="inception", end_to_end=False)
        out["cpu_inception_train_samples_per_s"] = round(rate, 2)
        out["cpu_inception_fwd_bwd_samples_per_s"] = round(alone, 2)
        print(
            f"Inception-v3 trunk 299x299 CPU {th} threads: train {rate:.2f} samples/s end to end, "
            f"{alone:.2f} forward+backward alone (batch 8; meant for a GPU)"
        )
    if cuda and args.device in ("auto", "cuda"):
        out["gpu"] = torch.cuda.get_device_name(0)
        rate = train_rate("cuda", None, args.seconds, batch=100)
        rate_big = train_rate("cuda", None, args.seconds, batch=512)
        lat = infer_latency_ms("cuda", None, args.seconds / 2)
        out.update(
            cuda_train_samples_per_s=round(rate, 1),
            cuda_train_samples_per_s_b512=round(rate_big, 1),
            cuda_infer_ms=round(lat, 3),
        )
        print(
            f"PilotNet CUDA ({out['gpu']}, bf16 autocast, channels_last): train {rate:.0f} samples/s "
            f"(batch 100), {rate_big:.0f} samples/s (batch 512); inference {lat:.3f} ms/frame"
        )
    elif args.device == "auto":
        print("PilotNet CUDA: no CUDA GPU on this machine; skipped.")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
