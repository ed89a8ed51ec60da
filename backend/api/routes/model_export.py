"""A trained model exported for a car: ONNX / TorchScript with the preprocessing inside
(:mod:`backseat.export`), and the Donkeycar pilot part that runs the ONNX.

    curl -H "Authorization: Bearer $TOKEN" -o model-7-onnx.zip \
      "http://127.0.0.1:8000/api/models/7/export?format=onnx"
"""

from __future__ import annotations

import io
import posixpath
import tempfile
import zipfile
from pathlib import Path
from typing import Any, Literal

import numpy as np
from fastapi import APIRouter, Query, Request
from fastapi.responses import Response
from sqlalchemy.orm import Session

from backend.api.deps import CurrentUser, SessionDep
from backend.errors import ApiError, not_found
from backend.models import DatasetSnapshot, Drive, TrainedModel
from backend.schemas.base import Id
from backend.schemas.errors import ErrorResponse
from backend.services import access
from backend.storage import Storage

router = APIRouter(prefix="/models", tags=["models"])

ExportFormat = Literal["onnx", "torchscript", "donkeycar-part"]


def _cannot_export(model_id: Id, why: str) -> ApiError:
    return ApiError(409, "cannot_export", f"model {model_id} cannot be exported: {why}")


def _snapshot_info(db: Session, model: TrainedModel) -> dict[str, Any] | None:
    snap = db.get(DatasetSnapshot, model.snapshot_id) if model.snapshot_id is not None else None
    if snap is None:
        return None
    return {
        "id": snap.id,
        "name": snap.name,
        "n_frames": snap.n_frames,
        "normalizer_deg": snap.normalizer_deg,
        "drive_ids": list(snap.params.get("drive_ids", [])),
    }


def _frame_hw(db: Session, storage: Storage, snapshot: dict[str, Any] | None) -> tuple[int, int] | None:
    """The camera frame size the model was trained on: its snapshot's first drive with frames,
    from the camera its import recorded (``meta["camera"]``) or else its first frame (None: no
    such drive, the simulator's default applies)."""
    import cv2

    for drive_id in (snapshot or {}).get("drive_ids", []):
        drive = db.get(Drive, drive_id)
        if drive is None or not drive.has_images or not drive.n_frames:
            continue
        camera = (drive.meta or {}).get("camera")
        if (
            isinstance(camera, dict)
            and isinstance(camera.get("height"), int)
            and isinstance(camera.get("width"), int)
        ):
            return camera["height"], camera["width"]
        key = f"{drive.storage_prefix}/frames/000000.jpg"
        try:
            img = cv2.imdecode(np.frombuffer(storage.read_bytes(key), np.uint8), cv2.IMREAD_COLOR)
        except FileNotFoundError:
            continue
        if img is not None:
            return int(img.shape[0]), int(img.shape[1])
    return None


@router.get(
    "/{model_id}/export",
    response_class=Response,
    responses={
        200: {
            "description": "onnx / torchscript: a zip of the file and its sidecar JSON; "
            "donkeycar-part: the Python file",
            "content": {"application/zip": {}, "text/x-python": {}},
        },
        409: {
            "model": ErrorResponse,
            "description": "the model cannot be exported (no artifact, unreadable weights, a "
            "preprocessing that does not fit its camera's frames); the message says why",
        },
    },
)
def export_model(
    model_id: Id,
    request: Request,
    db: SessionDep,
    user: CurrentUser,
    format: ExportFormat = Query(
        "onnx",
        description="onnx (opset 17, dynamic batch), torchscript, or donkeycar-part (the pilot "
        "part that runs the ONNX on a Donkeycar)",
    ),
) -> Response:
    """The model for a car's computer. The file takes raw camera frames, uint8 (N, H, W, 3) RGB
    at the frame size the model was trained on, with the crop, resize and normalization inside,
    and returns steering in degrees (positive = right); the sidecar JSON names the input size,
    theta_max, the sign convention, the preprocessing and the training snapshot."""
    from backseat.export import ExportError, donkeycar_part_path, export
    from backseat.policy import load_policy

    model = access.require_model(db, user, model_id)
    if format == "donkeycar-part":
        try:
            part = donkeycar_part_path()
        except ExportError as e:
            raise not_found(f"the Donkeycar part on this server ({e})") from e
        return Response(
            part.read_bytes(),
            media_type="text/x-python",
            headers={"Content-Disposition": 'attachment; filename="backseat_pilot.py"'},
        )

    storage = Storage.from_settings(request.app.state.settings)
    base = storage.path(model.artifact_key).rstrip("/")
    files = sorted(storage.fs.find(base)) if storage.fs.exists(base) else []
    if not files:
        raise _cannot_export(model_id, f"its artifact {model.artifact_key!r} is not in storage")
    snapshot = _snapshot_info(db, model)
    frame_hw = _frame_hw(db, storage, snapshot)
    stem = f"model-{model_id}"
    with tempfile.TemporaryDirectory(prefix="backseat-export-") as tmp:
        src = Path(tmp) / "artifact"
        for f in files:
            rel = posixpath.relpath(f, base)
            dest = src / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_bytes(storage.read_bytes(f"{model.artifact_key}/{rel}"))
        try:
            policy = load_policy(src)
            info = export(
                policy,
                Path(tmp) / "out" / stem,
                fmt=format,
                frame_hw=frame_hw,
                snapshot=snapshot,
                model={"id": model.id, "name": model.name, "code_version": model.code_version},
            )
        except (ExportError, FileNotFoundError, KeyError, ValueError, RuntimeError) as e:
            # files by their name in the artifact, not the server's temporary path
            raise _cannot_export(model_id, str(e).replace(f"{src}/", "")) from e
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.write(info.path, info.path.name)
            zf.write(info.sidecar_path, info.sidecar_path.name)
    name = f"{stem}-{format}.zip"
    return Response(
        buf.getvalue(),
        media_type="application/zip",
        headers={"Content-Disposition": f'attachment; filename="{name}"'},
    )
