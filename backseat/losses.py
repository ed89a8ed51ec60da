"""ReNeg losses: regression with positive and negative examples.

Every loss is one function in :data:`LOSSES` returning the per-example loss;
:func:`reneg_loss` shapes the feedback (threshold, then alpha, the paper's
order) and averages over the whole batch, as the paper does.

D = |theta - theta_hat|. Losses that divide by D or raise it to a negative
power use ``max(D, d_floor)`` so negative examples stay finite: with the
default floor 1e-2 a negative example's exponential loss is at most
1e-2 ** -2 = 1e4 per unit of |f|, and its gradient is zero below the floor.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import torch

from backseat.feedback import DEFAULT_THETA_MAX_DEG
from backseat.fields import setting

D_FLOOR = 1e-2
"""Floor on D for the exponential and inverse losses (in normalized-theta units)."""


class LossFn(Protocol):
    def __call__(
        self, pred: torch.Tensor, theta: torch.Tensor, f: torch.Tensor, **kw: Any
    ) -> torch.Tensor: ...


def scalar_loss(pred: torch.Tensor, theta: torch.Tensor, f: torch.Tensor, **_: Any) -> torch.Tensor:
    """f * D^2: the paper's best loss; MSE when f = 1."""
    return f * (theta - pred) ** 2


def exponential_loss(
    pred: torch.Tensor, theta: torch.Tensor, f: torch.Tensor, *, d_floor: float = D_FLOOR, **_: Any
) -> torch.Tensor:
    """D^(2f): negative examples have their largest loss at D = d_floor."""
    d = torch.clamp((theta - pred).abs(), min=d_floor)
    return d ** (2.0 * f)


def inverse_loss(
    pred: torch.Tensor, theta: torch.Tensor, f: torch.Tensor, *, d_floor: float = D_FLOOR, **_: Any
) -> torch.Tensor:
    """|f| * D^(2 sign f) (appendix): positive examples pull quadratically,
    negative examples push with a loss that falls off as 1/D^2."""
    d = (theta - pred).abs()
    pos = f.abs() * d**2
    neg = f.abs() / torch.clamp(d, min=d_floor) ** 2
    return torch.where(f >= 0, pos, neg)


def absolute_loss(pred: torch.Tensor, theta: torch.Tensor, f: torch.Tensor, **_: Any) -> torch.Tensor:
    """f * D (appendix)."""
    return f * (theta - pred).abs()


def weighted_loss(
    pred: torch.Tensor,
    theta: torch.Tensor,
    f: torch.Tensor,
    *,
    beta: float = 1.0,
    w_max: float = 20.0,
    **_: Any,
) -> torch.Tensor:
    """Beyond the paper (AWR-style): w * D^2 with w = min(exp(f / beta), w_max).
    Every example pulls; good ones pull harder. Bounded, so it cannot diverge."""
    w = torch.clamp(torch.exp(f / beta), max=w_max)
    return w * (theta - pred) ** 2


def corrected_loss(
    pred: torch.Tensor,
    theta: torch.Tensor,
    f: torch.Tensor,
    *,
    correction: torch.Tensor | None = None,
    k: float = 1.0,
    **_: Any,
) -> torch.Tensor:
    """Beyond the paper (D-COACH-style): regress toward clip(theta + k * c), with
    c the correction in normalized-theta units (degrees / theta_max_deg)."""
    if correction is None:
        raise ValueError("the 'corrected' loss needs the batch field 'correction'")
    target = torch.clamp(theta + k * correction, -1.0, 1.0)
    return (target - pred) ** 2


@dataclass(frozen=True)
class Hyperparam:
    """A loss hyperparameter: the loss function's keyword ``kw``, the flat
    :class:`backseat.train.TrainConfig` field that sets it (flat, so the job configs stored in
    the database keep their names), its default, help and bounds."""

    kw: str
    field: str
    default: float
    help: str
    ge: float | None = None
    gt: float | None = None
    le: float | None = None

    def setting(self, group: str) -> Any:
        """The TrainConfig field declaring it (see :func:`backseat.fields.setting`)."""
        return setting(self.default, help=self.help, group=group, ge=self.ge, gt=self.gt, le=self.le)


@dataclass(frozen=True)
class LossSpec:
    """A policy-network loss and the hyperparameters it reads.

    Each :class:`Hyperparam` is declared here once; TrainConfig's field for it is made from
    this declaration (:func:`hyperparam_setting`), and the trainer, the CLI and the web's job
    form read this table, so a new loss with a hyperparameter is one entry here plus the
    one-line TrainConfig field that names it.
    """

    fn: Callable[..., torch.Tensor]
    summary: str
    hyperparams: tuple[Hyperparam, ...] = ()
    needs_correction: bool = False
    """The batch's corrections are passed as ``correction`` (the loss regresses toward them)."""

    @property
    def fields(self) -> tuple[str, ...]:
        """The TrainConfig fields this loss reads."""
        return tuple(h.field for h in self.hyperparams)


