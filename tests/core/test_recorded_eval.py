"""A model measured on a snapshot's recorded drives (backseat/recorded_eval.py): offline metrics
on the labeled frames and the replay closed loop, through the snapshot files a worker reads."""

from __future__ import annotations

import numpy as np
import pytest

from backseat.recorded_eval import RecordedEvalError, evaluate_recorded
from backseat.sim.demonstrators import OptimalDriver
from backseat.sim.record import record
from backseat.snapshot import SnapshotDrive, load_snapshot, write_snapshot


@pytest.fixture(scope="module")
def snapshot(tmp_path_factory):
    root = tmp_path_factory.mktemp("recorded")
    entries = []
    for k, seed in enumerate((1_500_000, 1_500_001)):
        d = record(OptimalDriver(), seconds=4.0, seed=k, track="paper-like", track_seed=seed)
        d.save(root / "drives" / str(k))
        idx = np.arange(0, len(d), 10)
        c = np.where(np.arange(len(idx)) % 3 == 0, 6.0, 0.0).astype(np.float32)
        entries.append(
            SnapshotDrive(
                path=f"drives/{k}",
                frames=idx,
                theta=d.theta[idx],
                correction_deg=c,
                f=np.where(c > 0, -0.3, 1.0).astype(np.float32),
                n_frames=len(d),
                id=k,
                name=f"drive {k}",
            )
        )
    write_snapshot(root / "snap", entries, feedback_params={}, normalizer_deg=6.0, name="held out")
    return load_snapshot(root / "snap", root)


def test_offline_metrics_of_a_model_that_steers_straight(snapshot):
    res = evaluate_recorded("offline", lambda x: np.zeros(len(x), np.float32), snapshot)
    theta = np.concatenate([d.theta for d in snapshot.drives]) * 50.0
    f = np.concatenate([d.f for d in snapshot.drives])
    assert res.summary["mae_recorded_deg"] == pytest.approx(np.abs(theta[f > 0]).mean(), rel=1e-5)
    assert res.summary["smoothness_deg_s"] == 0.0
    assert [r["drive_id"] for r in res.drives] == [0, 1]
    series = res.drives[0]["series"]
    assert len(series["t"]) == len(snapshot.drives[0]) and set(series) >= {"predicted_deg", "target_deg"}


def test_replay_of_a_hard_right_model_is_taken_over_and_a_straight_path_one_is_not(snapshot):
    bad = evaluate_recorded("replay", lambda x: np.full(len(x), 0.3, np.float32), snapshot)
    assert bad.summary["interventions"] >= 2 and bad.summary["autonomy_pct"] < 100.0
    assert bad.summary["drives"] == 2 and bad.skipped == []
    # the scripted driver's own steering, frame by frame, stays on its path (the replay's oracle)
    drives = snapshot.load_drives(frames=False)
    step = {"i": 0}

    def as_recorded(x):
        i = step["i"]
        step["i"] += 1
        return np.array([drives[0].theta[i], drives[1].theta[i]], np.float32)[: len(x)]

    good = evaluate_recorded("replay", as_recorded, snapshot)
    assert good.summary["interventions"] == 0 and good.summary["autonomy_pct"] == 100.0


def test_replay_needs_a_known_camera(tmp_path):
    d = record(OptimalDriver(), seconds=1.0, seed=0, track="paper-like", track_seed=1_500_000)
    d.meta.pop("camera")
    d.save(tmp_path / "drives" / "0")
    sd = SnapshotDrive(
        path="drives/0",
        frames=np.arange(len(d)),
        theta=d.theta,
        correction_deg=np.zeros(len(d), np.float32),
        f=np.ones(len(d), np.float32),
        n_frames=len(d),
    )
    write_snapshot(tmp_path / "snap", [sd], feedback_params={}, normalizer_deg=None, name="dash cam")
    snap = load_snapshot(tmp_path / "snap", tmp_path)
    with pytest.raises(RecordedEvalError, match="no drive of snapshot 'dash cam' has a known camera"):
        evaluate_recorded("replay", lambda x: np.zeros(len(x), np.float32), snap)
    assert evaluate_recorded("offline", lambda x: np.zeros(len(x), np.float32), snap).summary[
        "frames"
    ] == len(d)


def test_validation_frames_are_the_ones_the_trainer_holds_out(snapshot):
    ds = snapshot.dataset(flip=False, workers=1)
    _, va = ds.split(**snapshot.split_params)
    drives = snapshot.load_drives(frames=False)
    val = snapshot.validation_frames([d.t for d in drives])
    expected = np.concatenate([d.theta[v] for d, v in zip(drives, val, strict=True)])
    assert 0 < len(expected) < ds.n_frames
    assert np.allclose(np.sort(va.theta.numpy()), np.sort(expected))


def test_validation_split_evaluates_only_held_out_frames(snapshot):
    steer = lambda x: np.zeros(len(x), np.float32)  # noqa: E731
    everything = evaluate_recorded("offline", steer, snapshot)
    held_out = evaluate_recorded("offline", steer, snapshot, split="validation")
    drives = snapshot.load_drives(frames=False)
    n_val = sum(len(v) for v in snapshot.validation_frames([d.t for d in drives]))
    assert held_out.summary["frames"] == n_val < everything.summary["frames"]
    with pytest.raises(RecordedEvalError, match="split 'test' is not one of validation, all"):
        evaluate_recorded("offline", steer, snapshot, split="test")


def test_offline_draws_the_steering_on_the_first_drive_as_a_video(snapshot, tmp_path):
    import cv2

    res = evaluate_recorded(
        "offline", lambda x: np.full(len(x), 0.1, np.float32), snapshot, video_dir=tmp_path
    )
    assert "video" in res.drives[0] and "video" not in res.drives[1]
    cap = cv2.VideoCapture(res.drives[0]["video"])
    ok, frame = cap.read()
    n = 1 + sum(1 for _ in iter(lambda: cap.read()[0], False))
    assert ok and frame.shape[:2] == (360, 480)  # drawn 3x the camera's 160x120
    assert n == len(snapshot.drives[0])


def test_replay_on_the_validation_frames_of_a_capped_job(tmp_path):
    """Every frame labeled at 20 Hz, a job capped at 100 of its 320 rows (as the smoke preset's
    max_frames): the held-out frames are ~3 recorded frames apart, and replay still finds the
    stretch they span (before: every gap read as a cut, "no stretch of 2 s or more")."""
    entries = []
    for k in range(2):
        d = record(OptimalDriver(), seconds=8.0, seed=k, track="paper-like", track_seed=1_500_000 + k)
        d.save(tmp_path / "drives" / str(k))
        n = len(d)
        entries.append(
            SnapshotDrive(
                path=f"drives/{k}",
                frames=np.arange(n),
                theta=d.theta,
                correction_deg=np.zeros(n, np.float32),
                f=np.ones(n, np.float32),
                n_frames=n,
                id=k,
                name=f"drive {k}",
            )
        )
    write_snapshot(tmp_path / "snap", entries, feedback_params={}, normalizer_deg=None, name="car", fps=None)
    snap = load_snapshot(tmp_path / "snap", tmp_path)
    steer = lambda x: np.zeros(len(x), np.float32)  # noqa: E731
    res = evaluate_recorded("replay", steer, snap, split="validation", max_frames=100)
    assert res.summary["drives"] >= 1 and all(r["duration_s"] >= 2.0 for r in res.drives)
    val = snap.validation_frames([d.t for d in snap.load_drives(frames=False)], 100)
    held = [v for v in val if len(v)]
    assert held and max(np.diff(v).max() for v in held if len(v) > 1) > 2  # thinned by the cap
