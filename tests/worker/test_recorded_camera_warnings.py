"""An evaluation on recorded drives states which drives came from a camera the model never saw
(worker.recorded_evaluation.state_camera_warnings; the warnings come from the job's config,
tests/backend/test_recorded_evaluations.py::test_a_model_of_another_camera_is_evaluated_with_a_stated_warning)."""

from __future__ import annotations

from worker.recorded_evaluation import state_camera_warnings


def test_each_row_of_a_warned_drive_says_so_once_per_drive():
    rows = [
        {"drive_id": 7, "metrics": {}},
        {"drive_id": 7, "metrics": {}, "from_s": 30.0},  # replay: a second stretch of drive 7
        {"drive_id": 8, "metrics": {}},
    ]
    warned = state_camera_warnings(rows, {"7": "drive 'new car' was recorded with another camera", "9": "x"})
    assert [r.get("camera_warning") for r in rows] == [
        "drive 'new car' was recorded with another camera",
        "drive 'new car' was recorded with another camera",
        None,
    ]
    assert warned == ["drive 'new car' was recorded with another camera"]  # drive 9 was not evaluated
    assert state_camera_warnings([{"drive_id": 8, "metrics": {}}], {}) == []
