"""Labeling passes, correction batches, coverage, the annotator's queue, reviews and label edits."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from annotated_types import Ge, Le
from pydantic import BaseModel, Field

from backend.schemas.base import Index, Input, Public
from backend.schemas.drives import DrivePublic
from backseat.feedback import DEFAULT_DEVICE_RANGE_DEG
from backseat.sim.drive_along import TakeoverSettings

_TAKEOVER = TakeoverSettings()


class InputSettings(Input):
    """The labeling app's per-annotator input calibration."""

    device: Literal["gamepad", "wheel", "keyboard", "mouse"] = "gamepad"
    axis: int = Field(0, ge=0, le=15)
    invert: bool = False
    dead_zone: float = Field(0.05, ge=0, lt=1)
    gain: float = Field(1.0, gt=0, le=10)
    range_deg: float = Field(
        DEFAULT_DEVICE_RANGE_DEG, gt=0, le=90, description="degrees of correction at full deflection"
    )
    takeover_threshold: float = Field(
        _TAKEOVER.threshold,
        gt=0,
        lt=1,
        description="drive-along: the stick deflection (fraction of full) past which the person takes "
        "the wheel from the model; smaller deflections are nudges, recorded but not applied",
    )
    takeover_hold_s: float = Field(
        _TAKEOVER.hold_s,
        ge=0,
        le=5,
        description="drive-along: seconds the stick must rest within the threshold (and the button be "
        "released) before the model steers again",
    )
    takeover_button: int = Field(
        5,
        ge=0,
        le=31,
        description="drive-along: the gamepad button (standard mapping index; 5 is the right bumper) "
        "held to take the wheel; on the keyboard it is Shift",
    )


class PassCreate(Input):
    device: InputSettings = Field(default_factory=InputSettings)


class PassPublic(Public):
    id: int
    drive_id: int
    user_id: int
    number: int
    device: dict[str, Any]
    range_deg: float | None
    source: str
    created_at: datetime
    completed_at: datetime | None
    review_status: Literal["approved", "rejected"] | None = None
    review_comment: str = ""
    reviewed_at: datetime | None = None


class PassesPublic(BaseModel):
    items: list[PassPublic]


class CorrectionSample(Input):
    frame: Index = Field(description="frame index in the drive")
    c_deg: float = Field(
        description="correction in degrees, |c_deg| <= the pass's range_deg; + = steer more right"
    )
    client_t: float = Field(0.0, description="client clock (seconds) when sampled; stored, not interpreted")


class CorrectionBatch(Input):
    batch_id: str = Field(
        min_length=1, max_length=64, description="client-chosen unique id (a UUID); the retry key"
    )
    # at most 2**24 - 1: the label order key keeps 24 bits of it (backend.services.labels._SEQ_BITS)
    seq: Annotated[int, Ge(0), Le(2**24 - 1)] = Field(
        description="0, 1, 2, ... per pass in sending order; newer seq wins per frame"
    )
    samples: list[CorrectionSample] = Field(max_length=2000)
    take: int | None = Field(
        None,
        ge=0,
        le=2**53 - 1,
        description="the client's id of the take (one press of play while recording) these samples "
        "belong to; the batches of one take share it (GET /drives/{id}/labels/takes lists them)",
    )


class BatchResult(BaseModel):
    pass_id: int
    batch_id: str
    seq: int
    accepted: int = Field(
        description="samples stored by this batch (also on a duplicate: the original count)"
    )
    duplicate: bool = Field(description="true: this batch id was stored before; nothing new was written")
    superseded: int = Field(description="older current samples this batch replaced (kept as history)")
    last_seq: int = Field(description="highest seq the server holds for the pass")
    missing_seqs: list[int] = Field(description="seqs below last_seq never received (resend them), first 100")
    received_at: datetime
    pass_labeled_frames: int


class CoveragePublic(BaseModel):
    user_id: int
    username: str
    labeled_frames: int
    n_frames: int
    fraction: float
    completed: bool


