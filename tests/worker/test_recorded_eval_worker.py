"""Evaluations on recorded drives (offline and replay) through a REAL Celery worker: a smoke job
trains a model and queues both; they land in the evaluation rows and on the leaderboard with
their own metrics, ranked by them."""

from __future__ import annotations

import pytest

from tests.conftest import wait_until
from tests.worker.conftest import make_snapshot
from tests.worker.test_jobs_worker import FAST, TERMINAL, api, settings, wait_status  # noqa: F401

pytestmark = pytest.mark.slow


@pytest.fixture
def broker() -> str:
    return ""  # the filesystem broker: what runs the job does not depend on the transport here


def test_offline_and_replay_evaluations_reach_the_leaderboard(api, settings, start_worker):  # noqa: F811
    snapshot_id = make_snapshot(api.app_state.engine, settings.storage_url)
    start_worker(settings, env=FAST)
    r = api.post(
        "/api/jobs",
        json={
            "preset": "smoke",
            "config": {"snapshot_id": snapshot_id},
            "evaluate": [
                {"simulator": "offline"},  # the frames the model held out
                {"simulator": "replay", "split": "all"},  # the snapshot's one drive, closed loop
            ],
        },
    )
    assert r.status_code == 201, r.text
    done = wait_status(api, r.json()["id"], timeout=300)
    assert done["status"] == "succeeded", done
    model_id = done["model_id"]
    evals = wait_until(
        lambda: (
            (items := api.get(f"/api/models/{model_id}/evaluations").json()["items"])
            and len(items) == 2
            and all(e["status"] in TERMINAL for e in items)
            and items
        ),
        timeout=300,
    )
    offline, replay = sorted(evals, key=lambda e: e["simulator"])
    assert offline["status"] == "succeeded", offline
    assert offline["track"] == f"snapshot-{snapshot_id}-validation"
    assert {"mae_target_deg", "mae_recorded_deg", "toward_correction_share"} <= set(offline["summary"])
    (drive,) = offline["trial_rows"]
    series = drive["result"]["series"]
    # the plot's data: one point per held-out frame, predicted beside recorded and target steering
    assert 0 < len(series["t"]) < 200 and len(series["predicted_deg"]) == len(series["t"])
    # and a video of those frames with the model's and the people's steering drawn on them
    video = api.get(drive["video_url"])
    assert video.status_code == 200 and video.headers["content-type"] == "video/webm"
    assert video.content[:4] == b"\x1aE\xdf\xa3"  # an EBML (WebM) header
    assert replay["status"] == "succeeded", replay
    assert replay["track"] == f"snapshot-{snapshot_id}-all"
    assert 0.0 <= replay["summary"]["autonomy_pct"]["mean"] <= 100.0
    assert replay["trial_rows"][0]["distance_m"] > 0

    board = api.get("/api/leaderboard").json()
    rows = {r["simulator"]: r for r in board["rows"] if r["model_id"] == model_id}
    assert set(rows) == {"offline", "replay"}
    assert rows["offline"]["recorded"]["mae_target_deg"] == offline["summary"]["mae_target_deg"]["mean"]
    assert rows["replay"]["recorded"]["autonomy_pct"] == replay["summary"]["autonomy_pct"]["mean"]
    assert f"offline/snapshot-{snapshot_id}-validation" in board["tracks"]
