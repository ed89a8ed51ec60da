"""The synthetic backseat driver's defaults are calibrated against the authors' real labels:
on the scripted swerve and lane-change drives (on the authors' track) its share of negative
feedback per drive kind is within 5 percentage points of theirs, with corrections of the same
order (bench/calibrate_labeler.py is the long version)."""

from __future__ import annotations

from bench.calibrate_labeler import CRITERION_PP, calibrate


def test_negative_share_per_drive_kind_is_within_5pp_of_the_authors(shared_data):
    result = calibrate(seconds=120.0, seed=1)
    for name, row in result["kinds"].items():
        ours, authors = row["ours"], row["authors"]
        assert ours["reason"] == "time_limit", name
        assert abs(row["negative_diff_pp"]) <= CRITERION_PP, (name, ours["negative"], authors["negative"])
        # same order of magnitude: mean |c| outside the dead zone within a factor of 2
        ratio = ours["mean_abs_c_outside_eps_deg"] / authors["mean_abs_c_outside_eps_deg"]
        assert 0.5 < ratio < 2.0, (name, ratio)
