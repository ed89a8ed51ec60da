"""One training run on several processes (or GPUs), on PyTorch's own distributed engine.

:func:`launch` starts ``torchrun`` (``python -m torch.distributed.run --standalone``) as a child
process, which starts one process per rank: the caller never forks itself, so a worker that has
touched CUDA stays safe. Every rank runs :func:`main`: it loads the snapshot's training set, and
a :class:`DistributedTrainer` trains with DistributedDataParallel (gloo on CPU, NCCL on GPUs).

- Each rank takes its share of every batch (``FeedbackDataset.batches(shard=...)``: all ranks
  draw the same order), and DDP averages the gradients, so the ranks together take the steps one
  process would at the same global batch and seed (up to the order of floating-point sums;
  weighted losses average per rank, and BatchNorm keeps per-rank statistics on the CPU).
- Every rank validates on the whole validation set, so all reach the same early-stopping
  decision without talking; rank 0 alone writes checkpoints, progress and the model.
- A cancel (a file the launcher writes) is agreed over the ranks at every step.
- Resume is exact at the same world size: the data order depends only on (seed, epoch, step).

The run's files live in one work directory: ``run.json`` (the :class:`RunSpec`), ``events.jsonl``
(one JSON object a line: ``started`` per rank with its pid, then rank 0's ``step``, ``epoch``,
``restart`` and ``done``), ``last.pt`` (the checkpoint), ``model/`` (the export) and ``torchrun.log``.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch
import torch.distributed as dist

from backseat.datasets import FeedbackDataset
from backseat.train import Progress, TrainConfig, Trainer

SPEC = "run.json"
EVENTS = "events.jsonl"
CANCEL = "cancel"
CHECKPOINT = "last.pt"
LOG = "torchrun.log"


class DistributedError(RuntimeError):
    """The distributed run failed; the message says which rank and how (torchrun's report)."""


@dataclass(frozen=True)
class RunSpec:
    """What every rank needs to train: a snapshot on local disk and the job's settings."""

    config: dict[str, Any]
    """``TrainConfig.to_dict()`` (the device is chosen per rank)."""
    snapshot_dir: str
    drive_root: str
    preprocess: dict[str, Any]
    """:class:`backseat.datasets.Preprocess` fields."""
    work_dir: str
    cache: str | None = None
    """The preprocessed frames' memory-mapped cache (built once, shared by the ranks)."""
    max_frames: int | None = None
    resume: bool = False
    """Start from ``work_dir/last.pt`` when it exists."""


class DistributedTrainer(Trainer):
    """A :class:`Trainer` that is one rank of a DistributedDataParallel run (the process group
    is initialized by the caller)."""

    def __init__(
        self,
        config: TrainConfig,
        train_ds: FeedbackDataset,
        val_ds: FeedbackDataset | None,
        *,
        rank: int,
        world_size: int,
    ) -> None:
        if config.batch_size % world_size:
            raise ValueError(
                f"batch_size={config.batch_size} does not split over {world_size} processes: "
                "choose a multiple of the process count"
            )
        self.rank, self.world_size = rank, world_size
        super().__init__(config, train_ds, val_ds)
        self.shard = (rank, world_size)

    def wrap_for_training(self, net: torch.nn.Module) -> torch.nn.Module:
        from torch.nn.parallel import DistributedDataParallel

        if self.device.type == "cuda":
            net = torch.nn.SyncBatchNorm.convert_sync_batchnorm(net)  # type: ignore[no-untyped-call]
            return DistributedDataParallel(net, device_ids=[self.device.index])
        return DistributedDataParallel(net)

    def save_checkpoint(self, path: str | Path) -> Path:
        if self.rank == 0:
            return super().save_checkpoint(path)
        return Path(path)

    def agreed(self, flag: bool) -> bool:
        """True on every rank when any rank says True."""
        t = torch.tensor([1.0 if flag else 0.0], device=self.device)
        dist.all_reduce(t, op=dist.ReduceOp.MAX)
        return bool(t.item())


# ---- the launcher (the caller's process) --------------------------------------------------------
def launch(
    spec: RunSpec,
    nproc: int,
    *,
    on_event: Callable[[dict[str, Any]], None] | None = None,
    should_cancel: Callable[[], bool] | None = None,
    poll_s: float = 0.2,
) -> dict[str, Any]:
    """Train ``spec`` on ``nproc`` processes (one per GPU when CUDA is there); returns rank 0's
    ``done`` event (the fit's result). ``on_event`` gets every event as it is written;
    ``should_cancel`` is polled, and True asks the ranks to stop at their next step."""
    if nproc < 1:
        raise ValueError(f"nproc={nproc}: must be >= 1")
    work = Path(spec.work_dir)
    work.mkdir(parents=True, exist_ok=True)
    for name in (EVENTS, CANCEL):
        (work / name).unlink(missing_ok=True)
    config = dict(spec.config)
    if not config.get("threads"):  # the ranks share the machine's cores
        config["threads"] = max(1, (os.cpu_count() or 1) // nproc)
    (work / SPEC).write_text(json.dumps(asdict(RunSpec(**{**asdict(spec), "config": config}))))
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        f"--nproc-per-node={nproc}",
        "-m",
        "backseat.distributed",
        str(work / SPEC),
    ]
    env = {**os.environ, "OMP_NUM_THREADS": str(config["threads"])}
    events: list[dict[str, Any]] = []
    with (
        open(work / LOG, "wb") as log,
        subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env) as proc,
    ):
        seen = 0
        while True:
            try:
                rc = proc.wait(timeout=poll_s)
            except subprocess.TimeoutExpired:
                rc = None
            seen = _read_events(work / EVENTS, seen, events, on_event)
            if rc is not None:
                break
            if should_cancel is not None and should_cancel():
                (work / CANCEL).touch()
    done: dict[str, Any] | None = next((e for e in reversed(events) if e.get("kind") == "done"), None)
    if rc != 0 or done is None:
        raise DistributedError(f"training on {nproc} processes failed: {_failure(events, work / LOG, rc)}")
    return done


