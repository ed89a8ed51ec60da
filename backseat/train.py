"""The ReNeg training loop: one config, one seeding block, ``train_step``,
validation, checkpoints that resume exactly, progress and cancel callbacks.

A Celery task is a thin shell around :class:`Trainer`::

    trainer = Trainer(TrainConfig(loss="scalar", alpha=1.0), train_ds, val_ds)
    result = trainer.fit(progress=report, should_cancel=flag.is_set, checkpoint_dir=d)
    trainer.export(out_dir)          # model.pt (state_dict) + config.json
"""

from __future__ import annotations

import json
import math
import random
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch

from backseat import losses
from backseat.datasets import FeedbackDataset, num_batches
from backseat.nets import build_net

CHECKPOINT_FORMAT = "backseat-checkpoint/1"
MODEL_FORMAT = "backseat-model/1"


def default_fnet_angles() -> list[float]:
    """The authors' 21 candidate angles within +-15 degrees, in degrees."""
    return [float(a) for a in np.linspace(-15.0, 15.0, 21)]


@dataclass
class TrainConfig:
    """Everything a training run depends on; stored in checkpoints and exports."""

    loss: str = "scalar"
    """A name in backseat.losses.LOSSES, or 'fnet' to train an FNet (MSE on f)."""
    alpha: float = 1.0
    """Negative-feedback scale: f := max(f, alpha * f) (after thresholding)."""
    threshold: bool = False
    """Replace f by sign(f) first. threshold + alpha 0 = behavioral cloning."""
    lr: float = 1e-5
    """Adam learning rate; the paper's tuned best (1e-6 was its initial default)."""
    weight_decay: float = 0.0
    """Adam weight decay."""
    batch_size: int = 100
    """Examples per step (the paper: 100)."""
    epochs: int = 5
    """Passes over the (flip-augmented) training set (the paper: 5)."""
    net: str = "pilotnet"
    """'pilotnet' (default on CPU) or 'inception' (the paper's)."""
    net_kwargs: dict[str, Any] = field(default_factory=dict)
    """Extra constructor arguments, e.g. {'freeze_trunk': True, 'pool': 5}."""
    seed: int = 0
    """Seeds python, numpy, torch and the data order."""
    device: str = "auto"
    """'auto' (cuda, then mps, then cpu), or a torch device string."""
    threads: int | None = None
    """torch CPU threads; None leaves torch's default."""
    theta_max_deg: float = 50.0
    """Degrees of steering at theta = 1 (for the cloning error)."""
    d_floor: float = losses.D_FLOOR
    """Floor on D for the exponential / inverse losses."""
    weighted_beta: float = 1.0
    """'weighted' loss temperature beta."""
    weighted_w_max: float = 20.0
    """'weighted' loss weight cap."""
    corrected_k: float = 1.0
    """'corrected' loss gain k on the correction."""
    fnet_angles_deg: list[float] = field(default_factory=default_fnet_angles)
    """Candidate angles (degrees) an FNet policy chooses among."""
    checkpoint_every: int = 0
    """Save a checkpoint every this many steps (0: only at epoch ends and the end)."""
    max_steps: int | None = None
    """Stop after this many steps in total (None: run all epochs)."""

    def __post_init__(self) -> None:
        if self.loss != "fnet" and self.loss not in losses.LOSSES:
            raise ValueError(f"loss={self.loss!r}: expected one of {sorted(losses.LOSSES)} or 'fnet'")
        if self.batch_size < 1 or self.epochs < 0:
            raise ValueError(f"batch_size={self.batch_size}, epochs={self.epochs}: must be >= 1 and >= 0")
        if not (self.lr > 0):
            raise ValueError(f"lr={self.lr}: must be > 0")

    @property
    def is_fnet(self) -> bool:
        return self.loss == "fnet"

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, doc: dict[str, Any]) -> TrainConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(doc) - known)
        if unknown:
            raise ValueError(f"unknown config fields {unknown}; known: {sorted(known)}")
        return cls(**doc)


