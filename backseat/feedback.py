"""Backseat Driver feedback: turn demonstrated steering and a backseat driver's
corrections into feedback ``f`` in [-1, 1] (paper, section "Backseat Driver
Feedback").

Corrections are angles in degrees, signed like theta (positive = steer right).
With ``c_norm = c_deg / normalizer_deg`` (the normalizer is the largest |c| in
the normalization scope, or a fixed number of degrees)::

    if sign(c) == sign(theta) or |c_deg| <= eps_deg:  f = 1 - |c_norm|
    else:                                             f = -|c_norm|

``sign(0)`` is its own sign: at theta == 0 exactly (it occurs in real data) a
correction beyond the tolerance has a different sign from theta, so its
feedback is negative; a correction of 0 always gives f = 1.

The tolerance is compared with the raw correction in degrees, as the authors'
code does and as the paper intends ("up to 5 degrees of tolerance").

Feedback is derived data: the result carries the parameters and the normalizer
actually used, so a dataset snapshot can freeze them and recompute later.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from backseat.fields import setting

DEFAULT_THETA_MAX_DEG = 50.0
"""The paper's maximum steering angle: theta = 1 is 50 degrees."""
DEFAULT_DEVICE_RANGE_DEG = 22.0
"""The angle a full gamepad / wheel deflection means (the authors' wheel range)."""
AUTHORS_NORMALIZER_DEG = 22.0
"""The authors' code divides corrections by a fixed 22 degrees."""
AUTHORS_OVER_RANGE_FEEDBACK = -0.5
"""...and gives corrections of 22 degrees or more this feedback."""

AUTHORS_VARIANT: dict[str, Any] = {
    "normalize": AUTHORS_NORMALIZER_DEG,
    "over_range_feedback": AUTHORS_OVER_RANGE_FEEDBACK,
}
"""``compute_feedback(theta, c, **AUTHORS_VARIANT)`` reproduces the authors' code."""

FEEDBACK_VERSION = 1
"""Bump when the feedback procedure changes, so stored feedback can be recomputed."""


Normalize = Literal["max", "authors"] | float


@dataclass(frozen=True)
class FeedbackParams:
    """How feedback is computed from corrections: declared once here, read by
    :func:`compute_feedback`'s defaults, the CLI and the API's feedback settings."""

    eps_deg: float = setting(5.0, help="tolerance in degrees", ge=0)
    normalize: Normalize = setting(
        "max",
        help="'max' (largest |c| in the scope), 'authors' (fixed 22°) or degrees",
        gt=0,  # a number of degrees
    )
    scope: Literal["dataset", "drive", "annotator"] = setting(
        "dataset", help="what 'max' normalizes over: the whole data set, each drive or each annotator"
    )
    aggregate: Literal["mean", "median"] = setting(
        "mean", help="how the corrections of several annotators of a frame are combined"
    )

    @staticmethod
    def parse_normalize(text: str) -> Normalize:
        """A command line's ``--normalize``: 'max', 'authors' or a number of degrees."""
        if text in ("max", "authors"):
            return text  # type: ignore[return-value]
        try:
            return float(text)
        except ValueError:
            raise FeedbackError(f"normalize={text!r}: expected 'max', 'authors' or degrees") from None


DEFAULT_FEEDBACK = FeedbackParams()


class FeedbackError(ValueError):
    """Bad input to the feedback computation; the message names the row and field."""


class FeedbackArray(np.ndarray):
    """A float32 array of feedback values that also carries how it was computed.

    ``params``: the parameters (eps_deg, normalize, over_range_feedback, version).
    ``normalizer_deg``: the normalizer in degrees actually used, per group
    (key ``"*"`` when there was one group).
    """

    params: dict[str, Any]
    normalizer_deg: dict[str, float]

    def __new__(
        cls, values: np.ndarray, params: dict[str, Any], normalizer_deg: dict[str, float]
    ) -> FeedbackArray:
        obj = np.asarray(values, dtype=np.float32).view(cls)
        obj.params = params
        obj.normalizer_deg = normalizer_deg
        return obj

    def __array_finalize__(self, obj: Any) -> None:
        if obj is None:
            return
        self.params = getattr(obj, "params", {})
        self.normalizer_deg = getattr(obj, "normalizer_deg", {})

    def describe(self) -> dict[str, Any]:
        """JSON-serializable description: parameters + normalizers (no values)."""
        return {**self.params, "normalizer_deg": dict(self.normalizer_deg)}


def _as_1d(name: str, values: Any, *, allow_nan: bool = False) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise FeedbackError(f"{name}: expected a 1-D array, got shape {arr.shape}")
    if not allow_nan:
        bad = ~np.isfinite(arr)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise FeedbackError(f"row {i}: field {name!r} is {float(arr[i])}; expected a finite number")
    return arr


