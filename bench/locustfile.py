"""Locust users for ``bench/load_test.py`` annotators posting correction
batches and people browsing the dashboard, against a running Backseat API.

Configuration comes from the seed file that load_test.py writes (``BACKSEAT_LOAD_SEED``):
one bearer token and one assigned drive per annotator, viewer tokens for the dashboard.
On quit every annotator's acknowledged batches and every request's latency are written to
``BACKSEAT_LOAD_OUT`` so load_test.py can check the database against them.

    BACKSEAT_LOAD_SEED=seed.json BACKSEAT_LOAD_OUT=out.json \\
        locust -f bench/locustfile.py --headless -u 55 -r 10 -t 60s --host http://127.0.0.1:8000
"""

from __future__ import annotations

import itertools
import json
import os
import random
import time
import uuid
from collections import defaultdict
from pathlib import Path
from typing import Any

import gevent
from locust import between, events, task
from locust.contrib.fasthttp import FastHttpUser

SEED: dict[str, Any] = json.loads(Path(os.environ["BACKSEAT_LOAD_SEED"]).read_text())
RATE = int(SEED.get("rate", 30))  # samples per second per annotator
BATCH_S = float(SEED.get("batch_s", 1.0))
MAX_ATTEMPTS = 50
BATCH_NAME = "POST /api/passes/[id]/batches"

_slots = itertools.count()
_dash_slots = itertools.count()
LATENCIES: dict[str, list[float]] = defaultdict(list)  # request name -> ms, every attempt
FAILURES: dict[str, int] = defaultdict(int)
ERRORS: dict[str, int] = defaultdict(int)  # "name status: message" -> count
ANNOTATORS: list[dict[str, Any]] = []
T0 = time.time()


@events.request.add_listener
def _record(request_type, name, response_time, response_length, exception=None, **_kw) -> None:
    LATENCIES[name].append(float(response_time))
    if exception is not None:
        FAILURES[name] += 1
        ERRORS[f"{name}: {str(exception)[:160]}"] += 1


@events.quitting.add_listener
def _dump(environment, **_kw) -> None:
    out = os.environ.get("BACKSEAT_LOAD_OUT")
    if not out:
        return
    Path(out).write_text(
        json.dumps(
            {
                "t0": T0,
                "latencies_ms": LATENCIES,
                "failures": FAILURES,
                "errors": ERRORS,
                "annotators": ANNOTATORS,
            }
        )
    )


