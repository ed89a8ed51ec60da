"""The train task's body: snapshot -> Trainer.fit -> checkpoints -> registered model.

Checkpoints go to storage at every epoch end (``jobs/<id>/checkpoint.pt``), so a redelivered
or re-queued job resumes from its last finished epoch instead of starting over."""

from __future__ import annotations

import hashlib
import json
import logging
import math
import shutil
import tempfile
from dataclasses import fields
from pathlib import Path
from typing import Any

from backend.core.config import get_settings
from backend.db import write_session
from backend.models import DatasetSnapshot, JobStatus, Project, TrainedModel, utcnow
from backend.schemas.jobs import EvalSpec
from backend.services.jobs import create_eval_job, dispatch
from backend.services.project_camera import project_camera
from backend.storage import Storage
from backseat.feedback import DEFAULT_THETA_MAX_DEG
from worker.jobs import Claim, JobCancelled
from worker.version import code_version

log = logging.getLogger(__name__)


def checkpoint_key(job_id: int) -> str:
    return f"jobs/{job_id}/checkpoint.pt"


def model_key(job_id: int) -> str:
    return f"jobs/{job_id}/model"


def cache_dir() -> Path:
    return get_settings().data_dir.resolve() / "cache"


def load_dataset(
    storage: Storage, snapshot_prefix: str, config: dict[str, Any], *, camera: Any = None
) -> Any:
    """The snapshot's train and validation sets, θ_max, and where they come from on this
    machine (a :class:`backseat.distributed.RunSpec`'s data fields, for a run on several
    processes); ``camera``: the project's camera (:class:`backseat.cameras.ProjectCamera`),
    whose crop replaces the network's where it sets one."""
    from backseat.datasets import preprocess_for
    from backseat.snapshot import load_snapshot

    cache = cache_dir()
    snap_dir = storage.local_dir(snapshot_prefix, cache)
    if storage.is_local():
        drive_root = Path(storage.path(""))
        snap = load_snapshot(snap_dir, drive_root)
    else:  # download each drive once into the worker's cache
        snap = load_snapshot(snap_dir, cache)
        for d in snap.drives:
            storage.local_dir(d.path, cache)
    pre = preprocess_for(config["net"], camera=camera)
    # Snapshots never change: their preprocessed frames are cached once per (snapshot, network
    # input, sampling rate) and memory-mapped by every later job, with no JPEG decoding.
    # (named by a hash of the snapshot's manifest, not its id: a database may reuse a deleted id)
    digest = hashlib.sha256(json.dumps(snap.doc, sort_keys=True, default=str).encode()).hexdigest()[:16]
    key = f"{digest}-{pre.height}x{pre.width}-crop{pre.crop_top:g},{pre.crop_bottom:g}-{snap.fps or 'all'}fps"
    frames_cache = str(cache / "datasets" / f"snapshot-{key}.npy")
    max_frames = config.get("max_frames")
    source = {
        "snapshot_dir": str(snap_dir),
        "drive_root": str(snap.drive_root),
        "preprocess": dict(pre.__dict__),
        "cache": frames_cache,
        "max_frames": max_frames,
    }
    train_ds, val_ds = snap.training_sets(pre, cache=frames_cache, max_frames=max_frames)
    theta_max = snap.drives[0].theta_max_deg if snap.drives else DEFAULT_THETA_MAX_DEG
    return train_ds, val_ds, theta_max, source


PROGRESS_KINDS = ("step", "epoch", "restart")


def progress_of(event: dict[str, Any]) -> Any:
    """The :class:`backseat.train.Progress` a distributed run's event reports."""
    from backseat.train import Progress

    return Progress(**{f.name: event[f.name] for f in fields(Progress)})