_D_FLOOR = Hyperparam(
    "d_floor", "d_floor", D_FLOOR, "floor on D for the exponential / inverse losses", gt=0, le=1
)
REGISTRY: dict[str, LossSpec] = {
    "scalar": LossSpec(scalar_loss, "f·D²: the paper's best; MSE when f = 1"),
    "exponential": LossSpec(exponential_loss, "D^(2f)", (_D_FLOOR,)),
    "inverse": LossSpec(inverse_loss, "|f|·D^(2 sign f) (appendix)", (_D_FLOOR,)),
    "absolute": LossSpec(absolute_loss, "f·D (appendix)"),
    "weighted": LossSpec(
        weighted_loss,
        "min(exp(f/β), w_max)·D² (AWR-style)",
        (
            Hyperparam("beta", "weighted_beta", 1.0, "'weighted' loss temperature beta", gt=0, le=100),
            Hyperparam("w_max", "weighted_w_max", 20.0, "'weighted' loss weight cap", ge=1, le=1e6),
        ),
    ),
    "corrected": LossSpec(
        corrected_loss,
        "(clip(θ + k·c) − θ̂)²: regress toward the corrected steering (D-COACH-style)",
        (Hyperparam("k", "corrected_k", 1.0, "'corrected' loss gain k on the correction", ge=0, le=10),),
        needs_correction=True,
    ),
}
"""Policy-network losses by name (FNet, trained on f itself, is the trainer's 'fnet')."""


def hyperparam_setting(field_name: str) -> Any:
    """TrainConfig's field for the hyperparameter ``field_name``, from the losses declaring it
    (grouped under the first of them, e.g. 'loss: weighted')."""
    for name, spec in REGISTRY.items():
        for h in spec.hyperparams:
            if h.field == field_name:
                return h.setting(group=f"loss: {name}")
    raise KeyError(f"no loss declares the hyperparameter field {field_name!r}")


FNET_HYPERPARAMS = ("fnet_angles_deg",)
"""The TrainConfig fields an FNet reads besides the shared ones."""

LOSSES: dict[str, Callable[..., torch.Tensor]] = {name: spec.fn for name, spec in REGISTRY.items()}
"""Policy-network losses by name; each returns the per-example loss."""

PAPER_LOSSES = ("scalar", "exponential", "inverse", "absolute")

BEHAVIORAL_CLONING: dict[str, Any] = {"loss": "scalar", "threshold": True, "alpha": 0.0}
"""The preset that recovers behavioral cloning (MSE on positive frames)."""


def shape_feedback(f: torch.Tensor, *, threshold: bool = False, alpha: float = 1.0) -> torch.Tensor:
    """Threshold (f := sign f), then alpha (f := max(f, alpha * f))."""
    if threshold:
        f = torch.sign(f)
    return torch.maximum(f, alpha * f)


def reneg_loss(
    name: str,
    pred: torch.Tensor,
    theta: torch.Tensor,
    f: torch.Tensor,
    *,
    threshold: bool = False,
    alpha: float = 1.0,
    weight: torch.Tensor | None = None,
    **kw: Any,
) -> torch.Tensor:
    """Shaped feedback, then the named loss, averaged over the whole batch (weighted by
    ``weight`` per example when given)."""
    try:
        fn = LOSSES[name]
    except KeyError:
        raise ValueError(f"loss {name!r} is not one of {sorted(LOSSES)} (or 'fnet')") from None
    shaped = shape_feedback(f, threshold=threshold, alpha=alpha)
    return batch_mean(fn(pred, theta, shaped, **kw), weight)


def fnet_loss(pred_f: torch.Tensor, f: torch.Tensor, weight: torch.Tensor | None = None) -> torch.Tensor:
    """FNet regresses the feedback itself: MSE between predicted and given f."""
    return batch_mean((pred_f - f) ** 2, weight)


def batch_mean(per_example: torch.Tensor, weight: torch.Tensor | None = None) -> torch.Tensor:
    """The batch's mean loss; with ``weight``, sum(w * loss) / sum(w) (0 when every weight is 0)."""
    if weight is None:
        return per_example.mean()
    return (weight * per_example).sum() / weight.sum().clamp_min(1e-12)


def cloning_error_deg(
    pred: torch.Tensor, theta: torch.Tensor, f: torch.Tensor, theta_max_deg: float = DEFAULT_THETA_MAX_DEG
) -> torch.Tensor:
    """Mean |theta_hat - theta| * theta_max over the frames with f > 0 (NaN if none)."""
    pos = f > 0
    if not bool(pos.any()):
        return torch.tensor(float("nan"))
    return (pred[pos] - theta[pos]).abs().mean() * theta_max_deg
