"""Offline evaluation metrics (backseat/offline_eval.py) on drives whose answers are known."""

from __future__ import annotations

import numpy as np
import pytest

from backseat.offline_eval import LabeledDrive, frame_table, metrics


def _drive(theta, c, f, fps=10.0, theta_max=50.0):
    n = len(theta)
    return LabeledDrive(
        np.asarray(theta, float), np.asarray(c, float), np.asarray(f, float), np.arange(n) / fps, theta_max
    )


def test_a_model_that_clones_the_recording_has_no_recorded_error_and_misses_the_corrections():
    d = _drive([0.1, 0.2, -0.1, 0.0], [0.0, 10.0, -5.0, 0.0], [1.0, -0.4, 0.8, 1.0])
    m = metrics([d.theta], [d])
    assert m["mae_recorded_deg"] == 0.0
    # against θ + c it is off by |c| on every frame: (0 + 10 + 5 + 0) / 4
    assert m["mae_target_deg"] == pytest.approx(3.75)
    assert m["rmse_target_deg"] == pytest.approx(np.sqrt((100 + 25) / 4))
    assert m["corrected_frames"] == 2 and m["toward_correction_share"] == 0.0
    assert m["smoothness_deg_s"] == pytest.approx(m["human_smoothness_deg_s"])


def test_a_model_that_follows_the_corrections_scores_on_the_target():
    theta = np.array([0.1, 0.2, -0.1, 0.0])
    c = np.array([0.0, 10.0, -5.0, 0.0])
    d = _drive(theta, c, [1.0, -0.4, 0.8, 1.0])
    pred = d.target_deg() / 50.0
    m = metrics([pred], [d])
    assert m["mae_target_deg"] == pytest.approx(0.0, abs=1e-9)
    assert m["toward_correction_share"] == 1.0
    # only frames with f > 0 count against the recording: frame 2 (-5 deg off) and frames 0, 3 (exact)
    assert m["mae_recorded_deg"] == pytest.approx(5.0 / 3)


def test_the_target_is_clipped_to_the_steering_range():
    d = _drive([0.9], [20.0], [-1.0])
    assert d.target_deg()[0] == 50.0


def test_smoothness_is_degrees_per_second():
    d = _drive([0.0, 0.0, 0.0], [0, 0, 0], [1, 1, 1], fps=2.0)
    m = metrics([np.array([0.0, 0.1, 0.0])], [d])  # 5 deg up and back in 1 s
    assert m["smoothness_deg_s"] == pytest.approx(10.0)
    assert m["human_smoothness_deg_s"] == 0.0


def test_frame_table_is_in_degrees():
    d = _drive([0.1, -0.2], [2.0, 0.0], [0.9, 1.0])
    tab = frame_table(np.array([0.12, -0.2]), d)
    assert tab["predicted_deg"] == [6.0, -10.0]
    assert tab["recorded_deg"] == [5.0, -10.0]
    assert tab["target_deg"] == [7.0, -10.0]


def test_mismatched_lengths_are_refused_with_the_counts():
    d = _drive([0.1, 0.2], [0, 0], [1, 1])
    with pytest.raises(ValueError, match="3 predictions for a drive of 2 frames"):
        metrics([np.zeros(3)], [d])
    with pytest.raises(ValueError, match="one row per frame"):
        LabeledDrive(np.zeros(2), np.zeros(3), np.zeros(2), np.zeros(2), 50.0)