def _finite(metrics: dict[str, Any]) -> dict[str, Any]:
    """JSON has no NaN/inf: store them as null."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in metrics.items()}


def run_train(claim: Claim, sender: Any) -> dict[str, Any]:
    from backseat.distributed import CHECKPOINT, RunSpec, launch
    from backseat.train import JOB_FIELDS, FitResult, Progress, TrainConfig, Trainer

    settings = get_settings()
    storage = Storage.from_settings(settings)
    cfg = claim.config
    with write_session() as db:
        job = claim.locked_job(db)
        snap_row = db.get(DatasetSnapshot, job.snapshot_id) if job.snapshot_id else None
        if snap_row is None:
            raise ValueError(
                f"job {claim.job_id}: dataset snapshot {cfg.get('snapshot_id')} no longer exists"
            )
        prefix = snap_row.storage_prefix or f"snapshots/{snap_row.id}/"
        camera = project_camera(db.get(Project, snap_row.project_id))
        job.message = "loading the dataset"
    train_ds, val_ds, theta_max, source = load_dataset(storage, prefix, cfg, camera=camera)
    claim.check()
    # the row holds the config resolved when the job was created (TrainConfig.settings_dict)
    tc = TrainConfig.from_dict({**{k: cfg[k] for k in JOB_FIELDS if k in cfg}, "theta_max_deg": theta_max})
    trainer = Trainer(tc, train_ds, val_ds)
    work = Path(tempfile.mkdtemp(prefix=f"backseat-job-{claim.job_id}-"))
    try:
        resumed: int | None = None
        if storage.exists(checkpoint_key(claim.job_id)):
            local = work / "resume.pt"
            local.write_bytes(storage.read_bytes(checkpoint_key(claim.job_id)))
            trainer.load_checkpoint(local)
            resumed = trainer.step
            log.info("job %s: resuming from step %s", claim.job_id, resumed)
        claim.report(
            force=True,
            total_steps=trainer.total_steps,
            step=trainer.step,
            resumed_from_step=resumed,
            message=f"training (resumed from step {resumed})" if resumed else "training",
            result={"train_frames": train_ds.n_frames, "val_frames": val_ds.n_frames},
        )

        processes = int(cfg.get("processes") or 1)
        ranks_dir = work / "ranks"  # a run on several processes: its files (backseat.distributed)
        if processes > 1 and resumed is not None:
            ranks_dir.mkdir()
            shutil.copyfile(work / "resume.pt", ranks_dir / CHECKPOINT)

        def checkpoint() -> Path:
            """This epoch's checkpoint on disk (the ranks' rank 0 wrote it before its event)."""
            return ranks_dir / CHECKPOINT if processes > 1 else trainer.save_checkpoint(work / "last.pt")

        def on_progress(p: Progress) -> None:
            frac = p.step / p.total_steps if p.total_steps else 1.0
            eta = p.eta_s if math.isfinite(p.eta_s) else None
            if p.kind == "restart":
                claim.report(
                    force=True,
                    step=0,
                    progress=0.0,
                    eta_s=None,
                    message=(
                        f"training (restarted: the network collapsed to a constant output at step "
                        f"{p.metrics['step']:.0f}; lr now {p.metrics['lr']:g})"
                    ),
                )
            elif p.kind == "epoch":
                # Trainer.fit saves its own checkpoint right after this call; save here so the
                # upload and the row saying which step it holds are written together.
                ckpt = checkpoint()
                storage.write_bytes(checkpoint_key(claim.job_id), ckpt.read_bytes())
                claim.report(
                    force=True,
                    metrics=("epoch", p.step, p.epoch, _finite(p.metrics)),
                    step=p.step,
                    epoch=p.epoch + 1,
                    progress=frac,
                    checkpoint_step=p.step,
                    eta_s=eta,
                )
            else:
                claim.report(
                    force=p.step >= p.total_steps,
                    metrics=(
                        "step",
                        p.step,
                        p.epoch,
                        _finite({**p.metrics, "samples_per_s": p.samples_per_s}),
                    ),
                    step=p.step,
                    epoch=p.epoch,
                    progress=frac,
                    eta_s=eta,
                )

        if processes > 1:
            spec = RunSpec(config=tc.to_dict(), work_dir=str(ranks_dir), resume=resumed is not None, **source)
            done = launch(
                spec,
                processes,
                on_event=lambda e: on_progress(progress_of(e)) if e["kind"] in PROGRESS_KINDS else None,
                should_cancel=claim.should_stop,
            )
            result = FitResult(**{f.name: done[f.name] for f in fields(FitResult)})
            model_dir, world_size = ranks_dir / "model", int(done["world_size"])
        else:
            result = trainer.fit(progress=on_progress, should_cancel=claim.should_stop)
            model_dir, world_size = work / "model", 1
        claim.check()
        if result.cancelled:  # should_stop said so, but neither flag is set: cannot happen
            raise JobCancelled(f"job {claim.job_id} stopped")
        if processes == 1:
            trainer.export(model_dir)
        storage.put_dir(model_dir, model_key(claim.job_id))
        history = [_finite(r) for r in result.history]
        # the metrics of the weights the model keeps (the best validation row with keep_best)
        final = next(
            (r for r in history if result.best_step is not None and r.get("step") == result.best_step),
            history[-1] if history else {},
        )
        to_send = []
        with write_session() as db:
            job = claim.locked_job(db)
            model = db.query(TrainedModel).filter_by(job_id=job.id).one_or_none()
            if model is None:
                model = TrainedModel(
                    name=job.name,
                    job_id=job.id,
                    project_id=job.project_id,
                    snapshot_id=job.snapshot_id,
                    grid_id=job.grid_id,
                    config={
                        **tc.to_dict(),
                        "max_frames": cfg.get("max_frames"),
                        "snapshot_id": cfg.get("snapshot_id"),
                    },
                    metrics={
                        "final": final,
                        "history": history,
                        "steps": result.step,
                        "best_step": result.best_step,
                        "stopped_early": result.stopped_early,
                        "restarts": result.restarts,
                    },
                    artifact_key=model_key(job.id),
                    code_version=code_version(),
                    created_by_id=job.created_by_id,
                )
                db.add(model)
                db.flush()
            for spec_doc in cfg.get("evaluate", []):
                ev_job, _ = create_eval_job(
                    db,
                    model=model,
                    spec=EvalSpec.model_validate(spec_doc),
                    user_id=job.created_by_id,
                    parent_id=job.id,
                    grid_id=job.grid_id,
                    max_attempts=job.max_attempts,  # as many tries as the job that queued it
                )
                to_send.append(ev_job)
            job.status = JobStatus.succeeded
            job.finished_at = utcnow()
            job.progress = 1.0
            job.step = result.step
            job.eta_s = 0.0
            job.message = f"model {model.id} registered"
            job.result = {
                **(job.result or {}),
                "model_id": model.id,
                "final": final,
                "processes": world_size,  # the ranks that trained it, as they reported
            }
            model_id = model.id
        dispatch(sender, to_send)
        return {"job_id": claim.job_id, "model_id": model_id, "steps": result.step}
    finally:
        shutil.rmtree(work, ignore_errors=True)


def mark_cancelled(claim: Claim) -> None:
    claim.finish(JobStatus.cancelled, message="cancelled")
