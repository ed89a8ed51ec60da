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
from backseat.feedback import DEFAULT_THETA_MAX_DEG
from backseat.fields import check as check_settings
from backseat.fields import setting, setting_names
from backseat.nets import NET_DEFAULTS, build_net

CHECKPOINT_FORMAT = "backseat-checkpoint/1"
MODEL_FORMAT = "backseat-model/1"


def default_fnet_angles() -> list[float]:
    """The authors' 21 candidate angles within +-15 degrees, in degrees."""
    return [float(a) for a in np.linspace(-15.0, 15.0, 21)]


@dataclass
class TrainConfig:
    """Everything a training run depends on; stored in checkpoints, exports and job rows.

    Fields declared with :func:`backseat.fields.setting` (help, bounds, group) are what a job
    sets: the API's job config (``backend.schemas.jobs.TrainJobConfig``), ``backseat train``'s
    options and the web's job form are all made from them, so a field added here is settable
    everywhere without a second list. A loss's hyperparameters are declared on its
    :class:`backseat.losses.LossSpec`. Plain fields (threads, checkpointing, theta_max_deg)
    belong to the process running the job, not to the job.
    """

    loss: str = setting(
        "corrected",
        help="a loss in backseat.losses.REGISTRY, or 'fnet'",
        choices=(*losses.REGISTRY, "fnet"),
        group="loss",
    )
    alpha: float = setting(
        1.0,
        help="negative-feedback scale: f := max(f, alpha*f), after thresholding",
        ge=0,
        le=1,
        group="loss",
    )
    threshold: bool = setting(
        False, help="f := sign(f) first (threshold + alpha 0 = behavioral cloning)", group="loss"
    )
    lr: float | None = setting(
        None,
        help="Adam learning rate; empty: the network's default (backseat.nets.NET_DEFAULTS)",
        gt=0,
        le=1,
        group="optimizer",
    )
    weight_decay: float = setting(0.0, help="Adam weight decay", ge=0, le=1, group="optimizer")
    batch_size: int = setting(32, help="examples per optimizer step", ge=1, le=4096, group="optimizer")
    epochs: int = setting(
        30,
        help="at most this many passes over the flip-augmented training set (early stopping may end sooner)",
        ge=1,
        le=1000,
        group="schedule",
    )
    min_steps: int = setting(
        0,
        help="train at least this many optimizer steps (more epochs on small data sets)",
        ge=0,
        le=10**6,
        group="schedule",
    )
    patience: int | None = setting(
        5,
        help="stop when the validation loss has not improved for this many validations (empty: never)",
        ge=1,
        le=1000,
        group="schedule",
    )
    keep_best: bool = setting(
        True, help="end with the weights of the best validation loss, not the last", group="schedule"
    )
    grad_clip: float | None = setting(
        1.0, help="clip the gradient norm to this (empty: no clipping)", gt=0, le=1000, group="optimizer"
    )
    net: str = setting(
        "pilotnet",
        help="'pilotnet' (default on CPU) or 'inception' (the paper's)",
        choices=tuple(NET_DEFAULTS),
        group="network",
    )
    net_kwargs: dict[str, Any] = field(default_factory=dict)
    """Extra constructor arguments, e.g. {'freeze_trunk': True, 'pool': 5}."""
    seed: int = setting(
        0, help="seeds python, numpy, torch and the data order", ge=0, le=2**31 - 1, group="run"
    )
    device: str = setting(
        "auto",
        help="'auto' (cuda, then mps, then cpu), or a torch device",
        pattern=r"^(auto|cpu|mps|cuda(:\d+)?)$",
        group="run",
    )
    mixed_precision: bool = setting(
        True, help="on CUDA: bf16 autocast and channels_last (ignored elsewhere)", group="run"
    )
    threads: int | None = None
    """torch CPU threads; None leaves torch's default."""
    theta_max_deg: float = DEFAULT_THETA_MAX_DEG
    """Degrees of steering at theta = 1 (for the cloning error); the data set's."""
    d_floor: float = losses.hyperparam_setting("d_floor")
    weighted_beta: float = losses.hyperparam_setting("weighted_beta")
    weighted_w_max: float = losses.hyperparam_setting("weighted_w_max")
    corrected_k: float = losses.hyperparam_setting("corrected_k")
    approved_weight: float = setting(
        0.0,
        help="weight of the drive-along frames a person watched and let the model drive (c = 0), "
        "against 1 for every other frame; 0 trains a drive-along on its takeovers and nudges "
        "alone (the approvals of a model's own steering taught it its errors in bench/rounds.py "
        "--weak-start-live)",
        ge=0,
        le=1,
        group="loss",
    )
    fnet_angles_deg: list[float] = setting(
        help="candidate angles (degrees) an FNet policy chooses among",
        default_factory=default_fnet_angles,
        group="loss: fnet",
    )
    collapse_restarts: int = setting(
        2,
        help="when the network collapses to a constant output, start again from fresh weights at "
        "half the lr, at most this many times (0: never)",
        ge=0,
        le=10,
        group="schedule",
    )
    checkpoint_every: int = 0
    """Save a checkpoint every this many steps (0: only at epoch ends and the end)."""
    max_steps: int | None = setting(
        None, help="stop after this many optimizer steps in total (empty: no cap)", ge=1, group="schedule"
    )

    def __post_init__(self) -> None:
        if self.loss != "fnet" and self.loss not in losses.REGISTRY:
            raise ValueError(f"loss={self.loss!r}: expected one of {sorted(losses.REGISTRY)} or 'fnet'")
        if self.net not in NET_DEFAULTS:
            raise ValueError(f"net={self.net!r}: expected one of {sorted(NET_DEFAULTS)}")
        if self.batch_size < 1 or self.epochs < 0 or self.min_steps < 0:
            raise ValueError(
                f"batch_size={self.batch_size}, epochs={self.epochs}, min_steps={self.min_steps}: "
                "must be >= 1, >= 0 and >= 0"
            )
        if self.lr is None:
            self.lr = NET_DEFAULTS[self.net].lr
        if not (self.lr > 0):
            raise ValueError(f"lr={self.lr}: must be > 0")
        if self.patience is not None and self.patience < 1:
            raise ValueError(f"patience={self.patience}: must be >= 1 (or None: never stop early)")

    @property
    def is_fnet(self) -> bool:
        return self.loss == "fnet"

    @property
    def learning_rate(self) -> float:
        assert self.lr is not None  # resolved in __post_init__
        return self.lr

    def loss_kwargs(self) -> dict[str, Any]:
        """The keyword arguments of :func:`backseat.losses.reneg_loss` this config sets."""
        spec = losses.REGISTRY[self.loss]
        return {
            "threshold": self.threshold,
            "alpha": self.alpha,
            **{h.kw: getattr(self, h.field) for h in spec.hyperparams},
        }

    def check(self) -> None:
        """Refuse a setting outside its declared bounds (``backseat.fields.SettingError``, naming
        the field): what the API's and the CLI's validation enforce. Not done on construction,
        so code and tests may go beyond a form's bounds (``epochs=0`` to export untrained)."""
        check_settings(self)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def settings_dict(self) -> dict[str, Any]:
        """The settings a job sets, resolved (``lr`` is the rate it trains at): what a job
        row stores, read back with :meth:`from_dict`."""
        doc = self.to_dict()
        return {k: doc[k] for k in JOB_FIELDS}

    @classmethod
    def from_dict(cls, doc: dict[str, Any]) -> TrainConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(doc) - known)
        if unknown:
            raise ValueError(f"unknown config fields {unknown}; known: {sorted(known)}")
        return cls(**doc)