def _failure(events: list[dict[str, Any]], log: Path, rc: int | None) -> str:
    """Which rank failed and how. A rank killed by a signal is the cause (the others then fail
    talking to it); else the ranks' own errors; else torchrun's word."""
    died = re.findall(
        r"exitcode: (-?\d+)\) local_rank: (\d+) \(pid: (\d+)\)", log.read_text(errors="replace")
    )
    killed = [(rank, pid, int(code)) for code, rank, pid in died if int(code) < 0]
    if killed:
        rank, pid, code = killed[0]
        return (
            f"rank {rank} (pid {pid}) died (killed by {signal.Signals(-code).name}); the others were stopped"
        )
    errors = [f"rank {e['rank']}: {e['message']}" for e in events if e.get("kind") == "error"]
    if errors:
        return "; ".join(errors)
    if died:
        code, rank, pid = died[0]
        return f"rank {rank} (pid {pid}) exited with code {code}"
    return f"torchrun exit {rc}; see {log}"


def _read_events(
    path: Path, seen: int, events: list[dict[str, Any]], on_event: Callable[[dict[str, Any]], None] | None
) -> int:
    """Events after the first ``seen`` lines (a line still being written waits for the next call)."""
    if not path.is_file():
        return seen
    lines = path.read_text().split("\n")
    for line in lines[seen:-1]:  # the last piece has no newline yet: not complete
        event = json.loads(line)
        events.append(event)
        if on_event is not None:
            on_event(event)
    return max(seen, len(lines) - 1)


# ---- one rank (a torchrun child) ----------------------------------------------------------------
def load_datasets(spec: RunSpec) -> tuple[FeedbackDataset, FeedbackDataset]:
    from backseat.datasets import Preprocess
    from backseat.snapshot import load_snapshot

    snap = load_snapshot(spec.snapshot_dir, spec.drive_root)
    train_ds, val_ds = snap.training_sets(
        Preprocess(**spec.preprocess), cache=spec.cache, max_frames=spec.max_frames
    )
    return train_ds, val_ds


def main(spec_path: str) -> int:
    spec = RunSpec(**json.loads(Path(spec_path).read_text()))
    work = Path(spec.work_dir)
    cuda = torch.cuda.is_available()
    dist.init_process_group(backend="nccl" if cuda else "gloo")
    rank, size = dist.get_rank(), dist.get_world_size()
    local = int(os.environ.get("LOCAL_RANK", rank))
    if cuda:
        torch.cuda.set_device(local)

    def emit(event: dict[str, Any]) -> None:
        with open(work / EVENTS, "a") as fh:  # one short write per line: lines do not interleave
            fh.write(json.dumps(event, default=_jsonable) + "\n")  # NaN / inf: JSON5-style tokens

    try:
        emit({"kind": "started", "rank": rank, "pid": os.getpid(), "world_size": size})
        _train_rank(spec, work, rank, size, local, cuda, emit)
    except Exception as e:
        emit({"kind": "error", "rank": rank, "message": f"{type(e).__name__}: {e}"})
        raise
    finally:
        dist.destroy_process_group()
    return 0


def _train_rank(
    spec: RunSpec,
    work: Path,
    rank: int,
    size: int,
    local: int,
    cuda: bool,
    emit: Callable[[dict[str, Any]], None],
) -> None:
    """One rank's run: its share of the training, and (rank 0) the progress, checkpoints and
    model."""
    config = TrainConfig.from_dict({**spec.config, "device": f"cuda:{local}" if cuda else "cpu"})
    train_ds, val_ds = load_datasets(spec)
    trainer = DistributedTrainer(config, train_ds, val_ds, rank=rank, world_size=size)
    if spec.resume and (work / CHECKPOINT).is_file():
        trainer.load_checkpoint(work / CHECKPOINT)

    def progress(p: Progress) -> None:
        if p.kind == "epoch":  # the checkpoint of this epoch is on disk when its event is read
            trainer.save_checkpoint(work / CHECKPOINT)
        emit(asdict(p))

    result = trainer.fit(
        progress=progress if rank == 0 else None,
        should_cancel=lambda: trainer.agreed(rank == 0 and (work / CANCEL).exists()),
        checkpoint_dir=work,
    )
    if rank == 0:
        if not result.cancelled:
            trainer.export(work / "model")
        emit(
            {
                "kind": "done",
                **asdict(result),
                "train_frames": train_ds.n_frames,
                "val_frames": val_ds.n_frames,
                "world_size": size,
            }
        )
    dist.barrier()


def _jsonable(v: Any) -> Any:
    return float(v) if hasattr(v, "__float__") else str(v)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1]))
