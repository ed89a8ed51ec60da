"""Dataset snapshots on disk: exactly what a model was trained on.

A snapshot is a directory::

    <snapshot>/snapshot.json   {"format": "backseat-snapshot/1", "name": ..., "feedback": {params},
                                "normalizer_deg": 21.7, "sampling": {"fps": 2.0},
                                "split": {"val_frac": 0.15, "how": "blocks", "seed": 0},
                                "drives": [{"key": "d0", "id": 7, "name": ..., "path": "drives/7",
                                            "theta_max_deg": 50.0, "n_frames": 600,
                                            "n_labeled": 540}, ...],
                                "n_frames": 540, "meta": {...}}
    <snapshot>/feedback.npz    per drive key k: "<k>.frames" (int64 frame indices of the labeled
                                frames), "<k>.theta" (normalized), "<k>.correction_deg"
                                (aggregated over annotators), "<k>.f" (feedback)

``path`` is each drive's core-format directory (:mod:`backseat.drive`) relative to a
drive root chosen by the reader (the backend stores drives under ``drives/<id>/``, so a
worker passes the storage root or its local download cache). The normalizer is frozen in
degrees: feedback in the snapshot never changes when more labels arrive later.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from backseat.feedback import DEFAULT_THETA_MAX_DEG
from backseat.interventions import approved_mask

FORMAT = "backseat-snapshot/1"
SNAPSHOT_JSON = "snapshot.json"
FEEDBACK_NPZ = "feedback.npz"


class SnapshotError(ValueError):
    """A snapshot is malformed or does not match its drives; the message names what."""


@dataclass
class SnapshotDrive:
    """One drive's frozen labels in a snapshot."""

    path: str
    """Core-format drive directory, relative to the drive root (e.g. ``drives/7``)."""
    frames: np.ndarray
    """(K,) int64 indices of the frames in the snapshot (the labeled ones), increasing."""
    theta: np.ndarray
    """(K,) float32 demonstrated steering at those frames, normalized by theta_max_deg."""
    correction_deg: np.ndarray
    """(K,) float32 correction in degrees (aggregated over annotators)."""
    f: np.ndarray
    """(K,) float32 feedback in [-1, 1]."""
    theta_max_deg: float = DEFAULT_THETA_MAX_DEG
    n_frames: int = 0
    """Frames in the whole drive (0: unknown, taken as max(frames) + 1)."""
    id: int | str | None = None
    name: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.frames = np.asarray(self.frames, dtype=np.int64).reshape(-1)
        self.theta = np.asarray(self.theta, dtype=np.float32).reshape(-1)
        self.correction_deg = np.asarray(self.correction_deg, dtype=np.float32).reshape(-1)
        self.f = np.asarray(self.f, dtype=np.float32).reshape(-1)
        label = self.name or self.path
        k = len(self.frames)
        for attr in ("theta", "correction_deg", "f"):
            if len(getattr(self, attr)) != k:
                raise SnapshotError(
                    f"drive {label}: {attr} has {len(getattr(self, attr))} rows, frames has {k}"
                )
        if k and (self.frames[0] < 0 or np.any(np.diff(self.frames) <= 0)):
            raise SnapshotError(f"drive {label}: frame indices must be >= 0 and strictly increasing")
        if not self.n_frames:
            self.n_frames = int(self.frames[-1]) + 1 if k else 0
        if k and self.frames[-1] >= self.n_frames:
            raise SnapshotError(f"drive {label}: frame {int(self.frames[-1])} is not in [0, {self.n_frames})")
        for attr, lim in (("theta", 1.0), ("f", 1.0), ("correction_deg", math.inf)):
            v = getattr(self, attr)
            bad = ~np.isfinite(v) | (np.abs(v) > lim)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise SnapshotError(
                    f"drive {label}, frame {int(self.frames[i])}: {attr}={float(v[i])} is invalid"
                )

    def __len__(self) -> int:
        return len(self.frames)

    def full(self, values: np.ndarray, fill: float = 0.0) -> np.ndarray:
        """Scatter per-snapshot-frame ``values`` into an (n_frames,) array."""
        out = np.full(self.n_frames, fill, dtype=np.float32)
        out[self.frames] = values
        return out

    def mask(self) -> np.ndarray:
        m = np.zeros(self.n_frames, dtype=bool)
        m[self.frames] = True
        return m