COLLAPSE_STD = 1e-5
"""A network whose outputs on the validation frames spread less than this (in its output's
units) while its targets spread 100x more has collapsed to a constant output: at a high lr its
ELU trunk can saturate, after which no gradient reaches it and training never recovers
(seen at lr 3e-3 in bench/reproduce.py, 2 of 30 runs; smoothness 0 on the road). A freshly
initialized PilotNet spreads ~1e-3 on simulator frames, a trained one ~0.1."""
COLLAPSE_LR_FACTOR = 0.5

JOB_FIELDS: tuple[str, ...] = setting_names(TrainConfig)
"""The fields a training job sets (the others belong to the process that runs it)."""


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
    """'step' after each optimizer step; 'epoch' at an epoch end (metrics = validation row);
    'restart' when the network collapsed and the run starts over (metrics = the restart)."""


@dataclass
class FitResult:
    step: int
    epoch: int
    cancelled: bool
    history: list[dict[str, float]]
    """One row per epoch end: epoch, step, train_loss, val_loss, cloning_error_deg."""
    checkpoint: str | None = None
    best_step: int | None = None
    """The step whose weights the model ends with (``keep_best``), None without validation."""
    stopped_early: bool = False
    """The validation loss stopped improving (``patience``) before the step budget ran out."""
    restarts: list[dict[str, float]] = field(default_factory=list)
    """Each collapse the run restarted after: its step, output spread and the new lr."""


