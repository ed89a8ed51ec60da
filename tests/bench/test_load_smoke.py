"""bench/load_test.py end to end for ~10 s with 3 annotators (PostgreSQL, Redis, uvicorn,
locust): nothing lost or duplicated and the report is written. Latency is not asserted."""

from __future__ import annotations

import json
from pathlib import Path

from tests.conftest import REDIS_HOST, REDIS_PORT, need, port_open


def test_load_smoke(tmp_path: Path) -> None:
    need(port_open("127.0.0.1", 5432), "PostgreSQL is not running on 127.0.0.1:5432")
    need(port_open(REDIS_HOST, REDIS_PORT), "Redis is not running on 127.0.0.1:6379")
    from bench.load_test import main

    r = main(
        ["--annotators", "3", "--dashboard", "1", "--minutes", str(10 / 60), "--workers", "1"]
        + ["--spawn-rate", "10", "--nice", "0", "--redis-db", "15", "--out-dir", str(tmp_path)]
    )
    v = r["verify"]
    assert v["ok"], v
    assert v["lost_samples"] == 0 and v["duplicated_samples"] == 0
    assert v["acked_samples"] >= 3 * 30 * 3, v  # each annotator got a few batches through
    assert v["stored_samples"] == v["acked_samples"] + 30 * v["in_flight_at_stop_stored"]
    out = tmp_path / "load_3x0.166667min.json"
    assert json.loads(out.read_text())["verify"]["ok"]
    assert "load_3x0.166667min" in (tmp_path / "load.md").read_text()
