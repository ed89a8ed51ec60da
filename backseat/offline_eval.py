"""Offline evaluation: how a model steers on recorded, labeled drives (Donkeycar's
``tubplot``, with the labels Backseat has beside the recording).

Per frame: the prediction θ̂, the recorded θ, the corrected target θ + c (what the annotators
asked for, clipped to ±θ_max) and the feedback f. Metrics, all in degrees:

- ``mae_recorded_deg`` / ``rmse_recorded_deg``: against θ on the frames with f > 0 (where the
  driver was doing fine; the paper's cloning error);
- ``mae_target_deg`` / ``rmse_target_deg``: against θ + c on every frame;
- ``toward_correction_share``: on frames with a correction beyond ``min_correction_deg``, the
  share where the model steers from θ toward the correction's side (sign(θ̂ − θ) = sign(c));
- ``smoothness_deg_s`` against ``human_smoothness_deg_s``: mean |Δθ| per second of the
  prediction and of the recording.

It measures agreement with people on frames they drove, not driving: a model can score well
here and still drift where nobody drove (see ``backseat.replay`` for the closed loop).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

MIN_CORRECTION_DEG = 1.0
"""Smaller corrections count as none for ``toward_correction_share`` (stick noise)."""


@dataclass(frozen=True)
class LabeledDrive:
    """One drive's per-frame data, θ normalized to [-1, 1], c in degrees."""

    theta: np.ndarray
    correction_deg: np.ndarray
    feedback: np.ndarray
    t: np.ndarray
    theta_max_deg: float

    def __post_init__(self) -> None:
        n = len(self.theta)
        if not (len(self.correction_deg) == len(self.feedback) == len(self.t) == n):
            raise ValueError(f"theta, correction_deg, feedback and t must have one row per frame ({n})")

    def target_deg(self) -> np.ndarray:
        """θ + c in degrees, clipped to the steering range."""
        m = self.theta_max_deg
        out: np.ndarray = np.clip(np.asarray(self.theta, np.float64) * m + self.correction_deg, -m, m)
        return out


def _smoothness(theta_deg: np.ndarray, t: np.ndarray) -> float:
    if len(theta_deg) < 2:
        return 0.0
    dt = np.diff(t)
    ok = dt > 0
    return float(np.sum(np.abs(np.diff(theta_deg))[ok]) / max(float(np.sum(dt[ok])), 1e-9))


def frame_table(pred: np.ndarray, drive: LabeledDrive) -> dict[str, list[float]]:
    """Per frame, for a plot: t, predicted, recorded and target θ in degrees, and f."""
    m = drive.theta_max_deg
    return {
        "t": [round(float(x), 4) for x in drive.t],
        "predicted_deg": [round(float(x) * m, 3) for x in pred],
        "recorded_deg": [round(float(x) * m, 3) for x in drive.theta],
        "target_deg": [round(float(x), 3) for x in drive.target_deg()],
        "feedback": [round(float(x), 4) for x in drive.feedback],
    }


def metrics(
    preds: Sequence[np.ndarray],
    drives: Sequence[LabeledDrive],
    *,
    min_correction_deg: float = MIN_CORRECTION_DEG,
) -> dict[str, float]:
    """The metrics above over every frame of ``drives`` (``preds``: normalized θ̂ per drive)."""
    if len(preds) != len(drives) or not drives:
        raise ValueError("one prediction array per drive, and at least one drive")
    err_rec, err_tgt, toward, smooth, human, secs = [], [], [], [], [], []
    for p, d in zip(preds, drives, strict=True):
        p = np.asarray(p, np.float64)
        if len(p) != len(d.theta):
            raise ValueError(f"{len(p)} predictions for a drive of {len(d.theta)} frames")
        m = d.theta_max_deg
        pred_deg, rec_deg = p * m, np.asarray(d.theta, np.float64) * m
        err_rec.append((pred_deg - rec_deg)[np.asarray(d.feedback) > 0])
        err_tgt.append(pred_deg - d.target_deg())
        c = np.asarray(d.correction_deg, np.float64)
        corrected = np.abs(c) > min_correction_deg
        toward.append(np.sign(pred_deg - rec_deg)[corrected] == np.sign(c[corrected]))
        span = float(d.t[-1] - d.t[0]) if len(d.t) > 1 else 0.0
        smooth.append(_smoothness(pred_deg, d.t) * span)
        human.append(_smoothness(rec_deg, d.t) * span)
        secs.append(span)
    er, et, tw = np.concatenate(err_rec), np.concatenate(err_tgt), np.concatenate(toward)
    total_s = max(sum(secs), 1e-9)
    nan = float("nan")
    return {
        "frames": float(len(et)),
        "mae_recorded_deg": float(np.abs(er).mean()) if len(er) else nan,
        "rmse_recorded_deg": float(np.sqrt((er**2).mean())) if len(er) else nan,
        "mae_target_deg": float(np.abs(et).mean()),
        "rmse_target_deg": float(np.sqrt((et**2).mean())),
        "corrected_frames": float(len(tw)),
        "toward_correction_share": float(tw.mean()) if len(tw) else nan,
        "smoothness_deg_s": sum(smooth) / total_s,
        "human_smoothness_deg_s": sum(human) / total_s,
    }
