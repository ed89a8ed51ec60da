"""Frames for the browser: telemetry pages, chunks of consecutive JPEGs (ETag, immutable,
HTTP Range), single frames and the thumbnail strip. Stored files never change, so every
binary response is ``Cache-Control: public, max-age=31536000, immutable``."""

from __future__ import annotations

import re
from typing import Any

from fastapi import APIRouter, Query, Request, Response
from sqlalchemy import select

from backend.api.deps import CurrentUser, SessionDep
from backend.api.routes.drives import storage_of
from backend.errors import ApiError
from backend.models import Frame
from backend.schemas.base import INT32_MAX, Id, Index
from backend.schemas.frames import ChunkIndexPublic, ChunkPublic, FramePublic, FramesPublic, ThumbnailsPublic
from backend.services import access
from backend.services import drives as drive_service
from backend.storage import Storage

router = APIRouter(tags=["frames"])

IMMUTABLE = "private, max-age=31536000, immutable"
_RANGE = re.compile(r"^bytes=(\d*)-(\d*)$")
BINARY: dict[int | str, dict[str, Any]] = {
    200: {"content": {"image/jpeg": {}, "application/octet-stream": {}}},
    206: {"description": "a byte range"},
    304: {"description": "not modified"},
}


def serve_blob(request: Request, storage: Storage, key: str, etag: str, media_type: str) -> Response:
    """An immutable stored file with ETag / If-None-Match and a single HTTP Range."""
    tag = f'"{etag}"'
    headers = {"ETag": tag, "Cache-Control": IMMUTABLE, "Accept-Ranges": "bytes"}
    if tag in [t.strip() for t in request.headers.get("if-none-match", "").split(",")]:
        return Response(status_code=304, headers=headers)
    path = storage.path(key)
    try:
        size = int(storage.fs.size(path))
    except FileNotFoundError:
        raise ApiError(404, "not_found", f"{key} is missing from storage") from None
    rng = request.headers.get("range")
    if rng and request.headers.get("if-range", tag) == tag:
        m = _RANGE.match(rng.strip())
        if not m or (not m.group(1) and not m.group(2)):
            return Response(status_code=416, headers={**headers, "Content-Range": f"bytes */{size}"})
        if m.group(1):
            start = int(m.group(1))
            end = min(int(m.group(2)) if m.group(2) else size - 1, size - 1)
        else:
            start, end = max(size - int(m.group(2)), 0), size - 1
        if start >= size or start > end:
            return Response(status_code=416, headers={**headers, "Content-Range": f"bytes */{size}"})
        with storage.fs.open(path, "rb") as fh:
            fh.seek(start)
            data = fh.read(end - start + 1)
        return Response(
            data,
            206,
            media_type=media_type,
            headers={**headers, "Content-Range": f"bytes {start}-{end}/{size}"},
        )
    with storage.fs.open(path, "rb") as fh:
        data = fh.read()
    return Response(data, 200, media_type=media_type, headers=headers)


@router.get("/drives/{drive_id}/frames", response_model=FramesPublic)
def list_frames(
    drive_id: Id,
    db: SessionDep,
    user: CurrentUser,
    start: int = Query(0, ge=0, le=INT32_MAX),
    count: int = Query(1000, ge=1, le=20000),
) -> FramesPublic:
    """Per-frame telemetry (t, θ normalized, speed, pose) of frames [start, start+count)."""
    access.require_drive(db, user, drive_id)
    rows = db.scalars(
        select(Frame)
        .where(Frame.drive_id == drive_id, Frame.index >= start, Frame.index < start + count)
        .order_by(Frame.index)
    ).all()
    return FramesPublic(
        drive_id=drive_id,
        start=start,
        items=[
            FramePublic(index=f.index, t=f.t, theta=f.theta, speed=f.speed, x=f.x, y=f.y, yaw=f.yaw)
            for f in rows
        ],
    )


@router.get("/drives/{drive_id}/chunks", response_model=ChunkIndexPublic)
def chunk_index(drive_id: Id, request: Request, db: SessionDep, user: CurrentUser) -> ChunkIndexPublic:
    """The chunk index: which frames each chunk holds and every frame's byte offsets."""
    drive = access.require_drive(db, user, drive_id)
    idx = drive_service.chunk_index(storage_of(request), drive)
    base = f"/api/drives/{drive_id}"
    return ChunkIndexPublic(
        drive_id=drive_id,
        n_frames=drive.n_frames,
        fps=drive.fps,
        chunk_frames=idx["chunk_frames"],
        chunks=[ChunkPublic(**c, url=f"{base}/chunks/{c['index']}") for c in idx["chunks"]],
        thumbnails=ThumbnailsPublic(
            url=f"{base}/thumbnails", **{k: v for k, v in idx["thumbnails"].items() if k != "etag"}
        ),
    )


@router.get("/drives/{drive_id}/chunks/{chunk}", response_class=Response, responses=BINARY)
def get_chunk(drive_id: Id, chunk: Index, request: Request, db: SessionDep, user: CurrentUser) -> Response:
    """Consecutive frames' JPEG bytes back to back (split them with the index's offsets)."""
    drive = access.require_drive(db, user, drive_id)
    storage = storage_of(request)
    idx = drive_service.chunk_index(storage, drive)
    if not 0 <= chunk < len(idx["chunks"]):
        raise ApiError(404, "not_found", f"chunk {chunk} not in [0, {len(idx['chunks'])})")
    return serve_blob(
        request,
        storage,
        f"{drive.storage_prefix}/chunks/{chunk:05d}.bin",
        idx["chunks"][chunk]["etag"],
        "application/octet-stream",
    )


@router.get("/drives/{drive_id}/frames/{index}/image", response_class=Response, responses=BINARY)
def get_frame_image(
    drive_id: Id, index: Index, request: Request, db: SessionDep, user: CurrentUser
) -> Response:
    """One frame as JPEG."""
    drive = access.require_drive(db, user, drive_id)
    if not drive.has_images:
        raise ApiError(404, "no_frames", f"drive {drive_id} is telemetry-only: it has no frames to serve")
    if not 0 <= index < drive.n_frames:
        raise ApiError(404, "not_found", f"frame {index} not in [0, {drive.n_frames})")
    return serve_blob(
        request,
        storage_of(request),
        f"{drive.storage_prefix}/frames/{index:06d}.jpg",
        f"d{drive.id}-f{index}",
        "image/jpeg",
    )


@router.get("/drives/{drive_id}/thumbnails", response_class=Response, responses=BINARY)
def get_thumbnails(drive_id: Id, request: Request, db: SessionDep, user: CurrentUser) -> Response:
    """The timeline's thumbnail strip: one JPEG, thumbnails side by side (see the chunk index)."""
    drive = access.require_drive(db, user, drive_id)
    thumbs = drive.meta.get("thumbnails")
    if not drive.has_images or not thumbs:
        raise ApiError(404, "no_frames", f"drive {drive_id} is telemetry-only: it has no thumbnails")
    return serve_blob(
        request, storage_of(request), f"{drive.storage_prefix}/thumbs.jpg", thumbs["etag"], "image/jpeg"
    )
