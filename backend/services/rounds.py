"""Rounds of a project: round 0 = demonstrations and imports; round k = rollouts of a model
trained on rounds < k (worker/rollouts.py tags them), sent to labeling. A drive's round is
read here and nowhere else."""

from __future__ import annotations

from typing import Any

ROUND_KEY = "round"
"""The drive meta field that holds a rollout's round."""


def drive_round(meta: dict[str, Any] | None) -> int:
    value = (meta or {}).get(ROUND_KEY, 0)
    return value if isinstance(value, int) and not isinstance(value, bool) and value >= 0 else 0


MAX_DRIVE_ALONG_MINUTES = 30.0
"""A live round's drive-along task asks for at most this many minutes of one annotator."""
