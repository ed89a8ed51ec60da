"""Dataset snapshots: round trip on disk, the frozen normalizer, the dataset they build."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from backseat.datasets import Preprocess
from backseat.drive import Drive
from backseat.feedback import compute_feedback
from backseat.snapshot import SnapshotDrive, SnapshotError, load_snapshot, write_snapshot

torch.set_num_threads(1)
PRE = Preprocess(12, 16)


def make_drive(n=40, fps=20.0, seed=0):
    rng = np.random.default_rng(seed)
    return Drive(
        theta=rng.uniform(-1, 1, n),
        t=np.arange(n) / fps,
        speed=np.full(n, 5.0),
        pose=np.zeros((n, 3)),
        frames=rng.integers(0, 256, (n, 24, 32, 3), dtype=np.uint8),
        meta={"name": f"drive-{seed}"},
    )


def snap_drive(drive: Drive, drive_id: int, labeled: np.ndarray, c_deg: np.ndarray, f: np.ndarray):
    return SnapshotDrive(
        path=f"drives/{drive_id}",
        id=drive_id,
        name=f"drive-{drive_id}",
        frames=labeled,
        theta=drive.theta[labeled],
        correction_deg=c_deg,
        f=f,
        theta_max_deg=drive.theta_max_deg,
        n_frames=len(drive),
    )


@pytest.fixture
def stored(tmp_path):
    """Two drives in storage layout plus a snapshot of their labeled frames."""
    drives = {1: make_drive(40, seed=1), 2: make_drive(30, seed=2)}
    for i, d in drives.items():
        d.save(tmp_path / "storage" / "drives" / str(i))
    labeled = {1: np.arange(0, 40, 2), 2: np.arange(30)}  # drive 1: every other frame only
    rng = np.random.default_rng(5)
    corr = {i: rng.uniform(-15, 15, len(labeled[i])) for i in drives}
    theta = np.concatenate([drives[i].theta[labeled[i]] for i in drives])
    c_all = np.concatenate([corr[i] for i in drives])
    fb = compute_feedback(theta, c_all, eps_deg=5.0)
    split = len(labeled[1])
    sds = [
        snap_drive(drives[1], 1, labeled[1], corr[1], fb[:split]),
        snap_drive(drives[2], 2, labeled[2], corr[2], fb[split:]),
    ]
    out = write_snapshot(
        tmp_path / "storage" / "snapshots" / "9",
        sds,
        feedback_params={**fb.params, "scope": "dataset", "aggregate": "mean"},
        normalizer_deg=fb.normalizer_deg["*"],
        name="first",
        fps=None,
        snapshot_id=9,
    )
    return tmp_path / "storage", out, drives, fb


def test_round_trip_keeps_params_normalizer_and_labels(stored):
    root, out, drives, fb = stored
    doc = json.loads((out / "snapshot.json").read_text())
    assert doc["format"] == "backseat-snapshot/1"
    assert [d["path"] for d in doc["drives"]] == ["drives/1", "drives/2"]
    assert doc["normalizer_deg"] == pytest.approx(fb.normalizer_deg["*"])
    assert doc["n_frames"] == 50
    snap = load_snapshot(out, root)
    assert snap.name == "first" and snap.n_frames == 50
    assert snap.feedback_params["eps_deg"] == 5.0 and snap.feedback_params["scope"] == "dataset"
    assert snap.normalizer_deg == pytest.approx(fb.normalizer_deg["*"])
    np.testing.assert_allclose(np.concatenate([d.f for d in snap.drives]), fb, atol=1e-6)
    assert snap.drives[0].n_frames == 40 and snap.drives[0].theta_max_deg == 50.0


def test_dataset_uses_only_labeled_frames_and_frozen_feedback(stored):
    root, out, drives, fb = stored
    snap = load_snapshot(out, root)
    ds = snap.dataset(preprocess=PRE, fps="snapshot", flip=True)  # snapshot recorded fps=None
    assert ds.n_frames == 50 and len(ds) == 100
    assert ds.input_hw == (12, 16)
    np.testing.assert_allclose(ds.f.numpy(), fb, atol=1e-6)
    np.testing.assert_allclose(ds.theta.numpy()[:20], drives[1].theta[::2], atol=1e-5)
    # corrections arrive in normalized theta units, as the 'corrected' loss wants
    np.testing.assert_allclose(ds.correction.numpy()[:20], snap.drives[0].correction_deg / 50.0, atol=1e-5)
    assert ds.meta["snapshot"]["normalizer_deg"] == pytest.approx(fb.normalizer_deg["*"])
    # 2 fps keeps frames 0, 10, 20, 30 of drive 1 (all labeled) and 0, 10, 20 of drive 2
    assert snap.dataset(preprocess=PRE, fps=2.0).n_frames == 4 + 3


def test_mismatched_drive_is_refused(stored, tmp_path):
    root, out, _drives, _fb = stored
    make_drive(25, seed=1).save(root / "drives" / "1")  # a different drive at the same path
    with pytest.raises(SnapshotError, match="drives/1.*25 frames.*expects 40"):
        load_snapshot(out, root).dataset(preprocess=PRE)


def test_invalid_inputs_name_the_drive(tmp_path):
    with pytest.raises(SnapshotError, match="drive x: f has 1 rows"):
        SnapshotDrive(path="x", frames=[0, 1], theta=[0, 0], correction_deg=[0, 0], f=[1])
    with pytest.raises(SnapshotError, match="frame 3: f=2.0"):
        SnapshotDrive(path="x", frames=[3], theta=[0], correction_deg=[0], f=[2.0])
    with pytest.raises(SnapshotError, match="missing"):
        load_snapshot(tmp_path / "nope")