def seed_everything(seed: int) -> None:
    """The one seeding block: python, numpy, torch (and CUDA through torch)."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def resolve_device(device: str) -> torch.device:
    if device != "auto":
        return torch.device(device)
    if torch.cuda.is_available():
        return torch.device("cuda")
    if getattr(torch.backends, "mps", None) is not None and torch.backends.mps.is_available():
        return torch.device("mps")
    return torch.device("cpu")


@dataclass
class Progress:
    """What a progress callback receives, between steps."""

    step: int
    total_steps: int
    epoch: int
    metrics: dict[str, float]
    eta_s: float
    samples_per_s: float
    kind: str = "step"
    """'step' after each optimizer step; 'epoch' at an epoch end (metrics = validation row)."""


@dataclass
class FitResult:
    step: int
    epoch: int
    cancelled: bool
    history: list[dict[str, float]]
    """One row per epoch end: epoch, step, train_loss, val_loss, cloning_error_deg."""
    checkpoint: str | None = None


class Trainer:
    """Trains a policy network (or an FNet) on a :class:`FeedbackDataset`."""

    def __init__(
        self, config: TrainConfig, train_ds: FeedbackDataset, val_ds: FeedbackDataset | None = None
    ) -> None:
        self.config = config
        if config.threads:
            torch.set_num_threads(config.threads)
        seed_everything(config.seed)
        self.device = resolve_device(config.device)
        self.net = build_net(
            config.net, fnet=config.is_fnet, input_hw=train_ds.input_hw, **config.net_kwargs
        ).to(self.device)
        params = [p for p in self.net.parameters() if p.requires_grad]
        self.optimizer = torch.optim.Adam(params, lr=config.lr, weight_decay=config.weight_decay)
        self.train_ds = train_ds
        self.val_ds = val_ds
        self.step = 0
        self.history: list[dict[str, float]] = []

    # -- steps ---------------------------------------------------------------
    @property
    def steps_per_epoch(self) -> int:
        return num_batches(len(self.train_ds), self.config.batch_size)

    @property
    def total_steps(self) -> int:
        total = self.steps_per_epoch * self.config.epochs
        return min(total, self.config.max_steps) if self.config.max_steps is not None else total

    def _loss_kwargs(self) -> dict[str, Any]:
        c = self.config
        kw: dict[str, Any] = {"threshold": c.threshold, "alpha": c.alpha}
        if c.loss in ("exponential", "inverse"):
            kw["d_floor"] = c.d_floor
        elif c.loss == "weighted":
            kw.update(beta=c.weighted_beta, w_max=c.weighted_w_max)
        elif c.loss == "corrected":
            kw["k"] = c.corrected_k
        return kw

    def compute_loss(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """(loss, prediction) for a batch already on the device. For an FNet the
        prediction is its estimate of f at the demonstrated angle."""
        img, theta, f = batch["image"], batch["theta"], batch["f"]
        if self.config.is_fnet:
            pred = self.net(img, theta)
            return losses.fnet_loss(pred, f), pred
        pred = self.net(img)
        kw = self._loss_kwargs()
        if self.config.loss == "corrected":
            kw["correction"] = batch["correction"]
        return losses.reneg_loss(self.config.loss, pred, theta, f, **kw), pred

    def _to_device(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        return {k: v.to(self.device, non_blocking=True) for k, v in batch.items()}

    def train_step(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        """One optimizer step; returns train_loss and (policy nets) cloning error."""
        self.net.train()
        b = self._to_device(batch)
        loss, pred = self.compute_loss(b)
        if not torch.isfinite(loss):
            raise FloatingPointError(
                f"step {self.step}: loss is {float(loss)} "
                f"(loss={self.config.loss!r}; try a lower lr or alpha)"
            )
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        self.step += 1
        out = {"train_loss": float(loss.detach())}
        if not self.config.is_fnet:
            err = losses.cloning_error_deg(pred.detach(), b["theta"], b["f"], self.config.theta_max_deg)
            out["train_cloning_error_deg"] = float(err)
        return out

    @torch.no_grad()
    def evaluate(self, ds: FeedbackDataset | None = None, batch_size: int = 256) -> dict[str, float]:
        """Validation loss and cloning error (degrees, on f > 0 frames), without flips."""
        ds = ds if ds is not None else self.val_ds
        if ds is None or ds.n_frames == 0:
            return {}
        self.net.eval()
        total, n = 0.0, 0
        abs_err, n_pos = 0.0, 0
        for start in range(0, ds.n_frames, batch_size):
            idx = torch.arange(start, min(start + batch_size, ds.n_frames))
            b = self._to_device(ds.batch(idx))
            loss, pred = self.compute_loss(b)
            total += float(loss) * len(idx)
            n += len(idx)
            if not self.config.is_fnet:
                pos = b["f"] > 0
                abs_err += float((pred[pos] - b["theta"][pos]).abs().sum())
                n_pos += int(pos.sum())
        out = {"val_loss": total / n}
        if not self.config.is_fnet:
            out["cloning_error_deg"] = abs_err / n_pos * self.config.theta_max_deg if n_pos else float("nan")
        return out

    # -- the loop ------------------------------------------------------------
    def fit(
        self,
        *,
        progress: Callable[[Progress], None] | None = None,
        should_cancel: Callable[[], bool] | None = None,
        checkpoint_dir: str | Path | None = None,
    ) -> FitResult:
        """Train from the current step to the end; resumable at any step.

        progress: called after every step with a :class:`Progress`.
        should_cancel: checked before every step; True stops cleanly (a
        checkpoint is written when checkpoint_dir is given).
        """
        spe = self.steps_per_epoch
        total = self.total_steps
        ckpt_dir = Path(checkpoint_dir) if checkpoint_dir is not None else None
        last_ckpt: str | None = None
        t0 = time.perf_counter()
        step0 = self.step
        cancelled = False
        running: list[float] = []
        while self.step < total:
            epoch, start = divmod(self.step, spe)
            for batch in self.train_ds.batches(
                self.config.batch_size,
                shuffle=True,
                seed=self.config.seed,
                epoch=epoch,
                start=start,
            ):
                if should_cancel is not None and should_cancel():
                    cancelled = True
                    break
                m = self.train_step(batch)
                running.append(m["train_loss"])
                if progress is not None:
                    done = self.step - step0
                    el = time.perf_counter() - t0
                    rate = done / el if el > 0 else 0.0
                    progress(
                        Progress(
                            step=self.step,
                            total_steps=total,
                            epoch=epoch,
                            metrics=m,
                            eta_s=(total - self.step) / rate if rate > 0 else math.inf,
                            samples_per_s=rate * self.config.batch_size,
                        )
                    )
                if (
                    ckpt_dir is not None
                    and self.config.checkpoint_every
                    and self.step % self.config.checkpoint_every == 0
                ):
                    last_ckpt = str(self.save_checkpoint(ckpt_dir / "last.pt"))
                if self.step >= total:
                    break
            if cancelled:
                break
            if self.step % spe == 0 or self.step >= total:
                row = {
                    "epoch": float(epoch),
                    "step": float(self.step),
                    "train_loss": float(np.mean(running)) if running else float("nan"),
                    **self.evaluate(),
                }
                running = []
                self.history.append(row)
                if progress is not None:
                    progress(
                        Progress(
                            step=self.step,
                            total_steps=total,
                            epoch=epoch,
                            metrics=row,
                            eta_s=0.0,
                            samples_per_s=0.0,
                            kind="epoch",
                        )
                    )
                if ckpt_dir is not None:
                    last_ckpt = str(self.save_checkpoint(ckpt_dir / "last.pt"))
        if cancelled and ckpt_dir is not None:
            last_ckpt = str(self.save_checkpoint(ckpt_dir / "last.pt"))
        return FitResult(
            step=self.step,
            epoch=self.step // spe if spe else 0,
            cancelled=cancelled,
            history=list(self.history),
            checkpoint=last_ckpt,
        )

    # -- state ---------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Model, optimizer, step, history and config: all a resume needs."""
        return {
            "format": CHECKPOINT_FORMAT,
            "config": json.dumps(self.config.to_dict()),
            "model": self.net.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "step": self.step,
            "history": json.dumps(self.history),
            "input_hw": list(self.train_ds.input_hw),
            "preprocess": json.dumps(self.train_ds.meta.get("preprocess")),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(
                f"checkpoint field 'format' is {state.get('format')!r}, expected {CHECKPOINT_FORMAT!r}"
            )
        saved = json.loads(state["config"])
        if saved.get("net") != self.config.net or saved.get("loss") != self.config.loss:
            raise ValueError(
                f"checkpoint is net={saved.get('net')!r} loss={saved.get('loss')!r}, "
                f"this run is net={self.config.net!r} loss={self.config.loss!r}"
            )
        self.net.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.step = int(state["step"])
        self.history = json.loads(state.get("history", "[]"))

    def save_checkpoint(self, path: str | Path) -> Path:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_suffix(p.suffix + ".tmp")
        torch.save(self.state_dict(), tmp)
        tmp.replace(p)  # atomic: a crash never leaves a half-written checkpoint
        return p

    def load_checkpoint(self, path: str | Path) -> None:
        self.load_state_dict(torch.load(path, map_location=self.device, weights_only=True))

    def export(self, out_dir: str | Path) -> Path:
        """``model.pt`` (the network's state_dict) + ``config.json`` (config,
        preprocessing, metrics): what :func:`backseat.policy.load_policy` reads."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        torch.save(self.net.state_dict(), out / "model.pt")
        doc = {
            "format": MODEL_FORMAT,
            "config": self.config.to_dict(),
            "input_hw": list(self.train_ds.input_hw),
            "preprocess": self.train_ds.meta.get("preprocess"),
            "step": self.step,
            "history": self.history,
        }
        (out / "config.json").write_text(json.dumps(doc, indent=2))
        return out
