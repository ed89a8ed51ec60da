"""A project's camera: the frame size, the geometry and the crop, set once per project.

The geometry is :class:`backseat.sim.camera.CameraParams` (the one description of a
front camera: ``width``, ``height``, ``hfov_deg``, ``height_m``, ``pitch_deg``,
``forward_m``; the simulator renders with it and the replay evaluation,
:func:`backseat.recorded_eval.camera_of`, synthesizes views with it). A project adds the
crop its models train on (``crop_top`` / ``crop_bottom``: fractions of the frame's
height; ``None`` keeps the network's own, :data:`backseat.datasets.PREPROCESS`).

At import (:func:`fit_frames`), every drive with frames is checked against the camera: a
frame of another size is refused naming the upload and both sizes, unless the import asks
to resize (the ``resize_frames`` option); the camera then goes into the drive's metadata
as ``meta["camera"] = asdict(CameraParams)``. Which camera a drive gets
(:func:`camera_for_import`):

1. the source's own ``meta["camera"]`` when it carries one (a drive rendered by the
   built-in simulator: the truth of how its frames were made; it is checked against
   its own size, not the project's);
2. else the project's camera, when the project set one (strict size check);
3. else the format's default (:data:`FORMAT_DEFAULTS`), at the frames' own size when
   they differ (the same lens assumed at another resolution; nothing is refused, since
   the project never said what its camera is).

A drive of a format with no default (video, the authors' CSV) in a project without a
camera gets no ``meta["camera"]``: replay leaves it out, as it says.

Changing a project's camera when it has drives is allowed: drives already imported keep
the camera recorded in their metadata; only later imports are checked against the new one.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

from backseat.sim.camera import CameraParams

GEOMETRY_FIELDS: tuple[str, ...] = ("width", "height", "hfov_deg", "height_m", "pitch_deg", "forward_m")
"""The fields of :class:`CameraParams` a project sets (the rest are rendering settings)."""
CROP_FIELDS: tuple[str, ...] = ("crop_top", "crop_bottom")

BOUNDS: dict[str, tuple[float, float]] = {
    "width": (8, 4096),
    "height": (8, 4096),
    "hfov_deg": (1.0, 170.0),
    "height_m": (0.01, 50.0),
    "pitch_deg": (-45.0, 89.0),
    "forward_m": (-20.0, 20.0),
    "crop_top": (0.0, 0.95),
    "crop_bottom": (0.0, 0.95),
}
"""Inclusive bounds of each field: the one declaration the API's schema is built from."""

UNITS: dict[str, str] = {
    "width": "frame width in pixels",
    "height": "frame height in pixels",
    "hfov_deg": "horizontal field of view in degrees (a pinhole model)",
    "height_m": "camera height above the road in metres",
    "pitch_deg": "downward tilt of the optical axis in degrees",
    "forward_m": "camera position ahead of the rear axle in metres",
    "crop_top": "fraction of the frame's height training drops from the top (empty: the network's own)",
    "crop_bottom": "fraction of the frame's height training drops from the bottom (empty: the network's own)",
}

FORMAT_DEFAULTS: dict[str, CameraParams] = {
    # The built-in simulator's own camera.
    "backseat": CameraParams(),
    # Donkeycar's stock camera: a Raspberry Pi camera with the wide-angle (~160 degree
    # diagonal, fisheye) lens at 160x120, on a 1:10 car. The fisheye is not modelled: a
    # 120 degree horizontal pinhole approximates its centre; 0.2 m above the road on the
    # roll cage, tilted 20 degrees down, about 0.2 m ahead of the rear axle (wheelbase ~0.26 m).
    "donkey": CameraParams(
        width=160, height=120, hfov_deg=120.0, height_m=0.2, pitch_deg=20.0, forward_m=0.2
    ),
    # Udacity's simulator: 320x160 centre camera of a full-size car (Unity's default 60
    # degree vertical field of view at 2:1 gives ~98 degrees horizontally).
    "udacity": CameraParams(width=320, height=160, hfov_deg=98.0, height_m=1.4, pitch_deg=5.0, forward_m=1.5),
}
"""The camera of a project that has not set one, per import format."""


