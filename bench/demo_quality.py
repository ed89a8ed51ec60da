"""What a new user gets: `make run`'s Demo project, a snapshot with the default settings and a
training job with the default preset and its default evaluation, through the real API and a
real Celery worker (train and eval queues) on the embedded set-up (SQLite, filesystem broker,
local files). Targets: >= 120 s mean time lasted over the 8 trials; <= 5 minutes from
queueing to the leaderboard on 2 CPU cores.

    .venv/bin/python bench/demo_quality.py [--preset backseat] [--threads 2]

Writes bench/results/demo_quality-<preset>.json; prints each stage as it ends.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import ROOT, machine  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default=None, help="training preset (default: the API's default)")
    ap.add_argument("--threads", type=int, default=2, help="torch threads of the worker")
    ap.add_argument("--timeout-min", type=float, default=30.0)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)

    import logging

    from fastapi.testclient import TestClient

    logging.getLogger("httpx").setLevel(logging.WARNING)

    from backend.core.config import Settings
    from backend.db import write_session
    from backend.main import create_app
    from backend.migrate import upgrade
    from backend.models import Role, User
    from backend.services import users
    from backend.services.setup import ensure_admin, seed_demo
    from backend.storage import Storage
    from backseat.presets import DEFAULT_PRESET

    preset = args.preset or DEFAULT_PRESET
    out = args.out or ROOT / "bench" / "results" / f"demo_quality-{preset}.json"
    doc: dict = {"when": time.strftime("%Y-%m-%d %H:%M:%S"), "machine": machine(), "preset": preset}
    stages: dict[str, float] = {}
    tmp = Path(tempfile.mkdtemp(prefix="backseat-demo-bench-"))
    s = Settings(
        env="test",
        data_dir=tmp / "var",
        database_url=f"sqlite:///{tmp / 'db.sqlite'}",
        broker_url="",
        storage_url=str(tmp / "storage"),
    )
    t0 = time.perf_counter()
    upgrade(s.database_url)
    app = create_app(s)
    with write_session(app.state.engine) as db:
        ensure_admin(db)
        user = db.query(User).filter_by(role=Role.admin).one()
        users.set_password(db, user=user, password="bench password 1")  # the printed one is random
        t1 = time.perf_counter()
        seed_demo(db, storage=Storage.from_settings(s))
    stages["seed_demo_s"] = round(time.perf_counter() - t1, 1)
    print(f"demo seeded in {stages['seed_demo_s']} s", flush=True)

    env = {
        **os.environ,
        "BACKSEAT_ENV": "test",
        "BACKSEAT_DATA_DIR": str(s.data_dir),
        "BACKSEAT_DATABASE_URL": s.database_url,
        "BACKSEAT_BROKER_URL": s.broker_url,
        "BACKSEAT_RESULT_BACKEND": s.result_backend,
        "BACKSEAT_STORAGE_URL": s.storage_url,
        "BACKSEAT_WORKER_THREADS": str(args.threads),
    }
    log = open(tmp / "worker.log", "wb")  # noqa: SIM115
    worker = subprocess.Popen(
        [sys.executable, "-m", "celery", "-A", "worker.celery_app", "worker", "-Q", "train,eval,celery"]
        + ["-c", "1", "--pool", "solo", "--loglevel", "INFO"],
        cwd=ROOT,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    try:
        with TestClient(app, base_url="https://testserver") as c:
            r = c.post("/api/auth/login", json={"username": user.username, "password": "bench password 1"})
            r.raise_for_status()
            c.headers["X-CSRF-Token"] = c.cookies["backseat_csrf"]
            pid = next(p["id"] for p in c.get("/api/projects").json()["items"] if p["name"] == "Demo")
            t2 = time.perf_counter()
            snap = c.post(f"/api/projects/{pid}/datasets", json={"name": "demo defaults"})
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
            deadline = q + args.timeout_min * 60
            trained = None
            while time.perf_counter() < deadline:
                j = c.get(f"/api/jobs/{jid}").json()
                if j["status"] in ("failed", "cancelled"):
                    raise SystemExit(f"training job {j['status']}: {j.get('error')}")
                if j["status"] == "succeeded":
                    trained = j
                    break
                time.sleep(1)
            if trained is None:
                raise SystemExit("training did not finish in time")
            stages["queue_to_model_s"] = round(time.perf_counter() - q, 1)
            model = c.get(f"/api/models/{trained['model_id']}").json()
            doc["model"] = {"id": model["id"], "metrics_final": model["metrics"]["final"]}
            doc["model"]["steps"] = model["metrics"].get("steps")
            doc["model"]["best_step"] = model["metrics"].get("best_step")
            print(f"model {model['id']} after {stages['queue_to_model_s']} s: {doc['model']}", flush=True)
            ev = None
            while time.perf_counter() < deadline:
                items = c.get(f"/api/models/{model['id']}/evaluations").json()["items"]
                if items and items[0]["status"] in ("succeeded", "failed", "cancelled"):
                    ev = items[0]
                    break
                time.sleep(1)
            if ev is None or ev["status"] != "succeeded":
                raise SystemExit(f"evaluation did not succeed: {ev}")
            stages["queue_to_leaderboard_s"] = round(time.perf_counter() - q, 1)
            times = [t["time_lasted_s"] for t in ev["trial_rows"]]
            cap = max(t.get("time_lasted_s", 0) for t in ev["trial_rows"])
            doc["evaluation"] = {
                "track": ev["track"],
                "trials": len(times),
                "time_lasted_s": ev["summary"]["time_lasted_s"],
                "per_trial": times,
                "reasons": [t["reason"] for t in ev["trial_rows"]],
                "longest_s": cap,
            }
    finally:
        os.killpg(worker.pid, signal.SIGKILL)
        worker.wait(10)
    stages["total_s"] = round(time.perf_counter() - t0, 1)
    doc["stages"] = stages
    doc["load_avg_1min_end"] = round(os.getloadavg()[0], 2)
    tl = doc["evaluation"]["time_lasted_s"]
    print(
        f"time lasted {tl['mean']:.1f} ± {tl['std']:.1f} s over {doc['evaluation']['trials']} trials "
        f"({doc['evaluation']['reasons']}); queue to leaderboard {stages['queue_to_leaderboard_s']} s",
        flush=True,
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