@dataclass
class Snapshot:
    """A loaded snapshot: its document and frozen per-drive labels."""

    doc: dict[str, Any]
    drives: list[SnapshotDrive]
    drive_root: Path | None = None

    @property
    def name(self) -> str:
        return str(self.doc.get("name", ""))

    @property
    def feedback_params(self) -> dict[str, Any]:
        return dict(self.doc.get("feedback", {}))

    @property
    def normalizer_deg(self) -> float | None:
        v = self.doc.get("normalizer_deg")
        return None if v is None else float(v)

    @property
    def fps(self) -> float | None:
        return self.doc.get("sampling", {}).get("fps", 2.0)

    @property
    def split_params(self) -> dict[str, Any]:
        """Keyword arguments for :meth:`FeedbackDataset.split`."""
        return dict(self.doc.get("split", {}))

    @property
    def n_frames(self) -> int:
        return sum(len(d) for d in self.drives)

    def validation_frames(self, t: Sequence[np.ndarray], max_frames: int | None = None) -> list[np.ndarray]:
        """Per drive, the frame indices a model trained on this snapshot held out for
        validation (``t``: each drive's timestamps). The same sampling, cap and split as
        :meth:`dataset` then ``FeedbackDataset.split(**split_params)`` give the trainer."""
        from backseat.datasets import capped_rows, dataset_rows, split_indices

        rows = [
            dataset_rows(np.asarray(tk), self.fps, d.mask()) for d, tk in zip(self.drives, t, strict=True)
        ]
        frame = np.concatenate(rows) if rows else np.zeros(0, np.int64)
        drive = np.concatenate([np.full(len(r), k) for k, r in enumerate(rows)]) if rows else frame
        keep = capped_rows(len(frame), max_frames)
        if keep is not None:
            frame, drive = frame[keep], drive[keep]
        _, val = split_indices(drive, **self.split_params)
        return [np.sort(frame[val][drive[val] == k]) for k in range(len(self.drives))]

    def drive_dir(self, d: SnapshotDrive) -> Path:
        if self.drive_root is None:
            raise SnapshotError("no drive_root given: pass it to load_snapshot")
        return self.drive_root / d.path

    def load_drives(self, *, frames: bool | Literal["lazy"] = True) -> list[Any]:
        """The core drives, checked against the snapshot (frame count, theta)."""
        from backseat.drive import Drive

        out = []
        for d in self.drives:
            drive = Drive.load(self.drive_dir(d), frames=frames)
            label = d.name or d.path
            if len(drive) != d.n_frames:
                raise SnapshotError(
                    f"drive {label} at {self.drive_dir(d)}: has {len(drive)} frames, "
                    f"the snapshot expects {d.n_frames}"
                )
            if len(d) and not np.allclose(drive.theta[d.frames], d.theta, atol=1e-4):
                raise SnapshotError(
                    f"drive {label} at {self.drive_dir(d)}: theta differs from the snapshot's"
                )
            drive.meta.setdefault("name", label)
            out.append(drive)
        return out

    def dataset(
        self,
        preprocess: Any = None,
        fps: float | None | Literal["snapshot"] = "snapshot",
        flip: bool = True,
        *,
        workers: int = 2,
        cache: str | Path | None = None,
    ) -> Any:
        """A :class:`backseat.datasets.FeedbackDataset` of the snapshot's frames.

        fps: subsampling rate; ``"snapshot"`` (default) uses the rate the snapshot
        recorded (2 frames/s unless set); None keeps every labeled frame.
        cache: memory-map the preprocessed images from this file (datasets larger than RAM).
        Frames are decoded lazily: only those the sampling keeps.
        """
        from backseat.datasets import FeedbackDataset

        drives = self.load_drives(frames="lazy")
        use_fps = self.fps if fps == "snapshot" else fps
        corrections = [d.full(d.correction_deg) for d in self.drives]
        ds = FeedbackDataset.from_drives(
            drives,
            [d.full(d.f) for d in self.drives],
            corrections_deg=corrections,
            masks=[d.mask() for d in self.drives],
            approved=[approved_mask(drive.meta, c) for drive, c in zip(drives, corrections, strict=True)],
            preprocess=preprocess,
            fps=use_fps,
            flip=flip,
            workers=workers,
            cache=cache,
        )
        ds.meta["snapshot"] = {
            "name": self.name,
            "id": self.doc.get("id"),
            "feedback": self.feedback_params,
            "normalizer_deg": self.normalizer_deg,
        }
        return ds

    def training_sets(
        self, preprocess: Any, *, cache: str | Path | None = None, max_frames: int | None = None
    ) -> tuple[Any, Any]:
        """The (train, validation) sets a job trains on: the snapshot's dataset at its sampling
        rate, capped to ``max_frames`` (evenly spread), split as the snapshot says."""
        from backseat.datasets import capped_rows

        ds = self.dataset(preprocess=preprocess, workers=1, cache=cache)
        keep = capped_rows(ds.n_frames, max_frames)
        if keep is not None:
            ds = ds.subset(keep)
        return ds.split(**self.split_params)


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def write_snapshot(
    out_dir: str | Path,
    drives: Sequence[SnapshotDrive],
    *,
    feedback_params: dict[str, Any],
    normalizer_deg: float | None,
    name: str = "",
    fps: float | None = 2.0,
    split: dict[str, Any] | None = None,
    meta: dict[str, Any] | None = None,
    snapshot_id: int | str | None = None,
) -> Path:
    """Write a snapshot directory (atomically: files are renamed into place).

    feedback_params: how f was computed (eps_deg, normalize, scope, aggregation, version...).
    normalizer_deg: the normalizer in degrees actually used (the dataset-wide one, or the
        largest of several when normalized per group; per-group values go in
        ``feedback_params["normalizer_deg"]``). None when no frame is labeled.
    """
    root = Path(out_dir)
    root.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, np.ndarray] = {}
    entries = []
    for k, d in enumerate(drives):
        key = f"d{k}"
        arrays[f"{key}.frames"] = d.frames
        arrays[f"{key}.theta"] = d.theta
        arrays[f"{key}.correction_deg"] = d.correction_deg
        arrays[f"{key}.f"] = d.f
        entries.append(
            {
                "key": key,
                "id": d.id,
                "name": d.name,
                "path": d.path,
                "theta_max_deg": float(d.theta_max_deg),
                "n_frames": int(d.n_frames),
                "n_labeled": len(d),
                "meta": d.meta,
            }
        )
    doc = {
        "format": FORMAT,
        "id": snapshot_id,
        "name": name,
        "feedback": feedback_params,
        "normalizer_deg": None if normalizer_deg is None else float(normalizer_deg),
        "sampling": {"fps": fps},
        "split": split or {"val_frac": 0.15, "how": "blocks", "seed": 0},
        "drives": entries,
        "n_frames": sum(len(d) for d in drives),
        "meta": meta or {},
    }
    fd, tmp = tempfile.mkstemp(dir=root, suffix=".npz.tmp")
    os.close(fd)
    with open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
    os.replace(tmp, root / FEEDBACK_NPZ)
    tmpj = root / (SNAPSHOT_JSON + ".tmp")
    tmpj.write_text(json.dumps(_jsonable(doc), indent=2, allow_nan=False))
    os.replace(tmpj, root / SNAPSHOT_JSON)
    return root


