"""REST export for training elsewhere, streamed in constant memory. Bearer tokens work:

    curl -H "Authorization: Bearer $TOKEN" -o labels.csv \
      "http://127.0.0.1:8000/api/projects/1/export?format=csv&flip=true"
"""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import StreamingResponse
from sqlalchemy import select

from backend.api.deps import CurrentUser, SessionDep
from backend.api.routes.drives import storage_of
from backend.errors import ApiError
from backend.models import Drive
from backend.schemas.base import Id, Index
from backend.services import access
from backend.services import export as export_service
from backend.services import feedback as feedback_service

router = APIRouter(tags=["export"])

MEDIA = {
    "csv": "text/csv",
    "jsonl": "application/x-ndjson",
    "parquet": "application/vnd.apache.parquet",
    "webdataset": "application/x-tar",
}
EXT = {"csv": "csv", "jsonl": "jsonl", "parquet": "parquet", "webdataset": "tar"}


@router.get(
    "/projects/{project_id}/export",
    response_class=StreamingResponse,
    responses={200: {"content": {m: {} for m in MEDIA.values()}}},
)
def export_project(
    project_id: Id,
    request: Request,
    db: SessionDep,
    user: CurrentUser,
    format: Literal["csv", "jsonl", "parquet", "webdataset"] = "csv",
    dataset_id: Id | None = Query(
        None, description="export a snapshot's frozen feedback instead of live labels"
    ),
    drive_id: list[Id] | None = Query(None, description="only these drives (repeatable)"),
    split: Literal["train", "val"] | None = None,
    flip: bool = Query(
        False, description="add a left-right flipped copy of every row (θ, c negated, f kept)"
    ),
    setting: str = "default",
    version: Index | None = None,
    rows: Literal["aggregated", "annotators"] = Query(
        "aggregated",
        description="aggregated: a row per frame, a c_<annotator> column each; annotators: a row per "
        "annotator's label of a frame with its pass_id and review_status (csv, jsonl, parquet)",
    ),
) -> StreamingResponse:
    """Rows of (drive_id, drive, frame, t, theta, c_<annotator>..., c_agg, f, split, flipped)
    over labeled frames; ``rows=annotators``: (drive_id, drive, frame, t, theta, annotator,
    pass_id, review_status, c, c_agg, f, split, flipped), one per annotator and frame;
    ``webdataset``: a tar shard of ``<drive>_<frame>.jpg`` + ``.json``."""
    if rows == "annotators" and format == "webdataset":
        msg = (
            "per-annotator rows come as csv, jsonl or parquet "
            "(a webdataset shard holds one example per frame)"
        )
        raise ApiError(
            422, "validation_error", f"query.rows: {msg}", details=[{"field": "query.rows", "message": msg}]
        )
    project = access.require_project(db, user, project_id)
    q = select(Drive).where(Drive.project_id == project.id, Drive.deleted_at.is_(None)).order_by(Drive.id)
    if drive_id:
        q = q.where(Drive.id.in_(drive_id))
    drives = list(db.scalars(q))
    snapshot = None
    params = None
    if dataset_id is not None:
        snapshot = access.require_snapshot(db, user, dataset_id)
        if snapshot.project_id != project.id:
            raise ApiError(404, "not_found", f"dataset {dataset_id} not found")
    else:
        params = feedback_service.get_setting(db, project, setting, version).params
    body = export_service.export(
        db,
        storage_of(request),
        fmt=format,
        drives=drives,
        params=params,
        snapshot=snapshot,
        split=split,
        flip=flip,
        rows=rows,
    )
    name = (
        f"project-{project.id}"
        + (f"-dataset-{dataset_id}" if dataset_id else "")
        + ("-annotators" if rows == "annotators" else "")
    )
    return StreamingResponse(
        body,
        media_type=MEDIA[format],
        headers={"Content-Disposition": f'attachment; filename="{name}.{EXT[format]}"'},
    )
