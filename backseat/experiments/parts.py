"""Labeled drives as training data: feedback over them all, then 2 fps frames (the paper's
preparation, as bench/reproduce.py and bench/rounds.py train on it)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from backseat.datasets import subsample_indices
from backseat.drive import Drive
from backseat.feedback import compute_feedback, feedback_summary
from backseat.interventions import approved_mask

Render = Callable[[Drive, np.ndarray], np.ndarray]
"""The frames of a drive's frames ``idx`` (an env renders them at the logged poses)."""


class LabeledDrive(NamedTuple):
    """A drive recorded without frames, with its corrections (degrees, one per frame)."""

    kind: str
    """'optimal' (feedback 1, as in the paper), a demonstrator's kind, 'rollout', ..."""
    drive: Drive
    c: np.ndarray
    render: Render


def rendered_by(env: Any) -> Render:
    """A drive's frames rendered by ``env`` (a ``LaneFollowEnv`` on the drive's track)."""

    def render(drive: Drive, idx: np.ndarray) -> np.ndarray:
        return np.asarray(env.render_poses(drive.pose[idx]))

    return render


@dataclass
class Part:
    """One recorded (or replayed) drive at 2 fps with frames, feedback and corrections."""

    kind: str
    drive: Drive
    f: np.ndarray
    c: np.ndarray
    stats: dict[str, Any] = field(default_factory=dict)
    approved: np.ndarray | None = None
    """Frames a drive-along's person let be (:func:`backseat.interventions.approved_mask`)."""


def subsample_drive(drive: Drive, idx: np.ndarray, frames: np.ndarray | None = None) -> Drive:
    """The drive's frames ``idx`` with these images (None: telemetry only); same meta."""
    return Drive(
        theta=drive.theta[idx],
        t=drive.t[idx],
        speed=drive.speed[idx],
        pose=drive.pose[idx],
        frames=frames,
        theta_max_deg=drive.theta_max_deg,
        meta=drive.meta,
    )


def feedback_parts(raw: list[LabeledDrive], fps: float = 2.0) -> list[Part]:
    """Feedback over the labeled drives (one normalization scope: all of them; the optimal
    drives get f = 1 as in the paper), then ``fps`` subsampling and frames."""
    labeled = [(d, c) for kind, d, c, _ in raw if kind != "optimal"]
    f_all = (
        compute_feedback(
            np.concatenate([d.theta for d, _ in labeled]),
            np.concatenate([c for _, c in labeled]),
            eps_deg=5.0,
            normalize="max",
        )
        if labeled
        else np.zeros(0, np.float32)
    )
    parts, k = [], 0
    for kind, d, c, render in raw:
        if kind == "optimal":
            f = np.ones(len(d), np.float32)
        else:
            f = np.asarray(f_all[k : k + len(d)], np.float32)
            k += len(d)
        idx = subsample_indices(d.t, fps)
        frames = render(d, idx)
        ok = approved_mask(d.meta, c)[idx]  # before subsampling: the meta's spans are frame indices
        parts.append(
            Part(kind, subsample_drive(d, idx, frames), f[idx], c[idx].astype(np.float32), approved=ok)
        )
    return parts


def describe_parts(parts: list[Part]) -> dict[str, Any]:
    """Per kind: frames, minutes, the feedback's summary, mean |θ| and |c| (degrees)."""
    out: dict[str, Any] = {}
    for kind in dict.fromkeys(p.kind for p in parts):
        ps = [p for p in parts if p.kind == kind]
        f = np.concatenate([p.f for p in ps])
        th = np.concatenate([p.drive.theta for p in ps])
        c = np.concatenate([p.c for p in ps])
        out[kind] = {
            "frames_2fps": int(len(f)),
            "minutes": round(sum(p.drive.duration_s for p in ps) / 60, 2),
            **{k: round(v, 4) for k, v in feedback_summary(f).items()},
            "mean_abs_theta_deg": round(float(np.abs(th).mean() * 50), 2) if len(th) else 0.0,
            "mean_abs_correction_deg": round(float(np.abs(c).mean()), 2) if len(c) else 0.0,
            # positive only because the driver already steers the way the correction says:
            # under-correcting frames, which thresholding (behavioral cloning) weighs as fully good
            "positive_but_corrected": round(float(np.mean((f > 0) & (np.abs(c) > 5.0))), 4)
            if len(f)
            else 0.0,
        }
    return out


def minutes_of(raw: list[LabeledDrive], fps: float = 20.0) -> float:
    """Minutes of driving in ``raw`` (frames at the simulator's ``fps``)."""
    return sum(len(d) for _, d, _, _ in raw) / fps / 60.0