def load_snapshot(path: str | Path, drive_root: str | Path | None = None) -> Snapshot:
    """Read a snapshot directory; ``drive_root`` is where the drives' relative paths start."""
    root = Path(path)
    doc_path = root / SNAPSHOT_JSON
    try:
        doc = json.loads(doc_path.read_text())
    except FileNotFoundError as e:
        raise SnapshotError(f"{doc_path}: missing") from e
    except json.JSONDecodeError as e:
        raise SnapshotError(f"{doc_path}: not JSON ({e})") from e
    if doc.get("format") != FORMAT:
        raise SnapshotError(f"{doc_path}: field 'format' is {doc.get('format')!r}, expected {FORMAT!r}")
    npz_path = root / FEEDBACK_NPZ
    if not npz_path.is_file():
        raise SnapshotError(f"{npz_path}: missing")
    drives: list[SnapshotDrive] = []
    with np.load(npz_path, allow_pickle=False) as z:
        for i, entry in enumerate(doc.get("drives", [])):
            key = entry.get("key", f"d{i}")
            try:
                arrs = {a: z[f"{key}.{a}"] for a in ("frames", "theta", "correction_deg", "f")}
            except KeyError as err:
                raise SnapshotError(f"{npz_path}: no arrays for drive {key} ({err})") from None
            drives.append(
                SnapshotDrive(
                    path=entry["path"],
                    theta_max_deg=float(entry.get("theta_max_deg", DEFAULT_THETA_MAX_DEG)),
                    n_frames=int(entry.get("n_frames", 0)),
                    id=entry.get("id"),
                    name=entry.get("name", ""),
                    meta=entry.get("meta", {}),
                    **arrs,
                )
            )
    return Snapshot(doc=doc, drives=drives, drive_root=None if drive_root is None else Path(drive_root))
