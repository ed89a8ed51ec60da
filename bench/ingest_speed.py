"""Corrections ingest: N simulated annotators each posting 1 s batches of S samples to the
real API (uvicorn-less, in-process ASGI via TestClient threads), on SQLite or PostgreSQL.
Reports samples/s, batch latency p50/p99, and checks nothing was lost or duplicated
(every batch is also retried once).

    .venv/bin/python bench/ingest_speed.py --db sqlite --annotators 50 --seconds 10
"""

from __future__ import annotations

import argparse
import tempfile
import threading
import time
import uuid
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--db", choices=["sqlite", "postgres"], default="sqlite")
    ap.add_argument("--annotators", type=int, default=50)
    ap.add_argument("--rate", type=int, default=30, help="samples per second per annotator")
    ap.add_argument("--seconds", type=int, default=10, help="batches per annotator")
    args = ap.parse_args()
    import logging

    logging.getLogger("httpx").setLevel(logging.WARNING)

    from fastapi.testclient import TestClient
    from sqlalchemy import create_engine, func, select, text

    from backend.core.config import Settings
    from backend.db import session_factory
    from backend.main import create_app
    from backend.migrate import upgrade
    from backend.models import Correction, Role
    from backend.services import users
    from backseat.drive import Drive

    tmp = Path(tempfile.mkdtemp())
    if args.db == "sqlite":
        url = f"sqlite:///{tmp / 'bench.sqlite'}"
    else:
        name = f"bench_{uuid.uuid4().hex[:8]}"
        admin = create_engine(
            "postgresql+psycopg://postgres@127.0.0.1:5432/postgres", isolation_level="AUTOCOMMIT"
        )
        with admin.connect() as c:
            c.execute(text(f"CREATE DATABASE {name}"))
        url = f"postgresql+psycopg://postgres@127.0.0.1:5432/{name}"
    upgrade(url)
    app = create_app(
        Settings(env="test", data_dir=tmp / "var", database_url=url, storage_url=str(tmp / "st"))
    )
    n_frames = args.seconds * args.rate
    with session_factory(app.state.engine, write=True)() as db:
        users.create_user(db, username="root", password="correct horse", role=Role.admin)
        for a in range(args.annotators):
            users.create_user(db, username=f"a{a}", password="correct horse", role=Role.annotator)
        db.commit()

    def client(name: str) -> TestClient:
        c = TestClient(app, base_url="https://testserver")
        c.post("/api/auth/login", json={"username": name, "password": "correct horse"})
        c.headers["X-CSRF-Token"] = c.cookies["backseat_csrf"]
        return c

    root = client("root")
    pid = root.post("/api/projects", json={"name": "bench"}).json()["id"]
    rng = np.random.default_rng(0)
    d = Drive(
        theta=np.zeros(n_frames),
        t=np.arange(n_frames) / 30,
        speed=np.zeros(n_frames),
        pose=np.zeros((n_frames, 3)),
    )
    d.save(tmp / "drive")
    import io
    import zipfile

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for p in (tmp / "drive").rglob("*"):
            if p.is_file():
                zf.write(p, p.relative_to(tmp / "drive").as_posix())
    did = root.post(
        f"/api/projects/{pid}/drives",
        data={"format": "backseat"},
        files=[("file", ("d.zip", buf.getvalue()))],
    ).json()["id"]
    clients, passes = [], []
    for a in range(args.annotators):
        c = client(f"a{a}")
        uid = c.get("/api/auth/me").json()["id"]
        root.put(f"/api/projects/{pid}/members", json={"user_id": uid, "role": "annotator"})
        root.post(f"/api/drives/{did}/assignments", json={"user_id": uid})
        passes.append(c.post(f"/api/drives/{did}/passes", json={}).json()["id"])
        clients.append(c)

    lat: list[float] = []
    errors: list[str] = []
    lock = threading.Lock()

    def annotator(k: int) -> None:
        c, pass_id = clients[k], passes[k]
        for s in range(args.seconds):
            t_next = time.perf_counter() + 1.0
            frames = range(s * args.rate, (s + 1) * args.rate)
            body = {
                "batch_id": f"{k}-{s}",
                "seq": s,
                "samples": [
                    {"frame": f, "c_deg": float(rng.uniform(-20, 20)), "client_t": f / 30} for f in frames
                ],
            }
            for attempt in range(2):  # every batch is retried once, as after a lost response
                t0 = time.perf_counter()
                r = c.post(f"/api/passes/{pass_id}/batches", json=body)
                dt = time.perf_counter() - t0
                with lock:
                    if attempt == 0:
                        lat.append(dt)
                    if r.status_code != 200 or r.json()["duplicate"] != (attempt == 1):
                        errors.append(f"{r.status_code} {r.text[:100]}")
            time.sleep(max(0.0, t_next - time.perf_counter()))

    t0 = time.perf_counter()
    threads = [threading.Thread(target=annotator, args=(k,)) for k in range(args.annotators)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.perf_counter() - t0
    with session_factory(app.state.engine, write=False)() as db:
        stored = db.scalar(select(func.count()).select_from(Correction))
    want = args.annotators * args.seconds * args.rate
    arr = np.asarray(lat) * 1000
    print(f"db={args.db} annotators={args.annotators} rate={args.rate}/s batches={len(lat)} wall={wall:.1f}s")
    print(
        f"sustained {stored / wall:.0f} samples/s (offered {args.annotators * args.rate}/s); "
        f"batch latency p50 {np.percentile(arr, 50):.1f} ms p99 {np.percentile(arr, 99):.1f} ms"
    )
    print(
        f"stored {stored} of {want} samples (lost {want - stored}, "
        f"duplicated {max(0, stored - want)}), errors {len(errors)}"
    )
    if errors:
        print(errors[:3])


if __name__ == "__main__":
    main()
