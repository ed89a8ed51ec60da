"""Datasets of (frame, theta, f) built from :class:`backseat.drive.Drive` s.

Pipeline: subsample each drive to about ``fps`` frames/s, preprocess frames
once (crop, resize to the network's input, keep uint8 (3, H, W)), hold them in
memory as one uint8 tensor, and serve batches by indexing it. Left-right flip
augmentation (theta -> -theta, correction -> -correction, f kept) doubles the
index space as the authors did: index ``i + N`` is frame ``i`` flipped, so the
order of a run is a pure function of (seed, epoch) and resumes exactly.

Labels on disk, for the CLI: ``<drive>/labels.csv`` with header
``frame,correction_deg`` and optionally ``annotator``; frames nobody labeled
are left out; several annotators are aggregated (mean by default).
"""

from __future__ import annotations

import csv
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from backseat.drive import Drive

LABELS_FIELDS = ("frame", "correction_deg")


class DatasetError(ValueError):
    """Bad input to a dataset; the message names the drive, row or field."""


@dataclass(frozen=True)
class Preprocess:
    """Crop (fractions of the height from the top / bottom), then resize."""

    height: int
    width: int
    crop_top: float = 0.0
    crop_bottom: float = 0.0

    def __call__(self, frames: np.ndarray) -> np.ndarray:
        """(N, H, W, 3) or (H, W, 3) uint8 RGB -> (N, 3, height, width) uint8."""
        import cv2

        arr = np.asarray(frames)
        if arr.ndim == 3:
            arr = arr[None]
        if arr.ndim != 4 or arr.shape[-1] != 3:
            raise DatasetError(f"frames: expected (N, H, W, 3) RGB, got shape {arr.shape}")
        if arr.dtype != np.uint8:
            raise DatasetError(f"frames: expected uint8, got {arr.dtype}")
        h = arr.shape[1]
        top = int(round(self.crop_top * h))
        bottom = h - int(round(self.crop_bottom * h))
        if bottom - top < 1:
            raise DatasetError(f"crop_top={self.crop_top}, crop_bottom={self.crop_bottom} leave no rows")
        out = np.empty((len(arr), 3, self.height, self.width), np.uint8)
        for i, img in enumerate(arr):
            r = cv2.resize(img[top:bottom], (self.width, self.height), interpolation=cv2.INTER_AREA)
            out[i] = r.transpose(2, 0, 1)
        return out


PREPROCESS = {
    # the road fills the lower part of a front camera: drop the sky, as PilotNet does
    "pilotnet": Preprocess(66, 200, crop_top=0.25),
    # the paper: whole frame bilinearly resized to 299x299
    "inception": Preprocess(299, 299),
}


def preprocess_for(net: str, *, camera: Any = None) -> Preprocess:
    """The network's preprocessing; ``camera`` (a :class:`backseat.cameras.ProjectCamera`, the
    project's camera setting) replaces its crop where the camera sets one."""
    try:
        pre = PREPROCESS[net]
    except KeyError:
        raise DatasetError(f"no preprocessing for net {net!r}; known: {sorted(PREPROCESS)}") from None
    if camera is None:
        return pre
    top = pre.crop_top if camera.crop_top is None else camera.crop_top
    bottom = pre.crop_bottom if camera.crop_bottom is None else camera.crop_bottom
    return Preprocess(pre.height, pre.width, top, bottom)


def subsample_indices(t: np.ndarray, fps: float | None = 2.0) -> np.ndarray:
    """Indices of frames at least 1/fps apart in time (the first frame kept).
    fps None or <= 0 keeps every frame."""
    t = np.asarray(t, dtype=np.float64)
    if fps is None or fps <= 0 or len(t) == 0:
        return np.arange(len(t))
    step = 1.0 / fps
    keep = [0]
    nxt = t[0] + step
    for i in range(1, len(t)):
        # small slack so 20 fps -> exactly every 10th frame despite rounding
        if t[i] >= nxt - 1e-6:
            keep.append(i)
            nxt = t[i] + step
    return np.asarray(keep, dtype=np.int64)