def compute_feedback(
    theta: Any,
    correction_deg: Any,
    *,
    eps_deg: float = DEFAULT_FEEDBACK.eps_deg,
    normalize: Normalize = DEFAULT_FEEDBACK.normalize,
    groups: Sequence[Any] | np.ndarray | None = None,
    over_range_feedback: float | None = None,
) -> FeedbackArray:
    """Backseat Driver feedback per frame.

    theta: (N,) demonstrated steering, normalized to [-1, 1].
    correction_deg: (N,) corrections in degrees (see :func:`axis_to_degrees`).
    eps_deg: tolerance in degrees; corrections this small count as agreement.
    normalize: ``"max"`` divides by the largest |c| in each group (all-zero
        corrections give f = 1); a number divides by that many degrees, clipping
        |c_norm| at 1; ``"authors"`` is the authors' fixed 22 degrees with f = -0.5
        for corrections of 22 degrees or more.
    groups: one label per frame (a drive or annotator id) to normalize per group;
        default one group, the whole input.
    over_range_feedback: with a fixed normalizer, the feedback given to
        corrections of at least that many degrees (None: clip and apply the rule).
    """
    th = _as_1d("theta", theta)
    c = _as_1d("correction_deg", correction_deg)
    if len(th) != len(c):
        raise FeedbackError(f"theta has {len(th)} rows but correction_deg has {len(c)}")
    out_of_range = np.abs(th) > 1.0
    if out_of_range.any():
        i = int(np.flatnonzero(out_of_range)[0])
        raise FeedbackError(
            f"row {i}: theta={float(th[i])} is outside [-1, 1]; normalize steering by theta_max_deg first"
        )
    if not (np.isfinite(eps_deg) and eps_deg >= 0):
        raise FeedbackError(f"eps_deg={eps_deg!r}: expected a number >= 0")
    if normalize == "authors":
        normalize = AUTHORS_NORMALIZER_DEG
        if over_range_feedback is None:
            over_range_feedback = AUTHORS_OVER_RANGE_FEEDBACK
    if isinstance(normalize, str):
        if normalize != "max":
            raise FeedbackError(f"normalize={normalize!r}: expected 'max', 'authors' or degrees")
    else:
        normalize = float(normalize)
        if not (np.isfinite(normalize) and normalize > 0):
            raise FeedbackError(f"normalize={normalize!r}: a fixed normalizer must be > 0 degrees")
    if over_range_feedback is not None and normalize == "max":
        raise FeedbackError("over_range_feedback needs a fixed normalizer in degrees")

    if groups is None:
        keys = np.zeros(len(c), dtype=np.int64)
        names = ["*"]
    else:
        garr = np.asarray(groups)
        if garr.shape != (len(c),):
            raise FeedbackError(f"groups has shape {garr.shape}, expected ({len(c)},): one label per row")
        uniq, keys = np.unique(garr, return_inverse=True)
        names = [str(u) for u in uniq]

    absc = np.abs(c)
    denom = np.empty(len(c), dtype=np.float64)
    normalizers: dict[str, float] = {}
    for k, name in enumerate(names):
        sel = keys == k
        fixed = normalize != "max"
        m = float(normalize) if fixed else (float(absc[sel].max()) if sel.any() else 0.0)
        normalizers[name] = m
        # all-zero corrections: any positive denominator gives c_norm = 0, f = 1
        denom[sel] = m if m > 0 else 1.0
    cn = np.minimum(absc / denom, 1.0)

    agree = (np.sign(c) == np.sign(th)) | (absc <= eps_deg)
    f = np.where(agree, 1.0 - cn, -cn)
    if over_range_feedback is not None:
        f = np.where(absc >= denom, float(over_range_feedback), f)

    params = {
        "eps_deg": float(eps_deg),
        "normalize": normalize,
        "over_range_feedback": over_range_feedback,
        "grouped": groups is not None,
        "version": FEEDBACK_VERSION,
    }
    return FeedbackArray(f, params, normalizers)


def shape_feedback(f: Any, *, threshold: bool = False, alpha: float = 1.0) -> np.ndarray:
    """The paper's feedback shaping, in its order: threshold (f := sign f), then
    alpha (f := max(f, alpha * f)). threshold=True, alpha=0 is behavioral cloning."""
    out = np.asarray(f, dtype=np.float32)
    if threshold:
        out = np.sign(out)
    return np.maximum(out, np.float32(alpha) * out)


def axis_to_degrees(axis: Any, range_deg: float = DEFAULT_DEVICE_RANGE_DEG) -> np.ndarray:
    """A gamepad / wheel axis in [-1, 1] to a correction in degrees."""
    a = np.asarray(axis, dtype=np.float64)
    if np.any(~np.isfinite(a)) or np.any(np.abs(a) > 1.0):
        i = int(np.flatnonzero(~np.isfinite(a.ravel()) | (np.abs(a.ravel()) > 1.0))[0])
        raise FeedbackError(f"row {i}: axis={float(a.ravel()[i])} is outside [-1, 1]")
    return a * float(range_deg)


