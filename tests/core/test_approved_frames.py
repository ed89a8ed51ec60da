"""A drive-along's approved frames (the person watched and let the model drive): found from the
saved drive, carried through a snapshot into the dataset, and weighed by
``TrainConfig.approved_weight`` in training."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from backseat import interventions
from backseat.datasets import FeedbackDataset, Preprocess
from backseat.drive import Drive
from backseat.feedback import compute_feedback
from backseat.sim.drive_along import DriveAlong, TakeoverSettings
from backseat.sim.live import LiveDrive
from backseat.snapshot import SnapshotDrive, load_snapshot, write_snapshot
from backseat.train import TrainConfig, Trainer

torch.set_num_threads(1)
PRE = Preprocess(12, 16)
MODEL = 0.0


def drive_along() -> tuple[Drive, np.ndarray, list[str]]:
    """40 steps: 10 let be, 10 taken over (with the 0.5 s hold), 10 nudged, 10 let be."""
    da = DriveAlong(LiveDrive(track="easy", seed=2, time_limit_s=10), TakeoverSettings(hold_s=0.0))
    for stick in [0.0] * 10 + [0.35] * 10 + [0.1] * 10 + [0.0] * 10:
        da.step(MODEL, stick, False)
    frames = np.random.default_rng(0).integers(0, 256, (len(da.records), 24, 32, 3), dtype=np.uint8)
    return da.to_drive(frames, meta={"name": "along"}), da.labels(), da.kinds()


def test_the_approved_frames_are_the_drive_alongs_frames_let_be():
    drive, labels, kinds = drive_along()
    mask = interventions.approved_mask(drive.meta, labels)
    assert mask.tolist() == [k == "approved" for k in kinds]
    assert mask.sum() == 20 and not mask[10:30].any()
    # a later offline label on a let-be frame makes it a correction, not an approval
    relabeled = labels.copy()
    relabeled[3] = 2.0
    assert not interventions.approved_mask(drive.meta, relabeled)[3]
    # a drive that is not a drive-along has no approved frames, even with zero corrections
    car = {"name": "car", interventions.KEY: drive.meta[interventions.KEY]}
    assert not interventions.approved_mask(car, np.zeros(len(drive))).any()


def test_a_snapshot_of_a_drive_along_gives_its_dataset_the_approved_frames(tmp_path):
    drive, labels, kinds = drive_along()
    root = tmp_path / "storage"
    drive.save(root / "drives" / "4")
    every = np.arange(len(drive))
    fb = compute_feedback(drive.theta, labels, eps_deg=5.0)
    sd = SnapshotDrive(
        path="drives/4",
        id=4,
        frames=every,
        theta=drive.theta,
        correction_deg=labels,
        f=fb,
        n_frames=len(drive),
    )
    out = write_snapshot(
        root / "snapshots" / "1", [sd], feedback_params=dict(fb.params), normalizer_deg=1.0, fps=None
    )
    ds = load_snapshot(out, root).dataset(preprocess=PRE)
    assert ds.approved.tolist() == [k == "approved" for k in kinds]
    # a flipped example is the same frame: it keeps its mark
    batch = ds.batch(torch.tensor([0, 15, 40, 55]))
    assert batch["approved"].tolist() == [True, False, True, False]


def dataset(n: int = 48, approved_every: int = 2, seed: int = 0) -> FeedbackDataset:
    rng = np.random.default_rng(seed)
    return FeedbackDataset(
        torch.from_numpy(rng.integers(0, 256, (n, 3, 66, 200), dtype=np.uint8)),
        rng.uniform(-0.5, 0.5, n),
        rng.uniform(-1, 1, n),
        correction=rng.uniform(-0.2, 0.2, n),
        approved=np.arange(n) % approved_every == 0,
        flip=False,
    )


def fit(ds: FeedbackDataset, **cfg: float) -> Trainer:
    trainer = Trainer(
        TrainConfig(batch_size=8, epochs=2, patience=None, seed=3, **cfg), ds, ds.subset(range(8))
    )
    trainer.fit()
    return trainer


def test_weight_zero_trains_as_if_the_approved_frames_were_not_there():
    ds = dataset()
    without = ds.subset(np.flatnonzero(~ds.approved.numpy()))
    a, b = fit(ds, approved_weight=0.0), fit(without, approved_weight=0.0)
    assert a.train_ds.n_frames == 24 and a.step == b.step
    for (name, p), q in zip(a.net.state_dict().items(), b.net.state_dict().values(), strict=True):
        assert torch.equal(p, q), name
    # weight 1: every frame counts, the approvals pull the model toward its own steering
    c = fit(ds, approved_weight=1.0)
    assert c.train_ds.n_frames == 48 and c.step == 2 * a.step


def test_a_partial_weight_weighs_each_approved_example_in_the_batch_mean():
    ds = dataset(8)
    trainer = Trainer(TrainConfig(batch_size=8, approved_weight=0.25, loss="scalar"), ds)
    batch = ds.batch(torch.arange(8))
    loss, pred = trainer.compute_loss(batch)
    per = batch["f"] * (batch["theta"] - pred) ** 2
    w = torch.where(batch["approved"], 0.25, 1.0)
    assert float(loss) == pytest.approx(float((w * per).sum() / w.sum()), rel=1e-5)
    assert float(loss) != pytest.approx(float(per.mean()), rel=1e-3)


def test_weight_zero_on_approvals_alone_is_refused_with_the_reason():
    with pytest.raises(ValueError, match="approved_weight=0 leaves no training frames"):
        Trainer(TrainConfig(approved_weight=0.0), dataset(8, approved_every=1))
