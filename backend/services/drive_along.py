"""Drive-along sessions on the Drive page: a trained model of the project steers the built-in
simulator and the person watching, gamepad in hand, takes the wheel when the model goes
wrong (:mod:`backseat.sim.drive_along` has the takeover rule and what each step records).

The saved drive is the model's drive (θ = the model's steering, ``meta.interventions`` the
frames the person drove), ingested like any driven drive and tagged with the model and its
round (:func:`backend.services.car_rounds.driven_by`, so it joins the round like a car's
drive); the person's labels (takeover corrections, nudges, approvals as 0) are stored in the
same transaction as a completed labeling pass of that person, so the drive trains through
the feedback path like a labeled replay.

Errors name the session's inputs as the socket's query takes them (the socket adds ``query.``):
``model_id`` (unknown, another project's, a model whose artifact cannot be loaded, or one
trained on another camera's frames than the simulator renders), ``round``.
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.domain_errors import Conflict, Invalid, Unauthenticated
from backend.importers import ImportOptions
from backend.models import DatasetSnapshot, Drive, LabelingPass, Project, TrainedModel, User
from backend.schemas.labels import InputSettings
from backend.services import access, car_rounds
from backend.services import labels as label_service
from backend.services.sim_drives import MAX_DRIVE_S, DriveSession, Frame
from backend.storage import Storage
from backseat.cameras import GEOMETRY_FIELDS
from backseat.drive import Drive as CoreDrive
from backseat.drive import LazyFrames
from backseat.sim.camera import CameraParams
from backseat.sim.drive_along import DriveAlong, StepRecord, TakeoverSettings

SOURCE = "drive-along"
"""``LabelingPass.source`` of the labels a person gave while driving along."""
KIND = "drive-along"
"""``meta.kind`` of a saved drive-along (the model drove it: none of the paper's kinds)."""


@dataclass(frozen=True)
class Pilot:
    """The model that drives a session, checked and loaded once when the socket opens."""

    model_id: int
    name: str
    policy: Any
    """:class:`backseat.policy.Policy`: ``policy(obs) -> steering`` in [-1, 1]."""
    tag: dict[str, Any] | None
    """The saved drive's ``driven_by`` tag, ``{"model_id", "round"}``; None for a model no
    round trained (and no round named)."""
    camera: dict[str, Any] | None = None
    """The camera of the frames it was trained on (:func:`trained_camera`), if known."""


def takeover_settings(user: User) -> TakeoverSettings:
    """The person's takeover rule from their input settings (``/api/me/input-settings``)."""
    s = InputSettings(**(user.settings or {}).get("input", {}))
    return TakeoverSettings(
        threshold=s.takeover_threshold, hold_s=s.takeover_hold_s, nudge_range_deg=s.range_deg
    )


def check_model(
    db: Session, user: User, project: Project, model_id: int, round_: int | None
) -> tuple[TrainedModel, dict[str, Any] | None]:
    """The model a session is to drive with, and the drive's tag; 422 naming the field."""
    model = db.get(TrainedModel, model_id)
    if model is None or model.project_id != project.id:
        raise Invalid("model_id", f"model {model_id} is not a model of project {project.name!r}")
    access.require_model(db, user, model_id)  # reading the model is the right to drive with it
    if round_ is None and car_rounds.round_of_model(db, model) is None:
        return model, None  # a model no round trained: the drive joins no round
    # its errors name the import options model_id / round: the socket's query names them the same
    tag = car_rounds.driven_by(db, project, ImportOptions(format="backseat", model_id=model_id, round=round_))
    return model, tag


def trained_camera(db: Session, model: TrainedModel) -> dict[str, Any] | None:
    """The camera the model's training frames were taken with: the first drive of its
    snapshot whose import recorded one (``meta["camera"]``); None when none did."""
    snap = db.get(DatasetSnapshot, model.snapshot_id) if model.snapshot_id is not None else None
    for drive_id in (snap.params or {}).get("drive_ids", []) if snap is not None else []:
        drive = db.get(Drive, drive_id)
        camera = (drive.meta or {}).get("camera") if drive is not None else None
        if isinstance(camera, dict):
            return camera
    return None


def check_camera(pilot: Pilot, simulator: CameraParams) -> None:
    """422 naming ``model_id`` when the model was trained on another camera's frames
    than the simulator renders (its steering would answer views it never saw)."""
    if pilot.camera is None:
        return
    sim = asdict(simulator)
    differ = []
    for name in GEOMETRY_FIELDS:
        theirs = pilot.camera.get(name)
        if not isinstance(theirs, int | float) or not math.isclose(
            float(theirs), float(sim[name]), abs_tol=1e-6
        ):
            differ.append(f"{name} {theirs} (the simulator's {sim[name]})")
    if differ:
        raise Invalid(
            "model_id",
            f"model {pilot.model_id} was trained on frames of another camera than the simulator's: "
            + ", ".join(differ)
            + "; drive along with a model trained on the simulator's drives",
        )


def load_pilot(
    storage: Storage,
    cache: Path,
    model: TrainedModel,
    tag: dict[str, Any] | None,
    camera: dict[str, Any] | None = None,
) -> Pilot:
    """The model's policy, through the loader evaluation uses; 422 when it cannot be loaded."""
    import torch

    from backseat.policy import load_policy

    # One intra-op thread for the API process's forwards: a single frame gains little from
    # more, and on a busy machine a thread pool waits at every operation for its slowest
    # thread (worker/threads.py measured a PilotNet forward 9x slower on two threads at load
    # ~19 on 2 cores); the API process's other work needs the cores too.
    torch.set_num_threads(1)
    try:
        policy = load_policy(storage.local_dir(model.artifact_key, cache))
    except (FileNotFoundError, KeyError, ValueError, RuntimeError, OSError) as e:
        raise Invalid("model_id", f"model {model.id} cannot be loaded ({e})") from None
    return Pilot(
        model_id=model.id, name=model.name or f"model {model.id}", policy=policy, tag=tag, camera=camera
    )


class DriveAlongSession(DriveSession):
    """A person's drive-along attempts on one track and seed with one model."""

    def __init__(
        self,
        *,
        track: str,
        seed: int,
        pilot: Pilot,
        person_id: int,
        settings: TakeoverSettings,
        max_s: float = MAX_DRIVE_S,
    ) -> None:
        self.pilot, self.person_id, self.settings = pilot, person_id, settings
        self.along: DriveAlong
        self.model_ms: list[float] = []
        """Per step, the model's forward on the frame it steered from (ms)."""
        super().__init__(track=track, seed=seed, max_s=max_s)
        try:
            check_camera(pilot, self.live.env.camera_params)
        except Invalid:
            self.close()
            raise

    def restart(self) -> Frame:
        frame = super().restart()
        self.along = DriveAlong(self.live, self.settings)
        self.model_ms = []
        return frame

    def model_steer(self) -> float:
        """The model's steering for the frame shown now (the frame the next step starts from);
        the caller runs it off the event loop."""
        t0 = time.perf_counter()
        steer = float(self.pilot.policy(self.live.obs))
        self.model_ms.append((time.perf_counter() - t0) * 1000.0)
        return steer

    def step_along(self, model_steer: float, stick: float, button: bool) -> tuple[StepRecord, Frame]:
        """One simulator step: the model's steering unless the person has the wheel."""
        rec = self.along.step(model_steer, stick, button)
        return rec, self._show()

    # ---- saving (the hooks of DriveSession.save) -------------------------------------------
    def check_kind(self, kind: str) -> str:
        if kind not in ("", KIND):
            raise Invalid("kind", f"a drive-along is tagged {KIND!r}, not {kind!r}")
        return KIND

    def default_name(self, kind: str) -> str:
        return f"drive-along: {self.pilot.name} ({self.track} #{self.seed})"

    def core_drive(self, frames: LazyFrames, meta: dict[str, Any]) -> CoreDrive:
        return self.along.to_drive(frames, {**meta, "pilot": {"model_id": self.pilot.model_id}})

    def import_options(self) -> ImportOptions:
        tag = self.pilot.tag
        if tag is None:
            return ImportOptions(format="backseat")
        return ImportOptions(format="backseat", model_id=tag["model_id"], round=tag["round"])

    def save(
        self, db: Session, storage: Storage, *, project: Project, kind: str, name: str, recorded_by: str
    ) -> Drive:
        """The drive, and the person's labels as their completed pass, in the caller's
        transaction; on failure nothing stays (the caller rolls back, the files go)."""
        row = super().save(db, storage, project=project, kind=kind, name=name, recorded_by=recorded_by)
        try:
            person = db.get(User, self.person_id)
            if person is None:
                raise Unauthenticated("your account is no longer active")
            store_labels(db, drive=row, user=person, labels=self.along.labels(), settings=self.settings)
        except BaseException:
            self.saved_drive_id = None
            with contextlib.suppress(FileNotFoundError):
                storage.delete(row.storage_prefix)
            raise
        return row


def store_labels(
    db: Session, *, drive: Drive, user: User, labels: np.ndarray, settings: TakeoverSettings
) -> None:
    """The person's corrections of a saved drive-along (one per driven frame, degrees) as one
    completed pass of theirs. A drive has one such pass: a second call is a 409."""
    labels = np.asarray(labels, dtype=np.float64)
    if labels.shape != (drive.n_frames,):
        raise RuntimeError(f"{labels.shape[0]} labels for the {drive.n_frames} frames driven")
    earlier = db.scalar(
        select(LabelingPass.id).where(
            LabelingPass.drive_id == drive.id, LabelingPass.user_id == user.id, LabelingPass.source == SOURCE
        )
    )
    if earlier is not None:
        raise Conflict(f"drive {drive.id} already has {user.username}'s drive-along labels")
    lp = label_service.import_labels(db, drive=drive, user=user, corrections_deg=labels, source=SOURCE)
    lp.device = {
        "device": SOURCE,
        "takeover_threshold": settings.threshold,
        "takeover_hold_s": settings.hold_s,
        "range_deg": settings.nudge_range_deg,
    }
    db.flush()