class CameraError(ValueError):
    """A bad camera setting; ``field`` names the field."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"{field}: {message}")


@dataclass(frozen=True)
class ProjectCamera:
    """A project's camera: the geometry and the crop training uses."""

    params: CameraParams
    crop_top: float | None = None
    crop_bottom: float | None = None

    @classmethod
    def from_dict(cls, doc: dict[str, Any]) -> ProjectCamera:
        """From the flat form ``{"width": 160, ..., "crop_top": 0.25}``; a missing geometry
        field takes the built-in simulator's value. Raises :class:`CameraError` naming the
        field for an unknown field or a value out of :data:`BOUNDS`."""
        if not isinstance(doc, dict):
            raise CameraError("camera", "expected an object")
        known = set(GEOMETRY_FIELDS) | set(CROP_FIELDS)
        for k in doc:
            if k not in known:
                raise CameraError(str(k), f"unknown camera field; known: {', '.join(sorted(known))}")
        vals: dict[str, Any] = {}
        for k, v in doc.items():
            if v is None and k in CROP_FIELDS:
                vals[k] = None
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise CameraError(k, "must be a finite number")
            if k in ("width", "height") and v != int(v):
                raise CameraError(k, "must be a whole number of pixels")
            lo, hi = BOUNDS[k]
            if not lo <= v <= hi:
                raise CameraError(k, f"{v} is out of range [{lo:g}, {hi:g}]")
            vals[k] = int(v) if k in ("width", "height") else float(v)
        top, bottom = vals.get("crop_top"), vals.get("crop_bottom")
        if (top or 0.0) + (bottom or 0.0) >= 0.95:
            raise CameraError("crop_bottom", "crop_top + crop_bottom must leave at least 5 % of the rows")
        if int(vals.get("width", 160)) * int(vals.get("height", 120)) > 4096 * 4096:
            raise CameraError("height", "width x height is more pixels than an imported frame may have")
        params = CameraParams(**{k: v for k, v in vals.items() if k in GEOMETRY_FIELDS})
        return cls(params, top, bottom)

    def to_dict(self) -> dict[str, Any]:
        """The flat form :meth:`from_dict` reads."""
        out: dict[str, Any] = {k: getattr(self.params, k) for k in GEOMETRY_FIELDS}
        out["crop_top"], out["crop_bottom"] = self.crop_top, self.crop_bottom
        return out


def camera_from_meta(doc: Any) -> CameraParams | None:
    """A ``meta["camera"]`` document as CameraParams (None when absent or unreadable)."""
    if not isinstance(doc, dict):
        return None
    known = {f.name for f in fields(CameraParams)}
    try:
        return CameraParams(**{k: v for k, v in doc.items() if k in known})
    except TypeError:
        return None


def describe(camera: CameraParams) -> str:
    """A camera in a few words, for messages: ``160x120, 120° wide, 0.2 m up, 20° down``."""
    return (
        f"{camera.width}x{camera.height}, {camera.hfov_deg:g}° wide, "
        f"{camera.height_m:g} m up, {camera.pitch_deg:g}° down"
    )


def _geometry(camera: CameraParams) -> tuple[float, ...]:
    return tuple(round(float(getattr(camera, f)), 6) for f in GEOMETRY_FIELDS)


def camera_mismatch(trained_on: list[Any], recorded_with: Any) -> str | None:
    """Why a drive recorded with the camera ``recorded_with`` (a ``meta["camera"]``
    document) says little about a model whose training drives had the cameras
    ``trained_on``: a sentence naming both, or None when it is one of those cameras or either
    side is unknown. A model sees frames only through the camera it was trained on: another
    size, field of view, height or pitch puts the road elsewhere in the frame."""
    seen = [c for c in (camera_from_meta(d) for d in trained_on) if c is not None]
    cam = camera_from_meta(recorded_with)
    if cam is None or not seen or any(_geometry(c) == _geometry(cam) for c in seen):
        return None
    trained = "; ".join(dict.fromkeys(describe(c) for c in seen))
    return (
        f"recorded with another camera ({describe(cam)}) than the model was trained on ({trained}): "
        "its figures say how the model does on a camera it never saw"
    )