class DriveCoveragePublic(BaseModel):
    drive_id: int
    items: list[CoveragePublic]


class QueueItem(BaseModel):
    drive: DrivePublic
    labeled_frames: int
    fraction: float
    completed: bool = Field(description="completed, and not sent back by a reviewer")
    assigned_at: datetime
    review_status: Literal["approved", "rejected"] | None = Field(
        None, description="the review of the latest completed pass"
    )
    review_comment: str = ""
    synthetic_labels: bool = Field(False, description="the synthetic backseat driver has labeled the drive")


class QueuePublic(BaseModel):
    items: list[QueueItem]


class LabelsPublic(BaseModel):
    drive_id: int
    annotators: dict[str, list[float | None]] = Field(
        description="username -> per-frame current c_deg (null: unlabeled)"
    )


class CorrectionHistoryItem(BaseModel):
    frame: int
    c_deg: float
    client_t: float
    pass_number: int
    seq: int
    current: bool
    username: str


class LabelTake(BaseModel):
    take: int = Field(description="the client's id of the take (the labeling app: its start time in ms)")
    pass_id: int
    start: int = Field(description="first frame the take labeled")
    end: int = Field(description="last frame the take labeled")
    frames: int = Field(description="frames the take labeled")
    current_frames: int = Field(description="of them, frames whose current label is still the take's")
    received_at: datetime = Field(description="when the take's last batch arrived")


class LabelTakesPublic(BaseModel):
    drive_id: int
    items: list[LabelTake] = Field(description="the caller's takes on the drive, the last received first")


class LabelHistoryPublic(BaseModel):
    drive_id: int
    items: list[CorrectionHistoryItem]


class ReviewCreate(Input):
    status: Literal["approved", "rejected"]
    comment: str = Field("", max_length=2000, description="required when rejecting: what to fix")


class ReviewItem(BaseModel):
    pass_id: int
    pass_number: int
    drive_id: int
    drive_name: str
    n_frames: int
    user_id: int
    username: str
    labeled_frames: int = Field(description="frames whose current label comes from this pass")
    completed_at: datetime
    review_status: Literal["approved", "rejected"] | None
    review_comment: str
    reviewed_at: datetime | None
    synthetic: bool = Field(False, description="a pass of the synthetic backseat driver, not a person")
    reopened: bool = Field(False, description="approved once, then reopened for editing")


class ReviewsPublic(BaseModel):
    items: list[ReviewItem]


class ReopenCreate(Input):
    comment: str = Field("", max_length=2000, description="why it is reopened (kept in the pass's history)")


class PassHistoryEvent(BaseModel):
    at: datetime
    until: datetime | None = Field(None, description="labels: when the last batch of the run arrived")
    kind: Literal["approved", "rejected", "reopened", "labels", "revert", "clear", "undo"] = Field(
        description="a review action, a run of label batches, or a revert / clear / undo of a frame range"
    )
    user_id: int | None
    username: str = Field(description="who did it")
    pass_id: int | None = None
    pass_number: int | None = None
    comment: str = ""
    samples: int | None = Field(None, description="labels: samples sent")
    batches: int | None = Field(None, description="labels: batches sent")
    start: int | None = Field(None, description="revert / clear / undo: first frame")
    end: int | None = Field(None, description="revert / clear / undo: last frame")
    frames: int | None = Field(None, description="revert / clear / undo: frames changed")
    after_approval: bool = Field(description="done after the pass was first approved")


class PassHistoryPublic(BaseModel):
    pass_id: int
    drive_id: int
    user_id: int
    review_status: Literal["approved", "rejected"] | None
    events: list[PassHistoryEvent] = Field(description="oldest first")


class LabelEditCreate(Input):
    kind: Literal["revert", "clear"] = Field(
        description="revert: each frame back to its previous label; clear: unlabeled"
    )
    start: Index
    end: Index = Field(description="inclusive")


class LabelEditPublic(Public):
    id: int
    drive_id: int
    kind: str
    start: int
    end: int
    changed_frames: int
    undoes: int | None
    created_at: datetime
