"""Statistics for comparing two policies on the same trials."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def paired(a: Sequence[float], b: Sequence[float], n_boot: int = 4000) -> dict[str, float]:
    """Mean of a - b over paired trials, with a 95% bootstrap interval over the pairs (seeded:
    the same inputs give the same interval), and how many pairs a wins, loses and ties."""
    x = np.array(a) - np.array(b)
    rng = np.random.default_rng(0)
    boots = rng.choice(x, size=(n_boot, len(x)), replace=True).mean(axis=1)
    return {
        "mean_diff_s": float(x.mean()),
        "ci95_lo": float(np.percentile(boots, 2.5)),
        "ci95_hi": float(np.percentile(boots, 97.5)),
        "wins": int((x > 0).sum()),
        "losses": int((x < 0).sum()),
        "ties": int((x == 0).sum()),
    }


def _ranks(x: Sequence[float]) -> np.ndarray:
    """Ranks from 1, ties given their mean rank."""
    a = np.asarray(x, dtype=np.float64)
    order = np.argsort(a, kind="stable")
    ranks = np.empty(len(a))
    ranks[order] = np.arange(1, len(a) + 1)
    for v in np.unique(a):
        tied = a == v
        ranks[tied] = ranks[tied].mean()
    return ranks


def spearman(a: Sequence[float], b: Sequence[float]) -> float:
    """Spearman's rank correlation (Pearson's on the ranks, ties at their mean rank)."""
    ra, rb = _ranks(a), _ranks(b)
    if ra.std() == 0 or rb.std() == 0:
        return float("nan")
    return float(np.corrcoef(ra, rb)[0, 1])
