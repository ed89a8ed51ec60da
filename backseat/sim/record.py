"""Record a scripted demonstrator's drive in the core's drive format, and store synthetic labels
beside it.

Frame i is the camera image the driver saw; θ_i is the (rate-limited) steering the car then
drove with for one step; pose_i and speed_i are the car's state when frame i was taken.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from backseat.drive import Drive
from backseat.sim.demonstrators import Driver
from backseat.sim.env import LaneFollowEnv

LABELS_DIR = "labels"
"""Synthetic labels go in ``<drive>/labels/<annotator>.csv`` (``frame,t,correction_deg``);
the drive format ignores the folder, so labels stay per-annotator data beside the drive."""


def record(
    driver: Driver,
    *,
    env: LaneFollowEnv | None = None,
    seconds: float = 60.0,
    seed: int = 0,
    frames: bool = True,
    progress: Callable[[int, int], None] | None = None,
    **env_kwargs: Any,
) -> Drive:
    """Drive ``driver`` for ``seconds`` of simulated time and return the drive.

    ``env`` defaults to ``LaneFollowEnv(track_seed=seed, time_limit_s=seconds, **env_kwargs)``
    (a training-split track). Recording stops early if the car leaves the road (recorded in
    ``meta["reason"]``). ``progress(step, total)`` is called every step.
    """
    if env is None:
        env_kwargs.setdefault("track_seed", seed)
        env = LaneFollowEnv(time_limit_s=seconds, **env_kwargs)
    env = env.unwrapped  # type: ignore[assignment]
    driver.bind(env)
    obs, info = env.reset(seed=seed)
    total = int(round(seconds * env.fps))
    thetas, ts, speeds, poses, imgs = [], [], [], [], []
    reason = None
    for k in range(total):
        pose = (info["x"], info["y"], info["yaw"])
        speed, t = info["speed"], info["t"]
        action = driver(obs)
        frame = obs
        obs, _, terminated, truncated, info = env.step(np.array([action], np.float32))
        thetas.append(info["theta"])
        ts.append(t)
        speeds.append(speed)
        poses.append(pose)
        if frames:
            imgs.append(frame)
        if progress is not None:
            progress(k + 1, total)
        if terminated or truncated:
            reason = info["reason"]
            if terminated:
                break
    meta = {
        **env.config(),
        **driver.describe(),
        "seed": seed,
        "seconds": seconds,
        "reason": reason,
        "simulator": "backseat/LaneFollow-v0",
    }
    return Drive(
        theta=np.asarray(thetas),
        t=np.asarray(ts),
        speed=np.asarray(speeds),
        pose=np.asarray(poses),
        frames=np.stack(imgs) if frames and imgs else None,
        theta_max_deg=env.vehicle.theta_max_deg,
        meta=meta,
    )


def save_labels(drive_dir: str | Path, name: str, drive: Drive, corrections: np.ndarray) -> Path:
    """Write one annotator's corrections (degrees, one per frame) beside a saved drive."""
    corrections = np.asarray(corrections, dtype=np.float64).reshape(-1)
    if len(corrections) != len(drive):
        raise ValueError(f"{name}: {len(corrections)} corrections for a drive of {len(drive)} frames")
    folder = Path(drive_dir) / LABELS_DIR
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["frame", "t", "correction_deg"])
        for i, (t, c) in enumerate(zip(drive.t, corrections, strict=True)):
            w.writerow([i, f"{t:.6f}", f"{c:.4f}"])
    return path


def load_labels(drive_dir: str | Path) -> dict[str, np.ndarray]:
    """All annotators' corrections saved beside a drive, by annotator name."""
    out: dict[str, np.ndarray] = {}
    folder = Path(drive_dir) / LABELS_DIR
    for path in sorted(folder.glob("*.csv")):
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
        out[path.stem] = np.array([float(r["correction_deg"]) for r in rows], np.float32)
    return out
