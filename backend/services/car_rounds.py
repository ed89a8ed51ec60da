"""Rounds from the car: a drive the car recorded while a trained model drove it, imported
with ``model_id`` / ``round`` (import options, :class:`backseat.formats.ImportOptions`),
joins that round exactly as the round's simulator rollouts do — tagged with the same
round field of its meta (:data:`backend.services.rounds.ROUND_KEY`, so a later round's
snapshot takes it), listed in the round's ``drive_ids`` and, when the round's labeler is
people, assigned to its annotators. Its interventions (frames where the person took over,
:mod:`backseat.interventions`) are counted in the round.

:func:`driven_by` checks the tag before anything is written (422 naming the form field);
:func:`join_round` runs in the import's last transaction."""

from __future__ import annotations

from typing import Any

from sqlalchemy import or_, select
from sqlalchemy.orm import Session

from backend.domain_errors import Invalid
from backend.models import Drive, Project, Round, TrainedModel, User
from backend.services.rounds import ROUND_KEY
from backseat import interventions
from backseat.formats import ImportOptions

DRIVEN_BY = "driven_by"
"""The drive meta field that names the model that drove it and its round."""


def _bad(field: str, message: str) -> Invalid:
    return Invalid(field, message)


def round_of_model(db: Session, model: TrainedModel) -> Round | None:
    """The round whose training (or BC) job trained ``model``, if a round did."""
    if model.job_id is None:
        return None
    return db.scalar(
        select(Round).where(
            Round.project_id == model.project_id,
            or_(Round.train_job_id == model.job_id, Round.bc_job_id == model.job_id),
        )
    )


def driven_by(db: Session, project: Project, opts: ImportOptions) -> dict[str, Any] | None:
    """The import's tag ``{"model_id", "round"}``, checked against the project; None when
    it names neither. Raises a 422 naming ``model_id`` or ``round``."""
    if opts.model_id is None and opts.round is None:
        return None
    rounds = {r.number: r for r in db.scalars(select(Round).where(Round.project_id == project.id))}
    known = f"rounds {min(rounds)}-{max(rounds)}" if rounds else "none yet"
    model = None
    if opts.model_id is not None:
        model = db.get(TrainedModel, opts.model_id)
        if model is None or model.project_id != project.id:
            raise _bad("model_id", f"model {opts.model_id} is not a model of project {project.name!r}")
    from_model = round_of_model(db, model) if model is not None else None
    if opts.round is None:
        if from_model is None:
            raise _bad(
                "round",
                f"model {opts.model_id} was not trained by a round: name the round the drive belongs to "
                f"(project {project.name!r} has {known})",
            )
        number = from_model.number
    else:
        if opts.round not in rounds:
            raise _bad("round", f"project {project.name!r} has no round {opts.round} ({known})")
        if from_model is not None and from_model.number != opts.round:
            raise _bad(
                "round",
                f"model {opts.model_id} is round {from_model.number}'s model, not round {opts.round}'s",
            )
        number = opts.round
    if model is None:  # the round's own model, once it has one
        job = rounds[number].train_job_id
        model = db.scalar(select(TrainedModel).where(TrainedModel.job_id == job)) if job else None
    return {"model_id": model.id if model is not None else None, "round": number}


def tag_meta(meta: dict[str, Any], tag: dict[str, Any] | None) -> dict[str, Any]:
    """The drive's meta with the tag: the round in the same field a rollout's is."""
    if tag is None:
        return meta
    return {**meta, ROUND_KEY: tag["round"], DRIVEN_BY: tag}


def join_round(db: Session, drive: Drive) -> Round | None:
    """A tagged drive joins its round: listed among its drives, and assigned to its
    annotators when people label the round (in the caller's transaction)."""
    tag = (drive.meta or {}).get(DRIVEN_BY)
    if not isinstance(tag, dict):
        return None
    row = db.scalar(select(Round).where(Round.project_id == drive.project_id, Round.number == tag["round"]))
    if row is None:
        return None
    if drive.id not in (row.drive_ids or []):
        row.drive_ids = [*(row.drive_ids or []), drive.id]
    spec = row.spec or {}
    if spec.get("labeler") == "annotators":
        from backend.services import access
        from backend.services.assignments import bulk_assign

        # its annotators still in the project (one who left since the round began is skipped)
        people = [
            uid
            for uid in spec.get("annotator_ids") or []
            if (u := db.get(User, uid)) is not None
            and access.project_role(db, u, drive.project_id) is not None
        ]
        project = db.get(Project, drive.project_id)
        if people and project is not None:
            bulk_assign(db, project=project, drive_ids=[drive.id], user_ids=people, k=1)
    return row


def round_interventions(db: Session, row: Round) -> dict[str, Any]:
    """The round's interventions: takeovers over its drives, and the share of their frames
    the pilot drove (over drives that say; null when none does)."""
    ids = list(row.drive_ids or [])
    drives = (
        list(db.scalars(select(Drive).where(Drive.id.in_(ids), Drive.deleted_at.is_(None)))) if ids else []
    )
    total, engaged, frames = 0, 0.0, 0
    for d in drives:
        entry = interventions.of(d.meta)
        if entry is None:
            continue
        total += entry["count"]
        engaged += float(entry.get("engaged_share", 0.0)) * d.n_frames
        frames += d.n_frames
    return {"interventions": total, "engaged_share": round(engaged / frames, 4) if frames else None}