def _weighted_rows(ds: FeedbackDataset, approved_weight: float, what: str) -> FeedbackDataset:
    """``ds`` without the rows a zero weight leaves out of the loss (approved drive-along frames
    at ``approved_weight`` 0), so an epoch is the frames that teach."""
    if approved_weight > 0 or not bool(ds.approved.any()):
        return ds
    keep = np.flatnonzero(~ds.approved.numpy())
    if what == "training" and len(keep) == 0:
        raise ValueError(
            f"approved_weight=0 leaves no {what} frames: every frame is one a person approved in a "
            "drive-along; raise approved_weight or add labeled drives"
        )
    return ds.subset(keep)


class Trainer:
    """Trains a policy network (or an FNet) on a :class:`FeedbackDataset`."""

    def __init__(
        self, config: TrainConfig, train_ds: FeedbackDataset, val_ds: FeedbackDataset | None = None
    ) -> None:
        self.config = config
        if config.threads:
            torch.set_num_threads(config.threads)
        self.device = resolve_device(config.device)
        # bf16 autocast and channels_last: ~2x on recent GPUs, no effect on the CPU path
        self.fast_cuda = self.device.type == "cuda" and config.mixed_precision
        self.train_ds = _weighted_rows(train_ds, config.approved_weight, "training")
        self.val_ds = None if val_ds is None else _weighted_rows(val_ds, config.approved_weight, "validation")
        self.restarts: list[dict[str, float]] = []
        self._val_target_std: float | None = None
        self.shard = (0, 1)
        """(rank, world size): this process's share of each batch (backseat.distributed)."""
        self._start(config.seed, config.learning_rate)

    def _start(self, seed: int, lr: float) -> None:
        """Fresh weights and optimizer, step 0: the start of a run, or of a restart."""
        config = self.config
        seed_everything(seed)
        self.net = build_net(
            config.net, fnet=config.is_fnet, input_hw=self.train_ds.input_hw, **config.net_kwargs
        ).to(self.device)
        if self.fast_cuda:
            self.net = self.net.to(memory_format=torch.channels_last)  # type: ignore[call-overload]
        self.train_net = self.wrap_for_training(self.net)
        params = [p for p in self.net.parameters() if p.requires_grad]
        self.optimizer = torch.optim.Adam(params, lr=lr, weight_decay=config.weight_decay)
        self.step = 0
        self.history: list[dict[str, float]] = []
        # early stopping: the best validation loss so far, its step and weights (on the CPU)
        self.best_val = math.inf
        self.best_step: int | None = None
        self.best_state: dict[str, torch.Tensor] | None = None
        self.since_best = 0

    @property
    def lr(self) -> float:
        """The learning rate in use (the config's, lowered by each restart)."""
        return float(self.optimizer.param_groups[0]["lr"])

    # -- steps ---------------------------------------------------------------
    @property
    def steps_per_epoch(self) -> int:
        return num_batches(len(self.train_ds), self.config.batch_size)

    @property
    def epochs(self) -> int:
        """Epochs to run: the config's, or more when ``min_steps`` needs them."""
        spe = self.steps_per_epoch
        return max(self.config.epochs, math.ceil(self.config.min_steps / spe) if spe else 0)

    @property
    def total_steps(self) -> int:
        """The step budget (early stopping may end the run sooner)."""
        total = self.steps_per_epoch * self.epochs
        return min(total, self.config.max_steps) if self.config.max_steps is not None else total

    def example_weights(self, batch: dict[str, torch.Tensor]) -> torch.Tensor | None:
        """Per-example loss weights (approved drive-along frames weigh ``approved_weight``),
        or None when every example weighs 1."""
        approved = batch.get("approved")
        if approved is None or self.config.approved_weight == 1.0 or not bool(approved.any()):
            return None
        return torch.where(approved, self.config.approved_weight, 1.0).to(batch["theta"].dtype)

    def wrap_for_training(self, net: torch.nn.Module) -> torch.nn.Module:
        """The module training steps call (a distributed run wraps the network to average its
        gradients over the ranks); checkpoints and exports keep ``self.net`` itself."""
        return net

    def _compute_loss(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        img, theta, f = batch["image"], batch["theta"], batch["f"]
        weight = self.example_weights(batch)
        net = self.train_net if self.net.training else self.net
        if self.config.is_fnet:
            pred = net(img, theta)
            return losses.fnet_loss(pred, f, weight=weight), pred
        pred = net(img)
        kw = self.config.loss_kwargs()
        if losses.REGISTRY[self.config.loss].needs_correction:
            kw["correction"] = batch["correction"]
        return losses.reneg_loss(self.config.loss, pred, theta, f, weight=weight, **kw), pred

    def compute_loss(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """(loss, prediction) for a batch already on the device. For an FNet the
        prediction is its estimate of f at the demonstrated angle."""
        if not self.fast_cuda:
            return self._compute_loss(batch)
        with torch.autocast("cuda", dtype=torch.bfloat16):
            loss, pred = self._compute_loss(batch)
        return loss.float(), pred.float()

    def _to_device(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        out = {k: v.to(self.device, non_blocking=True) for k, v in batch.items()}
        if self.fast_cuda:
            out["image"] = out["image"].contiguous(memory_format=torch.channels_last)
        return out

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
        if self.config.grad_clip is not None:
            # a single huge step is what turned a run into a constant output at high lr
            torch.nn.utils.clip_grad_norm_(self.net.parameters(), self.config.grad_clip)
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
        total, n = 0.0, 0.0
        abs_err, n_pos = 0.0, 0
        preds, targets = [], []
        for start in range(0, ds.n_frames, batch_size):
            idx = torch.arange(start, min(start + batch_size, ds.n_frames))
            b = self._to_device(ds.batch(idx))
            loss, pred = self.compute_loss(b)
            w = self.example_weights(b)
            share = float(w.sum()) if w is not None else float(len(idx))
            total += float(loss) * share
            n += share
            preds.append(pred.float().cpu())
            targets.append(b["f" if self.config.is_fnet else "theta"].float().cpu())
            if not self.config.is_fnet:
                pos = b["f"] > 0
                abs_err += float((pred[pos] - b["theta"][pos]).abs().sum())
                n_pos += int(pos.sum())
        out = {"val_loss": total / n, "pred_std": float(torch.cat(preds).std(correction=0))}
        if ds is self.val_ds:
            self._val_target_std = float(torch.cat(targets).std(correction=0))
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

        Validates at every epoch end; with ``patience`` the run stops once the validation
        loss has not improved for that many validations (never before ``min_steps``), and
        with ``keep_best`` the network ends with its best validation weights.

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
        stopped_early = self._patience_ran_out()
        running: list[float] = []

        def steps_per_s() -> float:
            el = time.perf_counter() - t0
            return (self.step - step0) / el if el > 0 else 0.0

        def eta_s() -> float:
            """The time left at this run's rate so far (its evaluations included): the one
            ETA every progress report carries, so no report says 0 s while steps remain."""
            rate = steps_per_s()
            return (total - self.step) / rate if rate > 0 else math.inf

        while self.step < total and not stopped_early:
            epoch, start = divmod(self.step, spe)
            for batch in self.train_ds.batches(
                self.config.batch_size,
                shuffle=True,
                seed=self.config.seed,
                epoch=epoch,
                start=start,
                shard=self.shard,
            ):
                if should_cancel is not None and should_cancel():
                    cancelled = True
                    break
                m = self.train_step(batch)
                running.append(m["train_loss"])
                if progress is not None:
                    rate = steps_per_s()
                    progress(
                        Progress(
                            step=self.step,
                            total_steps=total,
                            epoch=epoch,
                            metrics=m,
                            eta_s=eta_s(),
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
                if self._collapsed(row):
                    self._restart(row)
                    running = []
                    if progress is not None:
                        progress(
                            Progress(
                                step=0,
                                total_steps=total,
                                epoch=0,
                                metrics=self.restarts[-1],
                                eta_s=math.inf,
                                samples_per_s=0.0,
                                kind="restart",
                            )
                        )
                    continue
                self._track_best(row)
                stopped_early = self.step < total and self._patience_ran_out()
                if progress is not None:
                    progress(
                        Progress(
                            step=self.step,
                            total_steps=total,
                            epoch=epoch,
                            metrics=row,
                            eta_s=0.0 if self.step >= total or stopped_early else eta_s(),
                            samples_per_s=0.0,
                            kind="epoch",
                        )
                    )
                if ckpt_dir is not None:
                    last_ckpt = str(self.save_checkpoint(ckpt_dir / "last.pt"))
        if cancelled and ckpt_dir is not None:
            last_ckpt = str(self.save_checkpoint(ckpt_dir / "last.pt"))
        if not cancelled and self.config.keep_best and self.best_state is not None:
            self.net.load_state_dict(self.best_state)
        return FitResult(
            step=self.step,
            epoch=self.step // spe if spe else 0,
            cancelled=cancelled,
            history=list(self.history),
            checkpoint=last_ckpt,
            best_step=self.best_step if self.config.keep_best else None,
            stopped_early=stopped_early,
            restarts=list(self.restarts),
        )

    def _collapsed(self, row: dict[str, float]) -> bool:
        """The network outputs a constant while its targets vary, and a restart is left."""
        target_std = self._val_target_std or 0.0
        return (
            len(self.restarts) < self.config.collapse_restarts
            and row.get("pred_std", math.inf) < COLLAPSE_STD
            and target_std >= 100 * COLLAPSE_STD
        )

    def _restart(self, row: dict[str, float]) -> None:
        """Start over from fresh weights (another init seed) at a lower lr, with the whole
        step budget: a collapsed network gets no gradient, so going on would waste it."""
        lr = self.lr * COLLAPSE_LR_FACTOR
        self.restarts.append({"step": float(self.step), "pred_std": row["pred_std"], "lr": lr})
        self._start(self.config.seed + len(self.restarts), lr)

    def _track_best(self, row: dict[str, float]) -> None:
        val = row.get("val_loss")
        if val is None or not math.isfinite(val):
            return
        if val < self.best_val:
            self.best_val, self.best_step, self.since_best = float(val), self.step, 0
            if self.config.keep_best:
                self.best_state = {
                    k: v.detach().to("cpu", copy=True) for k, v in self.net.state_dict().items()
                }
        else:
            self.since_best += 1

    def _patience_ran_out(self) -> bool:
        p = self.config.patience
        return p is not None and self.since_best >= p and self.step >= self.config.min_steps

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
            "early_stopping": json.dumps(
                {"best_val": self.best_val, "best_step": self.best_step, "since_best": self.since_best}
            ),
            "best_model": self.best_state or {},
            "restarts": json.dumps(self.restarts),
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
        self.restarts = json.loads(state.get("restarts", "[]"))  # the optimizer's state has the lr
        self.net.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.step = int(state["step"])
        self.history = json.loads(state.get("history", "[]"))
        es = json.loads(state.get("early_stopping", "{}"))
        self.best_val = float(es.get("best_val", math.inf))
        self.best_step = es.get("best_step")
        self.since_best = int(es.get("since_best", 0))
        self.best_state = dict(state["best_model"]) if state.get("best_model") else None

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
            "best_step": self.best_step if self.config.keep_best else None,
            "history": self.history,
            "restarts": self.restarts,
        }
        (out / "config.json").write_text(json.dumps(doc, indent=2))
        return out
