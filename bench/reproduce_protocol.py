"""What bench/reproduce.py compares and how hard: the variants (losses and data), the modes
(budgets), the paper's minutes of driving and the seeds of the tuning and test trials. Kept
apart from the runner so the report (bench/reproduce_report.py) names the variants without
importing the runner."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from backseat.losses import BEHAVIORAL_CLONING

TEST_PRESET = "paper-like"
TEST_SEED = 20_190_115
"""Seed of the test trials (tracks, starts, disturbances); tuning uses another."""
TUNE_SEED = 777


@dataclass(frozen=True)
class Variant:
    label: str
    train: dict[str, Any]
    data: str = "all"
    """'all' (every drive), 'optimal' (the optimal drive only), 'all_f1' (every drive, f = 1)."""
    note: str = ""


VARIANTS: dict[str, Variant] = {
    "scalar": Variant("Scalar a=1 (ReNeg)", {"loss": "scalar", "alpha": 1.0}),
    "scalar_thresholded": Variant("Scalar thresholded", {"loss": "scalar", "threshold": True, "alpha": 1.0}),
    "scalar_alpha0": Variant("Scalar a=0", {"loss": "scalar", "alpha": 0.0}),
    "bc": Variant(
        "Behavioral cloning",
        dict(BEHAVIORAL_CLONING),
        note="threshold + alpha 0: MSE on the frames with f > 0",
    ),
    "bc_optimal": Variant(
        "BC optimal only", dict(BEHAVIORAL_CLONING), data="optimal", note="MSE on the optimal drive alone"
    ),
    "regression_all": Variant(
        "Regression all frames",
        {"loss": "scalar", "alpha": 1.0},
        data="all_f1",
        note="MSE on every frame, ignoring f",
    ),
    "exponential": Variant("Exponential a=0.1", {"loss": "exponential", "alpha": 0.1}),
    "fnet": Variant("FNet", {"loss": "fnet"}),
    "weighted": Variant("Weighted (AWR-style)", {"loss": "weighted"}),
    "corrected": Variant("Corrected target", {"loss": "corrected"}),
    "corrected_approvals": Variant(
        "Corrected target, approvals weighed 1",
        {"loss": "corrected", "approved_weight": 1.0},
        note="a drive-along's approved frames (c = 0 on the model's own steering) count as much as "
        "any frame; the product's default weighs them 0",
    ),
}


@dataclass(frozen=True)
class Mode:
    name: str
    scale: float
    """Fraction of the paper's minutes of driving recorded."""
    segment_s: float
    """Each drive is recorded in segments of this long, each on another training track."""
    variants: tuple[str, ...]
    lrs: tuple[float, ...]
    seeds: tuple[int, ...]
    epochs: int = 5
    batch_size: int = 100
    max_steps: int | None = None
    tune_trials: int = 6
    tune_cap_s: float | None = None
    """Episode cap on the tuning tracks (None: the test cap)."""
    test_trials: int = 12
    cap_s: float = 60.0
    unity_trials: int = 4
    unity_cap_s: float = 120.0
    authors_rows: int | None = None
    """Rows per authors' file (None: all)."""
    authors_optimal_s: float = 600.0
    authors_variants: tuple[str, ...] = ("scalar", "bc", "bc_optimal")
    authors_sweep: bool = False
    """Sweep lr for the authors' experiment too (else reuse the synthetic experiment's)."""
    authors_test_trials: int = 0
    """Trials on procedural test tracks for the authors' models (generalization)."""
    patience: int | None = 4
    """Early stopping: validations without improvement before a run stops (best weights kept)."""
    conditions: tuple[str, ...] = ()
    """Covariate-shift test conditions (backseat.sim.conditions) every final model also meets."""
    condition_trials: int = 8
    condition_cap_s: float = 60.0


ALL = tuple(VARIANTS)
MODES = {
    "quick": Mode(
        "quick",
        scale=1 / 60,
        segment_s=10.0,
        variants=ALL,
        lrs=(3e-4, 1e-3),
        seeds=(0, 1),
        epochs=1,
        batch_size=16,
        max_steps=2,
        tune_trials=1,
        test_trials=2,
        cap_s=3.0,
        unity_trials=1,
        unity_cap_s=3.0,
        authors_rows=300,
        authors_optimal_s=20.0,
        authors_test_trials=1,
        conditions=("off-centre",),
        condition_trials=1,
        condition_cap_s=3.0,
    ),
    "standard": Mode(
        "standard",
        scale=1 / 6,
        segment_s=60.0,
        # the product's method and the paper's comparison first: a run cut short has those
        variants=(
            "corrected",
            "bc",
            "bc_optimal",
            "scalar",
            "scalar_alpha0",
            "scalar_thresholded",
            "regression_all",
            "weighted",
            "exponential",
            "fnet",
        ),
        lrs=(1e-3, 3e-3),
        seeds=(0, 1, 2),
        epochs=30,
        batch_size=32,
        max_steps=800,
        tune_trials=4,
        tune_cap_s=60.0,
        test_trials=16,
        cap_s=120.0,
        unity_trials=4,
        unity_cap_s=120.0,
        authors_optimal_s=300.0,
        authors_variants=("scalar", "bc", "bc_optimal", "corrected"),
        authors_test_trials=8,
        conditions=("off-centre", "steering-bias", "latency", "gusts"),
        condition_trials=8,
        condition_cap_s=60.0,
    ),
    "full": Mode(
        "full",
        scale=1.0,
        segment_s=120.0,
        variants=ALL,
        lrs=(1e-4, 3e-4, 1e-3, 3e-3),
        seeds=(0, 1, 2),
        tune_trials=8,
        test_trials=16,
        cap_s=120.0,
        unity_trials=8,
        unity_cap_s=180.0,
        authors_optimal_s=1200.0,
        authors_variants=ALL[:6],
        authors_sweep=True,
        authors_test_trials=12,
        conditions=("off-centre", "steering-bias", "latency", "gusts"),
        condition_trials=16,
        condition_cap_s=120.0,
    ),
}
