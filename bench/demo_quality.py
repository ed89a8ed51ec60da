"""What a new user gets: `make run`'s Demo project, a snapshot with the default settings and a
training job with the default preset and its default evaluation, through the real API and a
real Celery worker (train and eval queues) on the embedded set-up (SQLite, filesystem broker,
local files). Targets: >= 120 s mean time lasted over the 8 trials; <= 5 minutes from
queueing to the leaderboard on 2 quiet CPU cores, <= 6 minutes at load average ~6 (issue #23).

    .venv/bin/python bench/demo_quality.py [--preset backseat] [--threads 0]

The worker's threads default to what `make run` gives (0: chosen by the load, see
worker/threads.py). The machine's 1-minute load average is sampled every 5 s through the run
(``load_avg_1min``: mean, min, max), since other processes share the cores.
Writes bench/results/demo_quality-<preset>.json; prints each stage as it ends.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.demo_service import demo_service  # noqa: E402
from bench.machine import ROOT, machine  # noqa: E402

TERMINAL = ("succeeded", "failed", "cancelled")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default=None, help="training preset (default: the API's default)")
    ap.add_argument("--threads", type=int, default=0, help="torch threads of the worker (0: by load)")
    ap.add_argument("--timeout-min", type=float, default=30.0)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)

    from backseat.presets import DEFAULT_PRESET

    preset = args.preset or DEFAULT_PRESET
    out = args.out or ROOT / "bench" / "results" / f"demo_quality-{preset}.json"
    doc: dict = {"when": time.strftime("%Y-%m-%d %H:%M:%S"), "machine": machine(), "preset": preset}
    stages: dict[str, float] = {}
    loads: list[float] = [os.getloadavg()[0]]
    stop = threading.Event()

    def sample_load() -> None:
        while not stop.wait(5.0):
            loads.append(os.getloadavg()[0])

    threading.Thread(target=sample_load, daemon=True).start()
    t0 = time.perf_counter()
    with demo_service(threads=args.threads) as svc:
        c, pid = svc.client, svc.project_id
        stages["seed_demo_s"] = round(svc.seed_s, 1)
        print(f"demo seeded in {stages['seed_demo_s']} s", flush=True)
        t2 = time.perf_counter()
        # the Demo is labeled by the synthetic driver, which a snapshot takes only when asked
        # (as the form does, ticking it where nobody else has labeled)
        body = {"name": "demo defaults", "labels": {"include_synthetic": True}}
        snap = c.post(f"/api/projects/{pid}/datasets", json=body)
        snap.raise_for_status()
        stages["snapshot_s"] = round(time.perf_counter() - t2, 1)
        doc["snapshot"] = {k: snap.json()[k] for k in ("id", "n_frames", "normalizer_deg")}
        print(f"snapshot {doc['snapshot']} in {stages['snapshot_s']} s", flush=True)
        body = {"preset": preset, "config": {"snapshot_id": snap.json()["id"]}, "evaluate": [{}]}
        q = time.perf_counter()
        job = c.post("/api/jobs", json=body)
        job.raise_for_status()
        jid = job.json()["id"]
        doc["job_config"] = job.json()["config"]
        timeout_s = args.timeout_min * 60
        trained = svc.wait(f"/api/jobs/{jid}", lambda j: j["status"] in TERMINAL, timeout_s)
        if trained["status"] != "succeeded":
            raise SystemExit(f"training job {trained['status']}: {trained.get('error')}")
        stages["queue_to_model_s"] = round(time.perf_counter() - q, 1)
        model = c.get(f"/api/models/{trained['model_id']}").json()
        doc["model"] = {"id": model["id"], "metrics_final": model["metrics"]["final"]}
        doc["model"]["steps"] = model["metrics"].get("steps")
        doc["model"]["best_step"] = model["metrics"].get("best_step")
        print(f"model {model['id']} after {stages['queue_to_model_s']} s: {doc['model']}", flush=True)
        evs = svc.wait(
            f"/api/models/{model['id']}/evaluations",
            lambda b: b["items"] and b["items"][0]["status"] in TERMINAL,
            timeout_s - (time.perf_counter() - q),
        )
        ev = evs["items"][0]
        if ev["status"] != "succeeded":
            raise SystemExit(f"evaluation did not succeed: {ev}")
        stages["queue_to_leaderboard_s"] = round(time.perf_counter() - q, 1)
        stages["evaluation_s"] = round(stages["queue_to_leaderboard_s"] - stages["queue_to_model_s"], 1)
        times = [t["time_lasted_s"] for t in ev["trial_rows"]]
        doc["evaluation"] = {
            "track": ev["track"],
            "trials": len(times),
            "time_lasted_s": ev["summary"]["time_lasted_s"],
            "per_trial": times,
            "reasons": [t["reason"] for t in ev["trial_rows"]],
            "longest_s": max(times),
        }
    stages["total_s"] = round(time.perf_counter() - t0, 1)
    doc["stages"] = stages
    doc["load_avg_1min_end"] = round(os.getloadavg()[0], 2)
    stop.set()
    doc["load_avg_1min"] = {
        "mean": round(sum(loads) / len(loads), 2),
        "min": round(min(loads), 2),
        "max": round(max(loads), 2),
        "samples": len(loads),
    }
    tl = doc["evaluation"]["time_lasted_s"]
    print(
        f"time lasted {tl['mean']:.1f} ± {tl['std']:.1f} s over {doc['evaluation']['trials']} trials "
        f"({doc['evaluation']['reasons']}); queue to leaderboard {stages['queue_to_leaderboard_s']} s "
        f"(training {stages['queue_to_model_s']} s, evaluation {stages['evaluation_s']} s) at load "
        f"{doc['load_avg_1min']['mean']} (1-min average, {doc['load_avg_1min']['min']}-"
        f"{doc['load_avg_1min']['max']})",
        flush=True,
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