def aggregate_corrections(corrections: Any, how: Literal["mean", "median"] = "mean") -> np.ndarray:
    """Combine several annotators' corrections of the same frames.

    corrections: (A, N) degrees, one row per annotator; NaN = that annotator did
    not label the frame. Frames nobody labeled stay NaN.
    """
    arr = np.asarray(corrections, dtype=np.float64)
    if arr.ndim != 2:
        raise FeedbackError(f"corrections: expected (annotators, frames), got shape {arr.shape}")
    if how not in ("mean", "median"):
        raise FeedbackError(f"how={how!r}: expected 'mean' or 'median'")
    if np.isinf(arr).any():
        a, i = (int(v[0]) for v in np.nonzero(np.isinf(arr)))
        raise FeedbackError(f"annotator {a}, row {i}: correction is infinite")
    labeled = ~np.isnan(arr)
    out = np.full(arr.shape[1], np.nan)
    any_lab = labeled.any(axis=0)
    if any_lab.any():
        sub = arr[:, any_lab]
        out[any_lab] = np.nanmean(sub, axis=0) if how == "mean" else np.nanmedian(sub, axis=0)
    return out


def disagreement(
    corrections: Any,
    *,
    theta: Any = None,
    eps_deg: float = DEFAULT_FEEDBACK.eps_deg,
    normalize: Normalize = DEFAULT_FEEDBACK.normalize,
) -> dict[str, Any]:
    """How much annotators of the same frames disagree.

    Returns ``per_frame_std_deg`` (N,), and the scalars ``mean_std_deg``,
    ``mean_abs_diff_deg`` (mean over annotator pairs), ``pearson_r`` (mean over
    pairs), ``pearson_r_outside_eps`` (only frames where some annotator is beyond
    eps), ``direction_agreement`` (share of frames where some annotator is beyond
    eps on which all annotators beyond eps push the same way) and, with theta,
    ``feedback_sign_agreement`` (share of frames whose feedback sign, computed per
    annotator, is the same for all).
    """
    arr = np.asarray(corrections, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[0] < 2:
        raise FeedbackError(f"corrections: expected (>=2 annotators, frames), got shape {arr.shape}")
    both = ~np.isnan(arr).any(axis=0)
    a = arr[:, both]
    n_ann = a.shape[0]

    def _r(x: np.ndarray, y: np.ndarray) -> float:
        if len(x) < 2 or x.std() == 0 or y.std() == 0:
            return float("nan")
        return float(np.corrcoef(x, y)[0, 1])

    outside = (np.abs(a) > eps_deg).any(axis=0)
    diffs, rs, rs_out = [], [], []
    for i in range(n_ann):
        for j in range(i + 1, n_ann):
            diffs.append(float(np.abs(a[i] - a[j]).mean()) if a.shape[1] else float("nan"))
            rs.append(_r(a[i], a[j]))
            rs_out.append(_r(a[i][outside], a[j][outside]))
    beyond = np.abs(a) > eps_deg
    signs = np.where(beyond, np.sign(a), 0.0)
    same_dir = np.asarray(~((signs > 0).any(axis=0) & (signs < 0).any(axis=0)), dtype=bool)
    per_frame_std = np.full(arr.shape[1], np.nan)
    per_frame_std[both] = a.std(axis=0)
    report: dict[str, Any] = {
        "n_frames": int(both.sum()),
        "n_annotators": n_ann,
        "per_frame_std_deg": per_frame_std,
        "mean_std_deg": float(a.std(axis=0).mean()) if a.shape[1] else float("nan"),
        "mean_abs_diff_deg": float(np.nanmean(diffs)),
        "pearson_r": float(np.nanmean(rs)) if not np.all(np.isnan(rs)) else float("nan"),
        "pearson_r_outside_eps": (
            float(np.nanmean(rs_out)) if not np.all(np.isnan(rs_out)) else float("nan")
        ),
        "direction_agreement": float(same_dir[outside].mean()) if outside.any() else 1.0,
    }
    if theta is not None:
        th = _as_1d("theta", theta)
        if len(th) != arr.shape[1]:
            raise FeedbackError(f"theta has {len(th)} rows but corrections have {arr.shape[1]}")
        fs = np.stack(
            [
                np.sign(compute_feedback(th[both], a[k], eps_deg=eps_deg, normalize=normalize))
                for k in range(n_ann)
            ]
        )
        report["feedback_sign_agreement"] = float(np.all(fs == fs[0], axis=0).mean())
    return report


def feedback_summary(f: Any) -> dict[str, float]:
    """Shares of positive / negative / zero frames and the mean feedback."""
    arr = np.asarray(f, dtype=np.float64)
    n = max(len(arr), 1)
    return {
        "n": float(len(arr)),
        "positive": float((arr > 0).sum() / n),
        "negative": float((arr < 0).sum() / n),
        "zero": float((arr == 0).sum() / n),
        "mean": float(arr.mean()) if len(arr) else float("nan"),
    }
