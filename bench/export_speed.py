"""Export throughput and memory, and frame-chunk latency.

    .venv/bin/python bench/export_speed.py [--sizes 20000 80000 320000] [--chunks 200]

Export: a project of labeled telemetry-only drives (20,000 frames each, one annotator) on
SQLite, streamed as CSV through the export service exactly as the API streams it; reports
rows/s (an untraced run) and the peak of Python memory allocated while streaming
(tracemalloc, a second run) per size, so a flat peak shows the export does not hold the
dataset. Chunks: GET /api/drives/{id}/chunks/{k}
of a drive with frames, through the ASGI app, p50/p95 latency. Target: >= 50,000
CSV rows/s with memory flat as the dataset grows.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import tracemalloc
from pathlib import Path
from typing import Any

import numpy as np

DRIVE_FRAMES = 20_000


def _project(tmp: Path, n_frames: int):  # type: ignore[no-untyped-def]
    from backend.core.config import Settings
    from backend.db import make_engine, session_factory
    from backend.importers import ImportOptions
    from backend.migrate import upgrade
    from backend.models import Project, Role
    from backend.services import drives as drive_service
    from backend.services import labels as label_service
    from backend.services import users
    from backend.storage import Storage
    from backseat.drive import Drive

    settings = Settings(
        env="test",
        data_dir=tmp / "var",
        database_url=f"sqlite:///{tmp / 'db.sqlite'}",
        storage_url=str(tmp / "storage"),
    )
    upgrade(settings.database_url)
    engine = make_engine(settings.database_url)
    storage = Storage.from_settings(settings)
    rng = np.random.default_rng(0)
    with session_factory(engine, write=True)() as db:
        project = Project(name="bench")
        db.add(project)
        ann = users.create_user(db, username="ann", password="long password", role=Role.annotator)
        db.flush()
        left = n_frames
        k = 0
        while left > 0:
            n = min(DRIVE_FRAMES, left)
            src = tmp / f"src{k}"
            Drive(
                theta=rng.uniform(-0.5, 0.5, n),
                t=np.arange(n) / 20.0,
                speed=np.full(n, 8.0),
                pose=np.zeros((n, 3)),
                meta={"name": f"d{k}"},
            ).save(src)
            d = drive_service.ingest(db, storage, project=project, source=src, options=ImportOptions())
            label_service.import_labels(db, drive=d, user=ann, corrections_deg=rng.uniform(-15, 15, n))
            db.commit()
            left -= n
            k += 1
    return settings, engine, storage


def bench_export(sizes: list[int]) -> list[dict[str, float]]:
    from sqlalchemy import select

    import backseat.datasets  # noqa: F401 (import torch once, outside the timed export)
    from backend.db import session_factory
    from backend.models import Drive, Project
    from backend.services import export as export_service
    from backend.services import feedback as feedback_service

    out = []
    for size in sizes:
        with tempfile.TemporaryDirectory() as tmp:
            _settings, engine, storage = _project(Path(tmp), size)

            def run(trace: bool, engine: Any = engine, storage: Any = storage) -> tuple[float, int, int, int]:
                with session_factory(engine, write=False)() as db:
                    project = db.scalar(select(Project))
                    drives = list(db.scalars(select(Drive).order_by(Drive.id)))
                    params = feedback_service.get_setting(db, project).params
                    if trace:
                        tracemalloc.start()
                    t0 = time.perf_counter()
                    nbytes, lines = 0, 0
                    for part in export_service.export(
                        db,
                        storage,
                        fmt="csv",
                        drives=drives,
                        params=params,
                        snapshot=None,
                        split=None,
                        flip=False,
                    ):
                        nbytes += len(part)
                        lines += part.count(b"\n")
                    dt = time.perf_counter() - t0
                    peak = 0
                    if trace:
                        peak = tracemalloc.get_traced_memory()[1]
                        tracemalloc.stop()
                return dt, nbytes, lines, peak

            # timed without tracemalloc (it slows Python down severalfold), then traced for memory
            dt, nbytes, lines, _ = run(trace=False)
            peak = run(trace=True)[3]
            engine.dispose()
            rows = lines - 1
            out.append(
                {
                    "frames": size,
                    "rows": rows,
                    "seconds": round(dt, 3),
                    "rows_per_s": round(rows / dt),
                    "mb": round(nbytes / 1e6, 2),
                    "peak_python_mb": round(peak / 1e6, 1),
                }
            )
            print(
                f"export csv {size:>8} frames: {rows / dt:>9,.0f} rows/s  ({dt:.2f} s, "
                f"peak Python memory {peak / 1e6:.1f} MB)",
                flush=True,
            )
    return out


def bench_chunks(requests: int) -> dict[str, float]:
    from fastapi.testclient import TestClient

    from backend.db import write_session
    from backend.main import create_app
    from backend.models import Role
    from backend.services import users
    from backseat.drive import Drive

    with tempfile.TemporaryDirectory() as tmp:
        tmpp = Path(tmp)
        settings, engine, _storage = _project(tmpp, 10)
        engine.dispose()
        app = create_app(settings)
        with write_session(app.state.engine) as db:
            users.create_user(db, username="root", password="long password", role=Role.admin)
        rng = np.random.default_rng(1)
        n = 640
        frames = np.repeat(rng.integers(0, 256, (1, 120, 160, 3), dtype=np.uint8), n, axis=0)
        Drive(
            theta=np.zeros(n),
            t=np.arange(n) / 20.0,
            speed=np.ones(n),
            pose=np.zeros((n, 3)),
            frames=frames,
            meta={"name": "frames"},
        ).save(tmpp / "frames")
        import zipfile

        zpath = tmpp / "frames.zip"
        with zipfile.ZipFile(zpath, "w") as zf:
            for p in sorted((tmpp / "frames").rglob("*")):
                if p.is_file():
                    zf.write(p, p.relative_to(tmpp / "frames").as_posix())
        with TestClient(app, base_url="https://testserver") as c:
            c.post("/api/auth/login", json={"username": "root", "password": "long password"})
            c.headers["X-CSRF-Token"] = c.cookies["backseat_csrf"]
            pid = c.get("/api/projects").json()["items"][0]["id"]
            r = c.post(
                f"/api/projects/{pid}/drives",
                files=[("file", ("f.zip", zpath.read_bytes()))],
                data={"format": "backseat"},
            )
            did = r.json()["id"]
            n_chunks = len(c.get(f"/api/drives/{did}/chunks").json()["chunks"])
            lat = []
            for i in range(requests):
                t0 = time.perf_counter()
                resp = c.get(f"/api/drives/{did}/chunks/{i % n_chunks}")
                lat.append((time.perf_counter() - t0) * 1000)
                assert resp.status_code == 200
        app.state.engine.dispose()
    a = np.asarray(lat)
    res = {
        "requests": requests,
        "chunk_frames": 32,
        "p50_ms": round(float(np.percentile(a, 50)), 2),
        "p95_ms": round(float(np.percentile(a, 95)), 2),
        "max_ms": round(float(a.max()), 2),
    }
    print(
        f"frame chunks: p50 {res['p50_ms']} ms, p95 {res['p95_ms']} ms over {requests} requests "
        f"(32 frames of 160x120 JPEG each, in-process ASGI)",
        flush=True,
    )
    return res


def main() -> None:
    import json
    import logging

    logging.getLogger("httpx").setLevel(logging.WARNING)
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[20_000, 80_000, 320_000])
    ap.add_argument("--chunks", type=int, default=200)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    result = {"export_csv": bench_export(args.sizes), "chunks": bench_chunks(args.chunks)}
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
