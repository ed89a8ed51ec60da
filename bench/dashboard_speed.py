"""Latency of the team dashboard's aggregate endpoints on a big project.

    .venv/bin/python bench/dashboard_speed.py [--db sqlite|postgresql] [--drives 50] [--batches 600]
        [--samples 30] [--extra-annotators 3] [--repeat 5] [--profile]

Builds the project the load test leaves behind (bench/load_test.py, 50 annotators x 10 min):
one telemetry-only drive of 21,600 frames per annotator, each annotator's pass of ``--batches``
batches of ``--samples`` consecutive frames, 1 s apart with a 40-minute break halfway (two
labeling sessions), every sample current; and on the first drive ``--extra-annotators`` more
annotators labeling the same frames (so the agreement has pairs to compare). Rows are
bulk-inserted with the invariants add_batch keeps (order keys, one current sample per frame,
the pass counters). Then times, through the ASGI app (TestClient, logged in as an admin),
``GET /api/projects/{id}/team``, ``GET /api/drives/{id}/agreement?max_points=240`` (a
single-annotator drive, as the load test's dashboard polls it) and
``GET /api/drives/{id}/agreement`` of the shared drive, and the snapshot form's preview
``GET /api/projects/{id}/feedback-histogram`` over the whole project: median, min and max over ``--repeat``
calls after one warm-up. SQLite in a temporary folder, or a PostgreSQL database
``backseat_dash_<random>`` on 127.0.0.1:5432 created and dropped here. Appends the figures to
bench/results/dashboard_speed.txt. Targets: team < 300 ms, agreement < 500 ms.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import secrets
import tempfile
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results" / "dashboard_speed.txt"
PG_ADMIN = os.environ.get("BACKSEAT_TEST_PG", "postgresql+psycopg://postgres@127.0.0.1:5432/postgres")
FPS = 30
N_FRAMES = 21_600  # the load test's drive for 10 min at 30 samples/s
BREAK_S = 40 * 60


def _bulk(engine: Any, table: str, columns: list[str], rows: list[tuple[Any, ...]]) -> None:
    """Insert many rows fast: COPY on PostgreSQL, executemany on SQLite."""
    raw = engine.raw_connection()
    try:
        cur = raw.cursor()
        if engine.dialect.name == "postgresql":
            with cur.copy(f"COPY {table} ({', '.join(columns)}) FROM STDIN") as cp:
                for r in rows:
                    cp.write_row(r)
        else:
            marks = ", ".join("?" * len(columns))
            cur.executemany(f"INSERT INTO {table} ({', '.join(columns)}) VALUES ({marks})", rows)
        raw.commit()
    finally:
        raw.close()


def build(url: str, args: argparse.Namespace) -> dict[str, Any]:
    """Users, project, drives with frames, passes, batches and corrections (see module doc)."""
    from sqlalchemy import insert, text

    from backend.db import make_engine, session_factory
    from backend.migrate import upgrade
    from backend.models import (
        Drive,
        DriveAssignment,
        LabelBatch,
        LabelingPass,
        Project,
        ProjectMember,
        Role,
        User,
    )
    from backend.services import labels as label_service
    from backend.services import users

    upgrade(url)
    engine = make_engine(url)
    rng = np.random.default_rng(0)
    t = np.arange(N_FRAMES) / FPS
    theta = 0.3 * np.sin(t / 7.0)
    base = datetime(2025, 3, 1, 9, 0, tzinfo=UTC)
    n_labeled = args.batches * args.samples
    with session_factory(engine, write=True)() as db:
        admin = users.create_user(db, username="root", password="long password", role=Role.admin)
        project = Project(name="dashboard bench")
        db.add(project)
        db.flush()
        pid = project.id
        hashed = admin.password_hash
        # annotator k labels drive k; annotators drives..drives+extra also label drive 0
        owners = [(k, k) for k in range(args.drives)]
        owners += [(args.drives + j, 0) for j in range(args.extra_annotators)]
        user_ids = []
        for k in range(len(owners)):
            u = User(username=f"annotator{k:03d}", password_hash=hashed, role=Role.annotator)
            db.add(u)
            db.flush()
            user_ids.append(u.id)
            db.add(ProjectMember(project_id=pid, user_id=u.id, role=Role.annotator))
        drive_ids = []
        for k in range(args.drives):
            d = Drive(
                project_id=pid,
                name=f"load drive {k:03d}",
                theta_max_deg=25.0,
                fps=float(FPS),
                n_frames=N_FRAMES,
                duration_s=N_FRAMES / FPS,
            )
            db.add(d)
            db.flush()
            drive_ids.append(d.id)
        for k, d_k in owners:
            db.add(DriveAssignment(drive_id=drive_ids[d_k], user_id=user_ids[k]))
        passes = []
        for k, d_k in owners:
            lp = LabelingPass(
                drive_id=drive_ids[d_k],
                user_id=user_ids[k],
                number=1,
                device={"device": "gamepad", "range_deg": 22.0},
                range_deg=22.0,
                source="app",
                completed_at=base + timedelta(hours=2) if k % 2 == 0 else None,
                n_batches=args.batches,
                max_seq=args.batches - 1,
                labeled_frames=n_labeled,
            )
            db.add(lp)
            db.flush()
            passes.append((lp.id, drive_ids[d_k], user_ids[k]))
        db.commit()
        admin_id = admin.id
    print(f"drives, frames of {args.drives} x {N_FRAMES} ...", flush=True)
    frame_cols = ["drive_id", "index", "t", "theta", "speed", "x", "y", "yaw"]
    for d_id in drive_ids:
        rows = [(d_id, i, float(t[i]), float(theta[i]), 8.0, 0.0, 0.0, 0.0) for i in range(N_FRAMES)]
        _bulk(engine, "frames", [f'"{c}"' if c == "index" else c for c in frame_cols], rows)
    print(f"passes, batches, corrections of {len(passes)} x {args.batches} x {args.samples} ...", flush=True)
    signal = 12.0 * np.sin(np.arange(N_FRAMES) / 90.0)
    batch_id = 0
    for pass_id, d_id, u_id in passes:
        batch_rows, corr_rows = [], []
        c = np.clip(signal + rng.normal(0, 4.0, N_FRAMES), -22, 22).round(3)
        start = rng.uniform(0, 3600)
        for seq in range(args.batches):
            batch_id += 1
            at = base + timedelta(seconds=start + seq + (BREAK_S if seq >= args.batches // 2 else 0))
            batch_rows.append(
                {
                    "id": batch_id,
                    "pass_id": pass_id,
                    "client_batch_id": f"b{pass_id}-{seq}",
                    "seq": seq,
                    "n_samples": args.samples,
                    "digest": "0" * 64,
                    "received_at": at,
                }
            )
            for k in range(args.samples):
                frame = (seq * args.samples + k) % N_FRAMES
                corr_rows.append(
                    (
                        batch_id,
                        pass_id,
                        d_id,
                        u_id,
                        frame,
                        float(c[frame]),
                        (seq * args.samples + k) / FPS,
                        label_service.order_key(1, seq, k),
                        True,
                    )
                )
        with session_factory(engine, write=True)() as db:
            db.execute(insert(LabelBatch), batch_rows)
            db.commit()
        _bulk(
            engine,
            "corrections",
            [
                "batch_id",
                "pass_id",
                "drive_id",
                "user_id",
                "frame_index",
                "c_deg",
                "client_t",
                "order_key",
                "current",
            ],
            corr_rows,
        )
    with engine.connect() as conn:
        if engine.dialect.name == "postgresql":
            conn.execute(
                text("SELECT setval(pg_get_serial_sequence('label_batches', 'id'), :n)"), {"n": batch_id}
            )
            conn.commit()
    if engine.dialect.name == "postgresql":
        # what autovacuum does to a table that grew this much
        with engine.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
            conn.execute(text("VACUUM ANALYZE"))
    engine.dispose()
    return {
        "project_id": pid,
        "admin_id": admin_id,
        "drive_ids": drive_ids,
        "samples": len(passes) * n_labeled,
        "passes": len(passes),
        "batches": batch_id,
    }


def time_endpoints(url: str, tmp: Path, built: dict[str, Any], args: argparse.Namespace) -> dict[str, Any]:
    from fastapi.testclient import TestClient

    from backend.core.config import Settings
    from backend.main import create_app

    settings = Settings(env="test", data_dir=tmp / "var", database_url=url, storage_url=str(tmp / "storage"))
    app = create_app(settings)
    pid, drives = built["project_id"], built["drive_ids"]
    endpoints = {
        "team": f"/api/projects/{pid}/team",
        "agreement (1 annotator, max_points=240)": f"/api/drives/{drives[-1]}/agreement?max_points=240",
        f"agreement ({1 + args.extra_annotators} annotators, max_points=600)": (
            f"/api/drives/{drives[0]}/agreement"
        ),
        # the snapshot form's preview: feedback of every drive under the project's setting
        "feedback histogram (whole project)": f"/api/projects/{pid}/feedback-histogram",
    }
    out: dict[str, Any] = {}
    with TestClient(app, base_url="https://testserver") as c:
        r = c.post("/api/auth/login", json={"username": "root", "password": "long password"})
        assert r.status_code == 200, r.text
        for name, path in endpoints.items():
            r = c.get(path)  # warm-up (and a check)
            assert r.status_code == 200, r.text
            lat = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                r = c.get(path)
                lat.append((time.perf_counter() - t0) * 1000)
                assert r.status_code == 200
            a = np.asarray(lat)
            out[name] = {
                "median_ms": round(float(np.median(a)), 1),
                "min_ms": round(float(a.min()), 1),
                "max_ms": round(float(a.max()), 1),
                "bytes": len(r.content),
            }
            print(
                f"  {name:<42} median {out[name]['median_ms']:>8.1f} ms  "
                f"(min {out[name]['min_ms']:.1f}, max {out[name]['max_ms']:.1f}, {len(r.content):,} bytes)",
                flush=True,
            )
    if args.profile:
        profile(app, built)
    app.state.engine.dispose()
    return out


def profile(app: Any, built: dict[str, Any]) -> None:
    """cProfile the services behind the endpoints, called in this thread (the TestClient
    runs the app in another one, which cProfile does not see)."""
    from backend.db import session_factory
    from backend.models import Drive, Project
    from backend.services import agreement, progress
    from backend.services import feedback as feedback_service

    with session_factory(app.state.engine, write=False)() as db:
        project = db.get(Project, built["project_id"])
        assert project is not None
        params = feedback_service.get_setting(db, project).params
        calls = {
            "team_progress": lambda: progress.team_progress(db, project=project),
            "drive_agreement (shared drive)": lambda: agreement.drive_agreement(
                db, drive=db.get(Drive, built["drive_ids"][0]), params=params
            ),
        }
        for name, call in calls.items():
            prof = cProfile.Profile()
            prof.enable()
            call()
            prof.disable()
            print(f"--- {name}")
            pstats.Stats(prof).sort_stats("tottime").print_stats(20)


def main() -> None:
    import logging

    logging.getLogger("httpx").setLevel(logging.WARNING)
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--db", choices=["sqlite", "postgresql"], default="sqlite")
    ap.add_argument("--drives", type=int, default=50)
    ap.add_argument("--batches", type=int, default=600)
    ap.add_argument("--samples", type=int, default=30)
    ap.add_argument("--extra-annotators", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--profile", action="store_true", help="cProfile one more call of each endpoint")
    ap.add_argument(
        "--reuse",
        type=Path,
        default=None,
        help="SQLite file to build once and keep (later runs with the same file skip the build)",
    )
    ap.add_argument("--no-write", action="store_true", help="do not append to bench/results")
    args = ap.parse_args()

    from sqlalchemy import create_engine, text

    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        admin = None
        if args.db == "sqlite":
            url = f"sqlite:///{args.reuse or tmp / 'db.sqlite'}"
        else:
            name = f"backseat_dash_{secrets.token_hex(5)}"
            admin = create_engine(PG_ADMIN, isolation_level="AUTOCOMMIT")
            with admin.connect() as conn:
                conn.execute(text(f'CREATE DATABASE "{name}"'))
            url = PG_ADMIN.rsplit("/", 1)[0] + f"/{name}"
        try:
            t0 = time.perf_counter()
            saved = Path(f"{args.reuse}.json") if args.reuse else None
            if saved is not None and saved.exists():
                built = json.loads(saved.read_text())
            else:
                built = build(url, args)
                if saved is not None:
                    saved.write_text(json.dumps(built))
            print(
                f"{args.db}: {args.drives} drives, {built['passes']} passes, {built['batches']:,} batches, "
                f"{built['samples']:,} samples (built in {time.perf_counter() - t0:.0f} s)",
                flush=True,
            )
            res = time_endpoints(url, tmp, built, args)
        finally:
            if admin is not None:
                with admin.connect() as conn:
                    conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
                admin.dispose()
    if not args.no_write:
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        lines = [
            f"db={args.db} drives={args.drives} batches={args.batches} samples={args.samples} "
            f"extra_annotators={args.extra_annotators} total_samples={built['samples']} repeat={args.repeat} "
            f"({datetime.now(UTC):%Y-%m-%d %H:%M} UTC)"
        ]
        lines += [
            f"  {k}: median {v['median_ms']} ms, min {v['min_ms']} ms, max {v['max_ms']} ms"
            for k, v in res.items()
        ]
        with RESULTS.open("a") as f:
            f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
