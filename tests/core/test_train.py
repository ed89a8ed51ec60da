"""Training loop: a PilotNet smoke run, exact resume, progress, cancel, CLI."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch
import typer
from typer.testing import CliRunner

from backseat.datasets import FeedbackDataset
from backseat.drive import Drive
from backseat.train import COLLAPSE_STD, TrainConfig, Trainer
from tests.conftest import ROOT

torch.set_num_threads(1)


def bar_dataset(n=32, seed=0, hw=(66, 200)):
    """Frames with a bright vertical bar whose position encodes theta, so a net can learn it."""
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-0.8, 0.8, n).astype(np.float32)
    images = np.full((n, 3, *hw), 40, np.uint8)
    cols = ((theta + 1) / 2 * (hw[1] - 20)).astype(int)
    for i, c in enumerate(cols):
        images[i, :, :, c : c + 20] = 220
    f = np.where(rng.uniform(size=n) < 0.8, 1.0, -0.5).astype(np.float32)
    return FeedbackDataset(torch.from_numpy(images), theta, f)


def params(net):
    return torch.cat([p.detach().flatten() for p in net.parameters()])


def test_pilotnet_smoke_loss_decreases():
    ds = bar_dataset()
    ds_eval = ds.subset(np.arange(ds.n_frames), flip=False)
    cfg = TrainConfig(lr=1e-3, batch_size=16, epochs=6, seed=0, threads=1)
    trainer = Trainer(cfg, ds, ds_eval)
    before = trainer.evaluate()
    result = trainer.fit()
    after = trainer.evaluate()
    assert result.step == trainer.total_steps == 24 and not result.cancelled
    assert after["val_loss"] < 0.5 * before["val_loss"]
    assert len(result.history) == 6 and {"val_loss", "cloning_error_deg"} <= set(result.history[0])


def test_a_collapsed_network_starts_over_at_half_the_lr():
    ds = bar_dataset()
    ds_eval = ds.subset(np.arange(ds.n_frames), flip=False)

    def collapsed(restarts):
        cfg = TrainConfig(lr=1e-3, batch_size=16, epochs=4, seed=0, threads=1, collapse_restarts=restarts)
        trainer = Trainer(cfg, ds, ds_eval)
        with torch.no_grad():  # the trunk's last ELUs all at -1: a constant output, and no gradient
            trainer.net.convs[-1].bias.fill_(-1e4)
        return trainer

    stuck = collapsed(0)
    result = stuck.fit()
    assert result.restarts == [] and stuck.evaluate()["pred_std"] < COLLAPSE_STD

    trainer, seen = collapsed(2), []
    before = trainer.evaluate()["val_loss"]
    result = trainer.fit(progress=seen.append)
    assert [r["step"] for r in result.restarts] == [4.0]  # at the first validation
    assert result.restarts[0]["lr"] == trainer.lr == pytest.approx(5e-4)
    assert [p.kind for p in seen].count("restart") == 1
    assert result.step == trainer.total_steps == 16  # the restarted run gets the whole budget
    after = trainer.evaluate()
    assert after["pred_std"] > 100 * COLLAPSE_STD and after["val_loss"] < 0.5 * before


def test_every_progress_report_says_the_time_left_until_the_last_step():
    """An epoch's report carried eta_s=0.0 and the job row kept it until the next step's
    throttled write: "Recent jobs" said ETA 0 s while the job had minutes to go."""
    ds = bar_dataset(16)
    trainer, seen = Trainer(TrainConfig(batch_size=8, epochs=3, seed=0, threads=1), ds, ds), []
    trainer.fit(progress=seen.append)
    epochs = [p for p in seen if p.kind == "epoch"]
    assert [p.step for p in epochs] == [4, 8, 12]
    assert all(0 < p.eta_s < float("inf") for p in epochs[:-1]) and epochs[-1].eta_s == 0.0
    assert all(p.eta_s > 0 for p in seen if p.step < p.total_steps)


def test_resume_matches_an_uninterrupted_run(tmp_path):
    ds = bar_dataset(24, seed=1)
    cfg = TrainConfig(lr=1e-3, batch_size=16, epochs=2, seed=7, threads=1)  # 3 steps/epoch
    full = Trainer(cfg, ds)
    full.fit()

    first = Trainer(cfg, ds)
    seen = []
    res = first.fit(
        progress=lambda p: seen.append(p), should_cancel=lambda: first.step >= 4, checkpoint_dir=tmp_path
    )
    assert res.cancelled and res.step == 4 and res.checkpoint
    assert [p.step for p in seen if p.kind == "step"][:4] == [1, 2, 3, 4]
    assert seen[0].total_steps == 6 and seen[0].eta_s >= 0

    resumed = Trainer(cfg, ds)
    resumed.load_checkpoint(res.checkpoint)
    assert resumed.step == 4
    assert resumed.fit().step == 6
    assert torch.allclose(params(resumed.net), params(full.net), atol=1e-6)
    assert not torch.allclose(params(first.net), params(full.net), atol=1e-6)


# Trains in a fresh interpreter and prints a hash of the weights and the validation loss.
TRAIN_AND_HASH = """
import hashlib, numpy as np
from tests.core.test_train import bar_dataset, params
from backseat.train import TrainConfig, Trainer
ds = bar_dataset(48, seed=2)
cfg = TrainConfig(lr=1e-3, batch_size=16, epochs=2, seed=3, threads=2)
t = Trainer(cfg, ds, ds.subset(np.arange(48)))
r = t.fit()
print(hashlib.sha256(params(t.net).numpy().tobytes()).hexdigest(), repr(r.history[-1]["val_loss"]))
"""


def test_the_same_seed_trains_the_same_weights_in_another_process():
    """A benchmark run twice on one machine gives the same models: nothing depends on the
    process (hash seeds, set order, timing). The last bits do depend on the CPU's vector
    extension (AVX2 or AVX-512: oneDNN's kernels) and on the thread count (2 here)."""
    runs = [
        subprocess.run(
            [sys.executable, "-c", TRAIN_AND_HASH],
            cwd=ROOT,
            env={**os.environ, "PYTHONHASHSEED": str(hash_seed)},
            capture_output=True,
            text=True,
            timeout=300,
            check=True,
        ).stdout.split()
        for hash_seed in (1, 2)
    ]
    assert runs[0] == runs[1] and len(runs[0]) == 2


def test_fnet_trains_and_bad_config_is_refused():
    ds = bar_dataset(16)
    trainer = Trainer(TrainConfig(loss="fnet", lr=1e-3, batch_size=8, epochs=1, threads=1), ds)
    m = trainer.train_step(next(ds.batches(8)))
    assert np.isfinite(m["train_loss"])
    with pytest.raises(ValueError, match="loss='huber'"):
        TrainConfig(loss="huber")
    with pytest.raises(ValueError, match="unknown config fields"):
        TrainConfig.from_dict({"lossy": 1})


@pytest.mark.parametrize("loss", ["exponential", "inverse", "absolute", "weighted", "corrected"])
def test_every_loss_runs_a_step(loss):
    ds = bar_dataset(8)
    trainer = Trainer(TrainConfig(loss=loss, alpha=0.1, lr=1e-4, batch_size=8, threads=1), ds)
    assert np.isfinite(trainer.train_step(next(ds.batches(8)))["train_loss"])


def test_cli_train_and_feedback(tmp_path):
    from backseat.commands.train import register

    app = typer.Typer()
    register(app)
    rng = np.random.default_rng(0)
    n = 30
    for k in range(2):
        d = Drive(
            theta=rng.uniform(-0.5, 0.5, n),
            t=np.arange(n) / 4.0,
            speed=np.ones(n),
            pose=np.zeros((n, 3)),
            frames=rng.integers(0, 256, (n, 60, 80, 3), dtype=np.uint8),
        )
        root = d.save(tmp_path / f"drive{k}")
        rows = "".join(f"{i},{rng.uniform(-10, 10):.2f}\n" for i in range(0, n, 2))
        (root / "labels.csv").write_text("frame,correction_deg\n" + rows)
    out = tmp_path / "model"
    r = CliRunner().invoke(
        app,
        [
            "train",
            "--drives",
            str(tmp_path / "drive0"),
            "--drives",
            str(tmp_path / "drive1"),
            "--out",
            str(out),
            "--batch-size",
            "8",
            "--epochs",
            "1",
            "--max-steps",
            "2",
            "--threads",
            "1",
            "--lr",
            "1e-4",
        ],
    )
    assert r.exit_code == 0, r.output
    doc = json.loads((out / "config.json").read_text())
    # the settings not typed are TrainConfig's (the job form's), the typed ones as given
    assert doc["step"] == 2 and doc["config"]["loss"] == TrainConfig().loss
    assert (doc["config"]["lr"], doc["config"]["batch_size"]) == (1e-4, 8)

    csv = tmp_path / "a.csv"
    csv.write_text(
        "".join(
            f"C:\\x\\IMG\\center(theta=0)_2018_03_21_19_00_{i:02d}_000.jpg,null,null,{th},{c},1,0,15,"
            f"{i},1.6,0,1,0,0,0\n"
            for i, (th, c) in enumerate([(0.1, 10), (0.1, -10), (-0.2, 0)])
        )
    )
    r = CliRunner().invoke(app, ["feedback", str(csv), "--second-pass", str(csv)])
    assert r.exit_code == 0, r.output
    row = json.loads(r.output.strip().splitlines()[-1])
    assert row["negative"] == pytest.approx(1 / 3) and row["agreement"]["pearson_r"] == 1.0
