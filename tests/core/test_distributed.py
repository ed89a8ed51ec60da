"""One training job on two processes (torchrun, gloo on the CPU): the same model as one process
at the same global batch and seed, and a killed rank fails the run with a clear error from which
it resumes at the same world size."""

from __future__ import annotations

import os
import signal
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from backseat.datasets import Preprocess
from backseat.distributed import CHECKPOINT, DistributedError, RunSpec, launch, load_datasets
from backseat.drive import Drive
from backseat.feedback import compute_feedback
from backseat.snapshot import SnapshotDrive, write_snapshot
from backseat.train import TrainConfig, Trainer

torch.set_num_threads(1)
PRE = Preprocess(66, 200)
CONFIG = TrainConfig(batch_size=16, epochs=50, max_steps=12, patience=None, seed=4, threads=1)


@pytest.fixture(scope="module")
def snapshot(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """Two drives with random frames and labels, stored as a snapshot of all their frames."""
    root = tmp_path_factory.mktemp("storage")
    rng = np.random.default_rng(0)
    sds = []
    for i, n in ((1, 40), (2, 36)):
        d = Drive(
            theta=rng.uniform(-0.5, 0.5, n),
            t=np.arange(n) / 20.0,
            speed=np.full(n, 5.0),
            pose=np.zeros((n, 3)),
            frames=rng.integers(0, 256, (n, 24, 32, 3), dtype=np.uint8),
        )
        d.save(root / "drives" / str(i))
        c = rng.uniform(-10, 10, n).astype(np.float32)
        f = compute_feedback(d.theta, c, eps_deg=5.0)
        sds.append(SnapshotDrive(f"drives/{i}", np.arange(n), d.theta, c, f, n_frames=n, id=i))
    out = write_snapshot(root / "snapshots" / "1", sds, feedback_params={}, normalizer_deg=10.0, fps=None)
    return out, root


def spec(snapshot: tuple[Path, Path], work: Path, **config: object) -> RunSpec:
    snap, root = snapshot
    cfg = {**CONFIG.to_dict(), **config}
    return RunSpec(
        config=cfg, snapshot_dir=str(snap), drive_root=str(root), preprocess=PRE.__dict__, work_dir=str(work)
    )


def one_process(snapshot: tuple[Path, Path], tmp: Path) -> dict[str, torch.Tensor]:
    train_ds, val_ds = load_datasets(spec(snapshot, tmp))
    trainer = Trainer(CONFIG, train_ds, val_ds)
    trainer.fit()
    return trainer.net.state_dict()


def weights(work: Path) -> dict[str, torch.Tensor]:
    return torch.load(work / "model" / "model.pt", weights_only=True)


def assert_close(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor], atol: float) -> None:
    assert a.keys() == b.keys()
    for k in a:
        torch.testing.assert_close(a[k], b[k], atol=atol, rtol=0, msg=lambda m, k=k: f"{k}: {m}")


@pytest.fixture(scope="module")
def two_processes(snapshot: tuple[Path, Path], tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    work = tmp_path_factory.mktemp("ddp")
    events: list[dict] = []
    done = launch(spec(snapshot, work), 2, on_event=events.append)
    return work, {"done": done, "events": events}


def test_two_processes_train_the_model_one_process_trains(snapshot, two_processes, tmp_path):
    work, run = two_processes
    assert run["done"]["step"] == 12 and run["done"]["world_size"] == 2
    assert sorted(e["rank"] for e in run["events"] if e["kind"] == "started") == [0, 1]
    assert [e["step"] for e in run["events"] if e["kind"] == "step"] == list(range(1, 13))
    # the ranks' shares of each batch of 16 add up to the batch one process takes: the same
    # weights after 12 Adam steps, up to the order of the floating-point sums
    assert_close(weights(work), one_process(snapshot, tmp_path), atol=1e-4)


def test_a_killed_rank_fails_the_run_and_it_resumes_from_its_checkpoint(snapshot, tmp_path):
    work = tmp_path / "killed"
    longer = {"max_steps": 60, "checkpoint_every": 3}  # long enough to be killed mid-run
    pids: dict[int, int] = {}
    killed: list[int] = []

    def on_event(e: dict) -> None:
        if e["kind"] == "started":
            pids[e["rank"]] = e["pid"]
        if e["kind"] == "step" and (work / CHECKPOINT).is_file() and len(pids) == 2 and not killed:
            os.kill(pids[1], signal.SIGKILL)
            killed.append(e["step"])

    with pytest.raises(DistributedError, match=r"rank 1 \(pid \d+\) died \(killed by SIGKILL\)"):
        launch(spec(snapshot, work, **longer), 2, on_event=on_event)
    assert killed, "the run ended before rank 1 could be killed"
    assert not (work / "model").exists()
    at = torch.load(work / CHECKPOINT, weights_only=False)["step"]
    assert 3 <= at < 60

    steps: list[int] = []
    done = launch(
        replace(spec(snapshot, work, **longer), resume=True),
        2,
        on_event=lambda e: steps.append(e["step"]) if e["kind"] == "step" else None,
    )
    assert steps[0] == at + 1 and done["step"] == 60
    assert (work / "model" / "model.pt").is_file()
