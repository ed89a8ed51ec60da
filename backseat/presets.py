"""Named training presets: what a training job is when a user picks one by name.

One table for the web's job form, the REST API (``preset`` of a job or a grid) and
``backseat train --preset``. A preset sets :class:`backseat.train.TrainConfig` fields (the
rest keep their defaults: the learning rate, for one, comes from the network), the job's
data (``max_frames``) and its evaluation (``trials``, ``max_seconds``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from backseat.losses import BEHAVIORAL_CLONING


@dataclass(frozen=True)
class TrainingPreset:
    title: str
    note: str
    """What it does, in a sentence, for the job form."""
    duration: str
    """How long it should take on the seeded Demo project with 2 CPU cores, for the job form."""
    train: dict[str, Any] = field(default_factory=dict)
    """TrainConfig fields."""
    data: dict[str, Any] = field(default_factory=dict)
    """Job fields about the data (``max_frames``)."""
    evaluate: dict[str, Any] = field(default_factory=dict)
    """Evaluation fields (``trials``, ``max_seconds``)."""


FULL_JOB_DURATION = "about 1 min of training and 3 min of evaluation"
"""A full-sized preset on the Demo: bench/demo_quality.py measured 56 s of training and 219 s
from queueing to the leaderboard on 2 quiet cores (8 trials, each lasting the 300 s limit)."""

PRESETS: dict[str, TrainingPreset] = {
    "backseat": TrainingPreset(
        "Backseat (corrected target)",
        "Regress toward the steering the annotators asked for (θ + c): the benchmark's best "
        "method. Trains until the validation loss stops improving, keeps the best weights; "
        "8 trials on the paper-like track.",
        FULL_JOB_DURATION,
        train={"loss": "corrected", "alpha": 1.0, "threshold": False},
        evaluate={"trials": 8},
    ),
    "paper": TrainingPreset(
        "ReNeg scalar (paper)",
        "The paper's loss f·D² with negative examples (α = 1), at the network's learning rate; "
        "early stopping as above; 8 trials.",
        FULL_JOB_DURATION,
        train={"loss": "scalar", "alpha": 1.0, "threshold": False},
        evaluate={"trials": 8},
    ),
    "bc": TrainingPreset(
        "Behavioral cloning",
        "The baseline: MSE on the frames with positive feedback only (threshold f, α = 0); 8 trials.",
        FULL_JOB_DURATION,
        train=dict(BEHAVIORAL_CLONING),
        evaluate={"trials": 8},
    ),
    "smoke": TrainingPreset(
        "Smoke test",
        "Checks the pipeline, not the model: 200 frames, 1 epoch, one 20 s trial.",
        "under a minute",
        train={"epochs": 1, "patience": None},
        data={"max_frames": 200},
        evaluate={"trials": 1, "max_seconds": 20.0},
    ),
}
DEFAULT_PRESET = "backseat"
"""The preset a new job starts from (the job form's first choice)."""


def train_settings(preset: str | None, values: dict[str, Any], given: set[str]) -> dict[str, Any]:
    """``values`` (TrainConfig settings) with the preset's training fields filling those not
    ``given``: what ``--preset`` means on the command line and ``preset`` in the REST API."""
    if not preset:
        return dict(values)
    if preset not in PRESETS:
        raise KeyError(f"preset {preset!r} is not one of {sorted(PRESETS)}")
    return {**values, **{k: v for k, v in PRESETS[preset].train.items() if k not in given}}
