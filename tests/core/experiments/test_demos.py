"""The paper's demonstration mix, recorded and turned into training parts."""

from __future__ import annotations

import numpy as np
import pytest

from backseat.experiments.demos import PAPER_MINUTES, record_demo_mix
from backseat.experiments.parts import describe_parts, feedback_parts, minutes_of

SCALE = 0.004  # 4.8 s of optimal driving, 2.4 s of each other kind


def test_the_mix_has_the_papers_kinds_in_its_proportions_and_only_the_scripted_drives_are_labeled() -> None:
    raw = record_demo_mix(SCALE, segment_s=10.0)
    assert [r.kind for r in raw] == list(PAPER_MINUTES)  # one segment of each kind
    for r in raw:
        seconds = PAPER_MINUTES[r.kind] * 60 * SCALE
        assert len(r.drive) == pytest.approx(seconds * 20, abs=2)
        assert r.drive.frames is None and len(r.c) == len(r.drive)
        if r.kind == "optimal":
            assert not r.c.any()  # the optimal drive gets f = 1, no labels
    assert minutes_of(raw) == pytest.approx(sum(PAPER_MINUTES.values()) * SCALE, abs=0.01)
    # the swerves are corrected somewhere (the labeler answers their drift)
    assert any(np.abs(r.c).max() > 1.0 for r in raw if r.kind.startswith("swerve"))


def test_seeds_and_tracks_are_fixed_by_the_arguments() -> None:
    a = record_demo_mix(SCALE, 10.0, seed_base=7)
    b = record_demo_mix(SCALE, 10.0, seed_base=7)
    assert all(
        np.array_equal(x.drive.pose, y.drive.pose) and np.array_equal(x.c, y.c)
        for x, y in zip(a, b, strict=True)
    )
    assert [r.drive.meta["track_seed"] for r in a] == [1000 * (j + 1) for j in range(len(PAPER_MINUTES))]
    other = record_demo_mix(SCALE, 10.0, track_base=300_000)
    assert [r.drive.meta["track_seed"] for r in other] == [
        300_000 + 100 * j for j in range(len(PAPER_MINUTES))
    ]


def test_feedback_parts_are_2fps_frames_with_optimal_drives_fully_good() -> None:
    raw = record_demo_mix(SCALE, 10.0)
    parts = feedback_parts(raw)
    assert [p.kind for p in parts] == [r.kind for r in raw]
    for p, r in zip(parts, raw, strict=True):
        assert len(p.drive) == pytest.approx(r.drive.duration_s * 2, abs=1)
        assert p.drive.frames is not None and p.drive.frames.shape == (len(p.drive), 120, 160, 3)
        assert len(p.f) == len(p.c) == len(p.drive) and np.all(np.abs(p.f) <= 1.0)
        if p.kind == "optimal":
            assert np.all(p.f == 1.0)
        assert p.approved is not None and not p.approved.any()  # no drive-along: nothing approved
    described = describe_parts(parts)
    assert set(described) == set(PAPER_MINUTES)
    assert described["optimal"]["frames_2fps"] == len(parts[0].f)