def dataset_rows(t: np.ndarray, fps: float | None, mask: np.ndarray | None = None) -> np.ndarray:
    """The frames of one drive that become dataset rows: those ``fps`` sampling keeps, and of
    them the ones ``mask`` marks (e.g. the labeled ones)."""
    idx = subsample_indices(t, fps)
    return idx if mask is None else idx[np.asarray(mask, dtype=bool)[idx]]


def capped_rows(n: int, max_frames: int | None) -> np.ndarray | None:
    """Rows kept of ``n`` when a job caps its data at ``max_frames`` (evenly spread), or None
    for all of them."""
    if not max_frames or n <= max_frames:
        return None
    return np.linspace(0, n - 1, max_frames).round().astype(np.int64)


def split_indices(
    drive_ids: np.ndarray,
    *,
    val_frac: float = 0.15,
    how: Literal["blocks", "random"] = "blocks",
    block_len: int = 20,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Train / validation indices.

    ``blocks`` (default): each drive's frames are cut into contiguous blocks of
    ``block_len`` frames (10 s at 2 fps) and whole blocks go to validation, so
    near-duplicate neighbouring frames do not leak across the split.
    ``random``: the paper's random frame split.
    """
    ids = np.asarray(drive_ids)
    n = len(ids)
    if not 0.0 <= val_frac < 1.0:
        raise DatasetError(f"val_frac={val_frac}: expected 0 <= val_frac < 1")
    rng = np.random.default_rng(seed)
    if how == "random":
        perm = rng.permutation(n)
        n_val = int(round(val_frac * n))
        return np.sort(perm[n_val:]), np.sort(perm[:n_val])
    if how != "blocks":
        raise DatasetError(f"split={how!r}: expected 'blocks' or 'random'")
    block_of = np.empty(n, dtype=np.int64)
    next_block = 0
    for d in np.unique(ids):
        idx = np.flatnonzero(ids == d)
        block_of[idx] = next_block + np.arange(len(idx)) // max(block_len, 1)
        next_block = int(block_of[idx].max()) + 1 if len(idx) else next_block
    order = rng.permutation(next_block)
    sizes = np.bincount(block_of, minlength=next_block)
    target = val_frac * n
    val_blocks: list[int] = []
    total = 0
    for b in order:
        if total >= target:
            break
        val_blocks.append(int(b))
        total += int(sizes[b])
    is_val = np.isin(block_of, val_blocks)
    return np.flatnonzero(~is_val), np.flatnonzero(is_val)


class FeedbackDataset:
    """In-memory (frame, theta, f, correction) examples.

    images: (N, 3, H, W) uint8 tensor, already preprocessed for the network.
    theta, f: (N,) float32; correction: (N,) float32 in normalized theta units
    (degrees / theta_max_deg), used by the 'corrected' loss.
    drive_id: (N,) int, which drive each frame came from (for the split).
    approved: (N,) bool, frames a person watched a model drive and let be in a drive-along
    (:func:`backseat.interventions.approved_mask`); ``TrainConfig.approved_weight`` weighs them.
    """

    def __init__(
        self,
        images: torch.Tensor,
        theta: Any,
        f: Any,
        *,
        correction: Any = None,
        drive_id: Any = None,
        approved: Any = None,
        flip: bool = True,
        meta: dict[str, Any] | None = None,
        rows: Any = None,
    ) -> None:
        self.images = torch.as_tensor(images)
        if self.images.dtype != torch.uint8 or self.images.ndim != 4 or self.images.shape[1] != 3:
            raise DatasetError(
                f"images: expected (N, 3, H, W) uint8, got {tuple(self.images.shape)} {self.images.dtype}"
            )
        # rows: which images this dataset's examples are (a subset of a shared, memory-mapped
        # image file keeps pointing into it instead of copying it into memory)
        self.rows = None if rows is None else torch.as_tensor(np.asarray(rows, dtype=np.int64))
        n = len(self.images) if self.rows is None else len(self.rows)
        self.theta = torch.as_tensor(np.asarray(theta, dtype=np.float32))
        self.f = torch.as_tensor(np.asarray(f, dtype=np.float32))
        self.correction = (
            torch.zeros(n)
            if correction is None
            else torch.as_tensor(np.asarray(correction, dtype=np.float32))
        )
        self.drive_id = (
            torch.zeros(n, dtype=torch.int64)
            if drive_id is None
            else torch.as_tensor(np.asarray(drive_id, dtype=np.int64))
        )
        self.approved = (
            torch.zeros(n, dtype=torch.bool)
            if approved is None
            else torch.as_tensor(np.asarray(approved, dtype=bool))
        )
        for name in ("theta", "f", "correction", "drive_id", "approved"):
            if len(getattr(self, name)) != n:
                raise DatasetError(f"{name} has {len(getattr(self, name))} rows, images has {n}")
        for name in ("theta", "f", "correction"):
            v = getattr(self, name)
            bad = ~torch.isfinite(v)
            if bool(bad.any()):
                i = int(torch.nonzero(bad)[0])
                raise DatasetError(f"row {i}: field {name!r} is not finite")
        for name in ("theta", "f"):
            v = getattr(self, name)
            if bool((v.abs() > 1).any()):
                i = int(torch.nonzero(v.abs() > 1)[0])
                raise DatasetError(f"row {i}: field {name!r}={float(v[i])} is outside [-1, 1]")
        self.flip = flip
        self.meta = meta or {}

    @property
    def n_frames(self) -> int:
        return len(self.images) if self.rows is None else len(self.rows)

    @property
    def on_disk(self) -> bool:
        """Images memory-mapped from a cache file (``from_drives(cache=...)``), not in RAM."""
        return bool(self.meta.get("cache"))

    def __len__(self) -> int:
        return self.n_frames * (2 if self.flip else 1)

    @property
    def input_hw(self) -> tuple[int, int]:
        return int(self.images.shape[2]), int(self.images.shape[3])

    def subset(self, idx: Sequence[int] | np.ndarray, *, flip: bool | None = None) -> FeedbackDataset:
        i = torch.as_tensor(np.asarray(idx, dtype=np.int64))
        shared = self.on_disk
        return FeedbackDataset(
            self.images if shared else self.images[i],
            self.theta[i],
            self.f[i],
            correction=self.correction[i],
            drive_id=self.drive_id[i],
            approved=self.approved[i],
            flip=self.flip if flip is None else flip,
            meta=self.meta,
            rows=(i if self.rows is None else self.rows[i]) if shared else None,
        )

    def split(
        self,
        *,
        val_frac: float = 0.15,
        how: Literal["blocks", "random"] = "blocks",
        block_len: int = 20,
        seed: int = 0,
    ) -> tuple[FeedbackDataset, FeedbackDataset]:
        tr, va = split_indices(
            self.drive_id.numpy(), val_frac=val_frac, how=how, block_len=block_len, seed=seed
        )
        return self.subset(tr), self.subset(va)

    def batch(self, idx: torch.Tensor) -> dict[str, torch.Tensor]:
        """Examples at (possibly flipped, >= n_frames) indices, as one batch."""
        n = self.n_frames
        flipped = idx >= n
        base = idx % n
        images = self.images[base if self.rows is None else self.rows[base]]
        sign = torch.where(flipped, -1.0, 1.0)
        if bool(flipped.any()):
            images[flipped] = images[flipped].flip(-1)
        return {
            "image": images,
            "theta": self.theta[base] * sign,
            "f": self.f[base],
            "correction": self.correction[base] * sign,
            "approved": self.approved[base],
        }

    def batches(
        self,
        batch_size: int,
        *,
        shuffle: bool = True,
        seed: int = 0,
        epoch: int = 0,
        start: int = 0,
        shard: tuple[int, int] = (0, 1),
    ) -> Iterator[dict[str, torch.Tensor]]:
        """Batches of one epoch; the order depends only on (seed, epoch).
        ``start`` skips that many batches (to resume mid-epoch). ``shard`` (rank, world size):
        this process's share of each batch (every rank draws the same order), so the ranks of
        a distributed run together see exactly the batches one process would."""
        if shuffle:
            g = torch.Generator().manual_seed(int(seed) * 100_003 + int(epoch))
            order = torch.randperm(len(self), generator=g)
        else:
            order = torch.arange(len(self))
        rank, size = shard
        chunks = [
            order[b * batch_size : (b + 1) * batch_size][rank::size]
            for b in range(start, num_batches(len(self), batch_size))
        ]
        if not self.on_disk:
            for idx in chunks:
                yield self.batch(idx)
            return
        # Disk-backed images: gather the next batch in a thread (page-cache reads and the
        # copy release the GIL) while the caller trains on this one.
        with ThreadPoolExecutor(max_workers=1) as ex:
            pending = ex.submit(self.batch, chunks[0]) if chunks else None
            for k in range(len(chunks)):
                assert pending is not None
                current = pending.result()
                pending = ex.submit(self.batch, chunks[k + 1]) if k + 1 < len(chunks) else None
                yield current

    @classmethod
    def from_drives(
        cls,
        drives: Sequence[Drive],
        feedback: Sequence[Any],
        *,
        corrections_deg: Sequence[Any] | None = None,
        preprocess: Preprocess | None = None,
        fps: float | None = 2.0,
        flip: bool = True,
        masks: Sequence[Any] | None = None,
        approved: Sequence[Any] | None = None,
        workers: int = 2,
        cache: str | Path | None = None,
    ) -> FeedbackDataset:
        """Build from drives with frames plus, per drive, a (N,) feedback array
        (and optionally the (N,) corrections in degrees, for the 'corrected' loss,
        and a (N,) bool mask of frames to use, e.g. the labeled ones; and a (N,) bool array
        of the drive-along frames the person approved, :func:`backseat.interventions.approved_mask`).

        ``cache``: a file path (.npy) for the preprocessed images, memory-mapped, so only the
        batches being trained on are resident and ``batches()`` gathers the next batch in
        parallel. An existing cache of the right shape is reused without decoding a frame:
        the caller names it after everything that determines it (e.g. an immutable snapshot,
        the network's preprocessing and the sampling rate)."""
        pre = preprocess or PREPROCESS["pilotnet"]
        if len(feedback) != len(drives):
            raise DatasetError(f"{len(drives)} drives but {len(feedback)} feedback arrays")
        if corrections_deg is not None and len(corrections_deg) != len(drives):
            raise DatasetError(f"{len(drives)} drives but {len(corrections_deg)} correction arrays")
        jobs: list[tuple[Drive, np.ndarray]] = []
        if approved is not None and len(approved) != len(drives):
            raise DatasetError(f"{len(drives)} drives but {len(approved)} approved arrays")
        thetas, fs, cs, ids, oks = [], [], [], [], []
        for k, d in enumerate(drives):
            name = d.meta.get("name", f"drive {k}")
            if d.frames is None:
                raise DatasetError(f"{name}: has no frames (a telemetry-only drive cannot train a net)")
            fk = np.asarray(feedback[k], dtype=np.float32)
            if fk.shape != (len(d),):
                raise DatasetError(f"{name}: feedback has shape {fk.shape}, drive has {len(d)} frames")
            m = None
            if masks is not None:
                m = np.asarray(masks[k], dtype=bool)
                if m.shape != (len(d),):
                    raise DatasetError(f"{name}: mask has shape {m.shape}, drive has {len(d)} frames")
            idx = dataset_rows(d.t, fps, m)
            jobs.append((d, idx))
            thetas.append(d.theta[idx])
            fs.append(fk[idx])
            if corrections_deg is not None:
                ck = np.asarray(corrections_deg[k], dtype=np.float32)
                if ck.shape != (len(d),):
                    raise DatasetError(
                        f"{name}: corrections have shape {ck.shape}, drive has {len(d)} frames"
                    )
                cs.append(ck[idx] / np.float32(d.theta_max_deg))
            ids.append(np.full(len(idx), k, dtype=np.int64))
            if approved is not None:
                ak = np.asarray(approved[k], dtype=bool)
                if ak.shape != (len(d),):
                    raise DatasetError(f"{name}: approved has shape {ak.shape}, drive has {len(d)} frames")
                oks.append(ak[idx])

        def _prep(job: tuple[Drive, np.ndarray]) -> np.ndarray:
            d, idx = job
            assert d.frames is not None
            return pre(d.frames[idx]) if len(idx) else np.zeros((0, 3, pre.height, pre.width), np.uint8)

        # cv2.resize releases the GIL: threads overlap the drives' preprocessing
        with ThreadPoolExecutor(max_workers=max(1, workers)) as ex:
            if cache is None:
                parts = list(ex.map(_prep, jobs))
                images = torch.from_numpy(
                    np.concatenate(parts) if parts else np.zeros((0, 3, pre.height, pre.width), np.uint8)
                )
            else:
                total = sum(len(idx) for _d, idx in jobs)
                shape = (total, 3, pre.height, pre.width)
                path = Path(cache)
                if not _cache_matches(path, shape):
                    path.parent.mkdir(parents=True, exist_ok=True)
                    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
                    mm = np.lib.format.open_memmap(tmp, mode="w+", dtype=np.uint8, shape=shape)
                    pos = 0
                    for part in ex.map(_prep, jobs):  # one drive at a time in memory
                        mm[pos : pos + len(part)] = part
                        pos += len(part)
                    mm.flush()
                    del mm
                    os.replace(tmp, path)  # atomic: readers see the whole cache or none
                images = torch.from_numpy(np.load(path, mmap_mode="r+"))
        return cls(
            images,
            np.concatenate(thetas) if thetas else np.zeros(0),
            np.concatenate(fs) if fs else np.zeros(0),
            correction=np.concatenate(cs) if cs else None,
            drive_id=np.concatenate(ids) if ids else None,
            approved=np.concatenate(oks) if oks else None,
            flip=flip,
            meta={
                "preprocess": pre.__dict__.copy(),
                "fps": fps,
                "cache": str(cache) if cache is not None else None,
                "drives": [d.meta.get("name", f"drive {k}") for k, d in enumerate(drives)],
            },
        )


def _cache_matches(path: Path, shape: tuple[int, ...]) -> bool:
    try:
        return tuple(np.load(path, mmap_mode="r").shape) == shape
    except (OSError, ValueError):
        return False


def num_batches(n: int, batch_size: int) -> int:
    return (n + batch_size - 1) // batch_size


def read_labels(
    drive_dir: str | Path, n_frames: int, *, how: Literal["mean", "median"] = "mean"
) -> tuple[np.ndarray, np.ndarray]:
    """Read ``<drive>/labels.csv``: returns (correction_deg (N,), labeled mask (N,)).
    Unlabeled frames get correction 0 and mask False."""
    from backseat.feedback import aggregate_corrections

    path = Path(drive_dir) / "labels.csv"
    if not path.is_file():
        raise DatasetError(f"{path}: missing (header frame,correction_deg[,annotator])")
    per: dict[str, np.ndarray] = {}
    with open(path, newline="", encoding="utf-8-sig") as fh:
        reader = csv.reader(fh)
        header = [h.strip() for h in next(reader, [])]
        if tuple(header[:2]) != LABELS_FIELDS or header[2:] not in ([], ["annotator"]):
            raise DatasetError(f"{path}: header must be frame,correction_deg[,annotator], got {header}")
        for lineno, row in enumerate(reader, start=2):
            if not any(cell.strip() for cell in row):
                continue
            if len(row) != len(header):
                raise DatasetError(f"{path} line {lineno}: {len(row)} fields, expected {len(header)}")
            try:
                frame = int(row[0])
            except ValueError:
                raise DatasetError(
                    f"{path} line {lineno}, field 'frame': {row[0]!r} is not an integer"
                ) from None
            if not 0 <= frame < n_frames:
                raise DatasetError(f"{path} line {lineno}, field 'frame': {frame} is not in [0, {n_frames})")
            try:
                c = float(row[1])
            except ValueError:
                raise DatasetError(
                    f"{path} line {lineno}, field 'correction_deg': {row[1]!r} is not a number"
                ) from None
            if not np.isfinite(c):
                raise DatasetError(f"{path} line {lineno}, field 'correction_deg': {row[1]!r} is not finite")
            ann = row[2] if len(row) > 2 else ""
            arr = per.setdefault(ann, np.full(n_frames, np.nan))
            arr[frame] = c
    if not per:
        return np.zeros(n_frames), np.zeros(n_frames, dtype=bool)
    agg = aggregate_corrections(np.stack(list(per.values())), how=how)
    mask = ~np.isnan(agg)
    return np.where(mask, agg, 0.0), mask