class Annotator(FastHttpUser):
    """Labels its own drive at RATE samples/s, one batch every BATCH_S seconds, sequential
    seq, a uuid batch id; a failed post is retried with the SAME batch id until acknowledged."""

    network_timeout = 30.0
    connection_timeout = 30.0

    def on_start(self) -> None:
        slot = next(_slots)
        me = SEED["annotators"][slot % len(SEED["annotators"])]
        self.headers = {"Authorization": f"Bearer {me['token']}"}
        self.drive_id = me["drive_id"]
        self.n_frames = me["n_frames"]
        self.rng = random.Random(slot)
        self.seq = 0
        self.pass_id = self._post_json(
            f"/api/drives/{self.drive_id}/passes",
            {"device": {"device": "gamepad", "range_deg": 22.0}},
            "POST /api/drives/[id]/passes",
            ok=(201,),
        )["id"]
        self.record: dict[str, Any] = {
            "slot": slot,
            "drive_id": self.drive_id,
            "pass_id": self.pass_id,
            "acked": [],  # [batch_id, seq, n_samples, duplicate_on_first_ack, attempts, ack_time]
            "pending": None,  # a batch being sent when the test stopped
            "gave_up": [],
        }
        ANNOTATORS.append(self.record)
        # Each browser's 1 s send timer has its own phase. Paced from when locust created them
        # (constant_pacing), the users it starts together posted together, every second: on
        # SQLite's single writer the last of a burst of 10 waited for the 9 others.
        gevent.sleep(self.rng.random() * BATCH_S)
        self.next_at = time.monotonic()

    def wait_time(self) -> float:
        """One batch every BATCH_S on this annotator's own clock (a slow answer delays it)."""
        self.next_at = max(self.next_at + BATCH_S, time.monotonic() - BATCH_S)
        return max(0.0, self.next_at - time.monotonic())

    def _post_json(self, path: str, body: dict[str, Any], name: str, ok=(200,)) -> dict[str, Any]:
        for attempt in range(MAX_ATTEMPTS):
            with self.client.post(path, json=body, headers=self.headers, name=name, catch_response=True) as r:
                if r.status_code in ok:
                    return r.json()
                r.failure(f"{r.status_code} {(r.text or '')[:120]}")
            gevent.sleep(min(0.2 * 2**attempt, 5.0))
        raise RuntimeError(f"{name} failed {MAX_ATTEMPTS} times")

    @task
    def post_batch(self) -> None:
        seq = self.seq
        start = seq * RATE
        samples = [
            {
                "frame": (start + k) % self.n_frames,
                "c_deg": round(self.rng.uniform(-20.0, 20.0), 3),
                "client_t": round((start + k) / RATE, 4),
            }
            for k in range(RATE)
        ]
        body = {"batch_id": str(uuid.uuid4()), "seq": seq, "samples": samples}
        self.record["pending"] = [body["batch_id"], seq, len(samples)]
        path = f"/api/passes/{self.pass_id}/batches"
        for attempt in range(1, MAX_ATTEMPTS + 1):
            with self.client.post(
                path, json=body, headers=self.headers, name=BATCH_NAME, catch_response=True
            ) as r:
                if r.status_code == 200:
                    res = r.json()
                    if res.get("accepted") != len(samples) or res.get("seq") != seq:
                        r.failure(f"unexpected ack {str(res)[:120]}")
                    self.record["acked"].append(
                        [
                            body["batch_id"],
                            seq,
                            len(samples),
                            bool(res.get("duplicate")),
                            attempt,
                            time.time(),
                        ]
                    )
                    self.record["pending"] = None
                    self.seq += 1
                    return
                r.failure(f"{r.status_code} {(r.text or '')[:120]}")
            gevent.sleep(min(0.2 * 2 ** (attempt - 1), 5.0))
        self.record["gave_up"].append([body["batch_id"], seq, len(samples)])
        self.record["pending"] = None
        self.seq += 1  # the server may hold it or not: load_test.py reports it either way


class DashboardBrowser(FastHttpUser):
    """Someone with the dashboard pages open: the endpoints those pages poll (team, a drive's
    agreement, jobs, models, leaderboard, the project's drives) every few seconds. The
    feedback-histogram preview is a one-off of the snapshot form: load_test.py times it once."""

    fixed_count = int(SEED.get("dashboard", 5))
    wait_time = between(2.0, 5.0)
    network_timeout = 60.0
    connection_timeout = 60.0

    def on_start(self) -> None:
        slot = next(_dash_slots)
        self.headers = {
            "Authorization": f"Bearer {SEED['dashboard_tokens'][slot % len(SEED['dashboard_tokens'])]}"
        }
        self.project_id = SEED["project_id"]
        self.rng = random.Random(1000 + slot)

    def _get(self, path: str, name: str) -> None:
        self.client.get(path, headers=self.headers, name=name)

    @task(3)
    def team(self) -> None:
        self._get(f"/api/projects/{self.project_id}/team", "GET /api/projects/[id]/team")

    @task(2)
    def jobs(self) -> None:
        self._get("/api/jobs?limit=50", "GET /api/jobs")

    @task(2)
    def models(self) -> None:
        self._get("/api/models", "GET /api/models")

    @task(2)
    def leaderboard(self) -> None:
        self._get("/api/leaderboard", "GET /api/leaderboard")

    @task(2)
    def drives(self) -> None:
        self._get(f"/api/projects/{self.project_id}/drives", "GET /api/projects/[id]/drives")

    @task(1)
    def agreement(self) -> None:
        drive = self.rng.choice(SEED["drive_ids"])
        self._get(f"/api/drives/{drive}/agreement?max_points=240", "GET /api/drives/[id]/agreement")
