"""The team dashboard's answers: labeling progress and sessions, agreement between annotators,
feedback histograms and the evaluation leaderboard."""

from __future__ import annotations

import math
from datetime import datetime
from typing import Annotated

from pydantic import BaseModel, BeforeValidator, Field


def _null_unless_finite(x: float | None) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


FiniteOrNull = Annotated[float | None, BeforeValidator(_null_unless_finite)]
"""A number JSON can carry: NaN and infinities (an undefined correlation, a missing loss) are null."""


class AnnotatorProgress(BaseModel):
    user_id: int
    username: str
    synthetic: bool = Field(False, description="the synthetic backseat driver, not a person")
    labeled_frames: int
    labeled_minutes: float = Field(description="drive time covered by the annotator's current labels")
    drives_labeled: int
    drives_done: int = Field(description="drives with a completed labeling pass (labeled or not)")
    drives_assigned: int
    sessions: int = Field(
        description="sittings: label batches less than 30 min apart, over any passes and drives"
    )
    passes: int = Field(0, description="labeling passes with at least one stored batch")
    drive_alongs: int = Field(0, description="drive-alongs they drove with a model (meta drive_along)")
    takeovers: int = Field(0, description="times they took the wheel from the model over those drive-alongs")
    engaged_minutes: float = Field(
        0.0, description="minutes engaged driving along: the whole drive-alongs, not only the takeovers"
    )
    last_active: datetime | None


class DriveAnnotator(BaseModel):
    user_id: int
    username: str
    synthetic: bool = Field(False, description="the synthetic backseat driver, not a person")
    labeled_frames: int
    fraction: float
    completed: bool


class DriveProgress(BaseModel):
    drive_id: int
    name: str
    n_frames: int
    duration_s: float
    covered_frames: int = Field(
        description="frames labeled by at least one person (the synthetic driver's are apart)"
    )
    coverage: float = Field(description="covered_frames / n_frames")
    synthetic_covered_frames: int = Field(0, description="frames the synthetic backseat driver labeled")
    synthetic_coverage: float = Field(0.0, description="synthetic_covered_frames / n_frames")
    n_annotators: int
    n_assigned: int
    annotators: list[DriveAnnotator]


class LabelSession(BaseModel):
    user_id: int
    username: str
    start: datetime
    end: datetime
    samples: int
    labeled_minutes: float
    drive_ids: list[int]
    imported: bool = Field(description="labels imported from a file, not recorded in the app")
    synthetic: bool = Field(False, description="labels by the synthetic backseat driver")


class TeamPublic(BaseModel):
    project_id: int
    annotators: list[AnnotatorProgress]
    drives: list[DriveProgress]
    sessions: list[LabelSession] = Field(description="batches closer than 30 min apart, oldest first")


class AgreementPair(BaseModel):
    a: str
    b: str
    n_frames: int = Field(description="frames both annotators labeled")
    pearson_r: FiniteOrNull = Field(description="correlation of c")
    pearson_r_outside_eps: FiniteOrNull = Field(description="correlation where one is beyond eps")
    feedback_sign_agreement: FiniteOrNull = Field(description="share of frames with the same sign of f")
    direction_agreement: FiniteOrNull
    mean_abs_diff_deg: FiniteOrNull = Field(description="mean |c_a - c_b| in degrees")


class AgreementTimeline(BaseModel):
    t: list[float] = Field(description="start time (s) of each bin")
    frame: list[int] = Field(description="first frame of each bin")
    c_deg: dict[str, list[float | None]] = Field(description="annotator -> mean c per bin")
    spread_deg: list[float | None] = Field(description="mean std of c over annotators per bin")
    sign_disagreement: list[float | None] = Field(description="share of frames whose f signs differ")


class AgreementPublic(BaseModel):
    drive_id: int
    name: str
    n_frames: int
    annotators: list[str]
    synthetic: list[str] = Field([], description="those annotators that are the synthetic backseat driver")
    params: dict[str, object]
    pairs: list[AgreementPair]
    timeline: AgreementTimeline


class DriveFeedbackShare(BaseModel):
    drive_id: int | None
    name: str
    n: int
    positive: float
    negative: float


class FeedbackHistogramPublic(BaseModel):
    edges: list[float] = Field(description="bins + 1 edges over [-1, 1]")
    counts: list[int]
    n: int
    positive: float = Field(description="share of frames with f > 0")
    negative: float = Field(description="share of frames with f < 0")
    zero: float
    mean: FiniteOrNull
    per_drive: list[DriveFeedbackShare]
    normalizer_deg: float | None = None


class Spread(BaseModel):
    mean: float
    std: float
    min: float
    max: float
    n: int


class LeaderboardRow(BaseModel):
    model_id: int
    model_name: str
    job_id: int | None
    grid_id: int | None
    snapshot_id: int | None
    created_at: datetime
    config: dict[str, object]
    val_loss: FiniteOrNull
    cloning_error_deg: FiniteOrNull
    simulator: str
    track: str
    evaluation_ids: list[int]
    n_trials: int
    metrics: dict[str, Spread | None] = Field(description="per trial metric, over all trials")
    recorded: dict[str, float] | None = Field(
        None,
        description=(
            "offline and replay evaluations (simulator 'offline' / 'replay'): their metrics over the "
            "snapshot's recorded drives (backseat.offline_eval, backseat.replay); null for a simulator"
        ),
    )


class LeaderboardGroup(BaseModel):
    simulator: str
    track: str
    config: dict[str, object]
    model_ids: list[int]
    time_lasted_s_over_runs: Spread = Field(description="spread of the runs' (seeds') mean time lasted")


class LeaderboardPending(BaseModel):
    """A model whose evaluation is queued or running: not ranked yet."""

    model_id: int
    model_name: str
    evaluation_id: int
    job_id: int
    status: str = Field(description="the evaluation job's: queued or running")
    simulator: str
    track: str
    trials: int
    trials_done: int
    progress: float = Field(description="share of the evaluation driven, 0-1")
    eta_s: FiniteOrNull = Field(description="seconds left, as the worker estimates them")
    message: str


class LeaderboardPublic(BaseModel):
    rows: list[LeaderboardRow] = Field(description="best mean time lasted first")
    groups: list[LeaderboardGroup]
    tracks: list[str]
    evaluating: list[LeaderboardPending] = Field(
        default_factory=list, description="models being evaluated (queued or running), oldest first"
    )