def camera_for_import(
    project: ProjectCamera | None, source_format: str, source_meta: dict[str, Any]
) -> tuple[CameraParams | None, str]:
    """The camera an imported drive is checked against and records, and where it came
    from (``source``, ``project``, ``default:<format>``, or ``none``); see the module."""
    own = camera_from_meta(source_meta.get("camera"))
    if own is not None:
        return own, "source"
    if project is not None:
        return project.params, "project"
    default = FORMAT_DEFAULTS.get(source_format)
    if default is not None:
        return default, f"default:{source_format}"
    return None, "none"


def _frame_size(path: Path) -> tuple[int, int] | None:
    from backseat.formats.images import header_size

    return header_size(path.read_bytes()) if path.is_file() else None


def fit_frames(
    drive_dir: Path,
    meta: dict[str, Any],
    *,
    project: ProjectCamera | None,
    source_format: str,
    resize: bool,
    file: str,
) -> dict[str, Any]:
    """Check the imported drive at ``drive_dir`` (core format: drive.json, frames/) against
    its camera, resize its frames when asked, and return its metadata with
    ``meta["camera"]`` (drive.json is rewritten to match). ``file``: the upload's name,
    for the error. Raises :class:`backseat.formats.errors.ImportFailed` (field
    ``resize_frames``) for frames of another size than a project camera's without ``resize``."""
    from backseat.formats.errors import ImportFailed

    out = dict(meta)
    cam, origin = camera_for_import(project, source_format, meta)
    frames = sorted((drive_dir / "frames").glob("*.jpg"))
    size = _frame_size(frames[0]) if frames else None
    resized = int(meta.get("resized_frames") or 0)
    if origin == "project" and resized and not resize:
        # the reader stored frames of other sizes at the first frame's size
        assert cam is not None
        first = f" {size[0]}x{size[1]}" if size else ""
        raise ImportFailed(
            f"{resized} frames are of another size than the first frame's{first} (the project's "
            f"camera is {cam.width}x{cam.height}); import with resize_frames to resize every frame",
            file=file,
            field="resize_frames",
        )
    if cam is not None and size is not None and size != (cam.width, cam.height):
        if origin == "project":
            if not resize:
                raise ImportFailed(
                    f"the frames are {size[0]}x{size[1]} pixels but the project's camera is "
                    f"{cam.width}x{cam.height}; set the project's camera to this size, or import "
                    "with resize_frames to resize every frame",
                    file=file,
                    field="resize_frames",
                )
            _resize_all(frames, (cam.width, cam.height))
            out["resized_from"] = [size[0], size[1]]
        elif origin.startswith("default:"):
            # the same lens at another resolution: the field of view is kept
            cam = replace(cam, width=size[0], height=size[1])
        # a source's own camera that disagrees with its frames: recorded as it says
    if cam is not None:
        out["camera"] = asdict(cam)
        out["camera_from"] = origin
    if project is not None and project.params != cam and origin == "source":
        out["project_camera"] = asdict(project.params)
    doc_path = drive_dir / "drive.json"
    if doc_path.is_file():
        doc = json.loads(doc_path.read_text())
        doc["meta"] = {**doc.get("meta", {}), **out}
        doc_path.write_text(json.dumps(doc, indent=2))
    return out


def _resize_all(frames: list[Path], size: tuple[int, int]) -> None:
    import cv2
    import numpy as np

    for p in frames:
        img = cv2.imdecode(np.frombuffer(p.read_bytes(), np.uint8), cv2.IMREAD_COLOR)
        assert img is not None  # the reader decoded and stored every frame
        img = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 92])
        p.write_bytes(buf.tobytes())
