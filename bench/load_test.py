"""Load test of the production set-up on this machine with locust.

Creates a fresh PostgreSQL database ``backseat_load_<random>`` on 127.0.0.1:5432, uses
Redis db 12 as the broker, storage in a temporary folder, runs ``backseat db upgrade``,
seeds a project with one telemetry-only drive per annotator (the core format, imported
through the backend's drive service), users, bearer tokens and assignments, starts
``uvicorn --workers N`` and runs ``bench/locustfile.py`` headless: A annotators posting
30 corrections/s in 1 s batches (retrying with the same batch id) plus 5 dashboard
browsers. Afterwards it checks the database against what the clients were acknowledged
(every acknowledged batch stored exactly once, per-pass sample counts equal), and writes
``bench/results/load_<A>x<D>min.json`` and a section of ``bench/results/load.md``.
Everything it created is dropped/flushed/removed at the end.

    .venv/bin/python bench/load_test.py --annotators 50 --minutes 10
    .venv/bin/python bench/load_test.py --annotators 200 --minutes 3 --workers 3
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
PG_ADMIN = os.environ.get("BACKSEAT_TEST_PG", "postgresql+psycopg://postgres@127.0.0.1:5432/postgres")
BATCH_NAME = "POST /api/passes/[id]/batches"
DB_NAMES = {"postgresql": "PostgreSQL", "sqlite": "SQLite"}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def pct(values: list[float], q: float) -> float | None:
    if not values:
        return None
    import numpy as np

    return round(float(np.percentile(np.asarray(values), q)), 1)


def seed(env: dict[str, str], tmp: Path, args: argparse.Namespace) -> dict[str, Any]:
    """Project, one drive per annotator, users, tokens, assignments: through the services."""
    import numpy as np

    from backend.core.config import Settings
    from backend.db import make_engine, session_factory
    from backend.importers import ImportOptions
    from backend.models import DriveAssignment, Project, ProjectMember, Role, User
    from backend.services import drives as drive_service
    from backend.services import users
    from backend.storage import Storage
    from backseat.drive import Drive

    settings = Settings(
        **{k[len("BACKSEAT_") :].lower(): v for k, v in env.items() if k.startswith("BACKSEAT_")}
    )
    n_frames = int(math.ceil(args.minutes * 60 * args.rate * 1.1)) + 60 * args.rate
    t = np.arange(n_frames) / args.rate
    src = tmp / "drive-src"
    Drive(
        theta=0.3 * np.sin(t / 7.0),
        t=t,
        speed=np.full(n_frames, 8.0),
        pose=np.zeros((n_frames, 3)),
    ).save(src)
    engine = make_engine(settings.database_url)
    storage = Storage.from_settings(settings)
    out: dict[str, Any] = {"rate": args.rate, "batch_s": 1.0, "dashboard": args.dashboard}
    with session_factory(engine, write=True)() as db:
        admin = users.create_user(db, username="load-admin", password=secrets.token_hex(8), role=Role.admin)
        project = Project(name="load test")
        db.add(project)
        db.flush()
        hashed = admin.password_hash  # one argon2 hash for all: nobody logs in with a password
        annotators, drive_ids = [], []
        for a in range(args.annotators):
            u = User(username=f"annotator{a:03d}", password_hash=hashed, role=Role.annotator)
            db.add(u)
            db.flush()
            db.add(ProjectMember(project_id=project.id, user_id=u.id, role=Role.annotator))
            drive = drive_service.ingest(
                db,
                storage,
                project=project,
                source=src,
                options=ImportOptions(format="backseat", name=f"load drive {a:03d}"),
            )
            db.add(DriveAssignment(drive_id=drive.id, user_id=u.id))
            token, _ = users.create_api_token(db, user=u, name="load", expires_in_days=1)
            annotators.append({"user_id": u.id, "token": token, "drive_id": drive.id, "n_frames": n_frames})
            drive_ids.append(drive.id)
            if a % 20 == 19:
                db.commit()
        dash = []
        for k in range(args.dashboard):
            u = User(username=f"viewer{k}", password_hash=hashed, role=Role.viewer)
            db.add(u)
            db.flush()
            db.add(ProjectMember(project_id=project.id, user_id=u.id, role=Role.viewer))
            dash.append(users.create_api_token(db, user=u, name="load", expires_in_days=1)[0])
        db.commit()
        out.update(project_id=project.id, annotators=annotators, drive_ids=drive_ids, dashboard_tokens=dash)
    engine.dispose()
    return out


class Monitor(threading.Thread):
    """Every few seconds: load average, CPU of the API workers, of this database's
    PostgreSQL backends and of locust, and what the backends are waiting on."""

    def __init__(self, api_pid: int, db_url: str | None, dbname: str, period: float = 5.0) -> None:
        super().__init__(daemon=True)
        import psutil

        self.psutil = psutil
        self.api = psutil.Process(api_pid)
        self.db_url, self.dbname, self.period = db_url, dbname, period
        self.locust_pid: int | None = None
        self.samples: list[dict[str, Any]] = []
        self.stop = threading.Event()
        self._procs: dict[int, Any] = {}

    def _cpu(self, pids: list[int]) -> float:
        total = 0.0
        for pid in pids:
            p = self._procs.get(pid)
            try:
                if p is None:
                    p = self._procs[pid] = self.psutil.Process(pid)
                    p.cpu_percent(None)
                    continue
                total += p.cpu_percent(None)
            except self.psutil.Error:
                self._procs.pop(pid, None)
        return round(total, 1)

    def run(self) -> None:
        from sqlalchemy import create_engine, text

        # PostgreSQL's backends are watched too; SQLite runs inside the API workers.
        eng = create_engine(self.db_url, pool_size=1, max_overflow=0) if self.db_url else None
        self.psutil.cpu_percent(None)
        self.psutil.cpu_times_percent(None)
        while not self.stop.wait(self.period):
            try:
                workers = [c.pid for c in self.api.children(recursive=True)]
                rows: list[Any] = []
                if eng is not None:
                    with eng.connect() as c:
                        rows = list(
                            c.execute(
                                text(
                                    "SELECT pid, state, coalesce(wait_event_type, '') FROM pg_stat_activity "
                                    "WHERE datname = :d AND pid <> pg_backend_pid()"
                                ),
                                {"d": self.dbname},
                            ).all()
                        )
                waits: dict[str, int] = {}
                for _pid, state, wait in rows:
                    if state == "active":
                        waits[wait or "cpu"] = waits.get(wait or "cpu", 0) + 1
                self.samples.append(
                    {
                        "t": time.time(),
                        "loadavg": [round(x, 2) for x in os.getloadavg()],
                        "system_cpu_pct": self.psutil.cpu_percent(None),
                        # CPU the hypervisor gave to other machines: on a shared VM it halves ours
                        "steal_pct": getattr(self.psutil.cpu_times_percent(None), "steal", None),
                        "api_cpu_pct": self._cpu([self.api.pid, *workers]),
                        "pg_cpu_pct": self._cpu([r[0] for r in rows]) if eng is not None else None,
                        "pg_connections": len(rows),
                        "pg_active_by_wait": waits,
                        "locust_cpu_pct": self._cpu([self.locust_pid]) if self.locust_pid else None,
                    }
                )
            except Exception as e:  # noqa: BLE001 - monitoring must never end the test
                self.samples.append({"t": time.time(), "error": str(e)[:200]})
        if eng is not None:
            eng.dispose()


def verify(db_url: str, client: dict[str, Any]) -> dict[str, Any]:
    """Compare what the database holds with what the clients were acknowledged."""
    from sqlalchemy import create_engine, text

    eng = create_engine(db_url)
    with eng.connect() as c:
        batches = c.execute(
            text(
                "SELECT b.pass_id, b.client_batch_id, b.seq, b.n_samples, count(c.id) "
                "FROM label_batches b LEFT JOIN corrections c ON c.batch_id = b.id "
                "GROUP BY b.id, b.pass_id, b.client_batch_id, b.seq, b.n_samples"
            )
        ).all()
        per_pass = dict(c.execute(text("SELECT pass_id, count(*) FROM corrections GROUP BY pass_id")).all())
        current_dupes = c.scalar(
            text(
                "SELECT count(*) FROM (SELECT drive_id, user_id, frame_index FROM corrections "
                "WHERE current GROUP BY drive_id, user_id, frame_index HAVING count(*) > 1) x"
            )
        )
    eng.dispose()
    stored: dict[tuple[int, str], tuple[int, int, int]] = {(p, b): (s, n, k) for p, b, s, n, k in batches}
    lost_batches = lost_samples = dup_samples = acked_batches = acked_samples = 0
    in_flight_stored = in_flight_missing = gave_up = 0
    bad_passes = []
    for a in client["annotators"]:
        p = a["pass_id"]
        want = 0
        for batch_id, seq, n, *_ in a["acked"]:
            acked_batches += 1
            acked_samples += n
            want += n
            got = stored.get((p, batch_id))
            if got is None:
                lost_batches += 1
                lost_samples += n
                continue
            s, n_stored, rows = got
            if rows < n:
                lost_samples += n - rows
            elif rows > n:
                dup_samples += rows - n
            if s != seq or n_stored != n:
                bad_passes.append({"pass": p, "batch": batch_id, "why": "seq/n mismatch"})
        extra: list[Any] = ([a["pending"]] if a.get("pending") else []) + a.get("gave_up", [])
        gave_up += len(a.get("gave_up", []))
        for batch_id, _seq, n in extra:
            if (p, batch_id) in stored:
                in_flight_stored += 1
                want += n
            else:
                in_flight_missing += 1
        have = per_pass.get(p, 0)
        if have != want:
            bad_passes.append({"pass": p, "stored": have, "sent": want})
    acked_ids = {(a["pass_id"], b[0]) for a in client["annotators"] for b in a["acked"]}
    pend_ids = {
        (a["pass_id"], b[0])
        for a in client["annotators"]
        for b in ([a["pending"]] if a.get("pending") else []) + a.get("gave_up", [])
    }
    unknown = [k for k in stored if k not in acked_ids and k not in pend_ids]
    return {
        "acked_batches": acked_batches,
        "acked_samples": acked_samples,
        "stored_batches": len(stored),
        "stored_samples": int(sum(per_pass.values())),
        "lost_batches": lost_batches,
        "lost_samples": lost_samples,
        "duplicated_samples": dup_samples,
        "batches_stored_but_not_known_to_clients": len(unknown),
        "in_flight_at_stop_stored": in_flight_stored,
        "in_flight_at_stop_not_stored": in_flight_missing,
        "gave_up_batches": gave_up,
        "frames_with_two_current_samples": int(current_dupes or 0),
        "passes_mismatched": bad_passes[:20],
        "ok": lost_samples == 0 and dup_samples == 0 and not bad_passes and not unknown and not current_dupes,
    }


def api_check(base: str, seed_data: dict[str, Any], client: dict[str, Any]) -> dict[str, Any]:
    """Cross-check a few passes through the API: labels history count equals the acked samples."""
    checked, mismatched = 0, []
    for a in client["annotators"][:3]:
        me = next(x for x in seed_data["annotators"] if x["drive_id"] == a["drive_id"])
        n = sum(b[2] for b in a["acked"])
        got = 0
        start = 0
        while start < max(n, 1):
            req = urllib.request.Request(
                f"{base}/api/drives/{a['drive_id']}/labels/history?start={start}&count=5000",
                headers={"Authorization": f"Bearer {me['token']}"},
            )
            with urllib.request.urlopen(req, timeout=60) as r:
                got += len(json.loads(r.read())["items"])
            start += 5000
        checked += 1
        if got != n and not a.get("pending"):
            mismatched.append({"drive": a["drive_id"], "api_history": got, "acked": n})
    return {"passes_checked": checked, "mismatched": mismatched}


def time_one_offs(base: str, seed_data: dict[str, Any]) -> dict[str, Any]:
    """Endpoints a page calls once, not polled: timed once against the full database."""
    out: dict[str, Any] = {}
    tok = (
        seed_data["dashboard_tokens"][0]
        if seed_data["dashboard_tokens"]
        else seed_data["annotators"][0]["token"]
    )
    for name, path in [
        (
            "GET /api/projects/[id]/feedback-histogram",
            f"/api/projects/{seed_data['project_id']}/feedback-histogram",
        ),
        ("GET /api/projects/[id]/team", f"/api/projects/{seed_data['project_id']}/team"),
    ]:
        t = time.perf_counter()
        try:
            req = urllib.request.Request(base + path, headers={"Authorization": f"Bearer {tok}"})
            with urllib.request.urlopen(req, timeout=300) as r:
                r.read()
                out[name] = {"status": r.status, "ms": round((time.perf_counter() - t) * 1000, 1)}
        except Exception as e:  # noqa: BLE001 - reported
            out[name] = {"error": str(e)[:200], "ms": round((time.perf_counter() - t) * 1000, 1)}
    return out


def summarize(client: dict[str, Any], t_start: float, t_end: float) -> dict[str, Any]:
    endpoints = {}
    for name, lat in sorted(client["latencies_ms"].items()):
        endpoints[name] = {
            "requests": len(lat),
            "failures": client["failures"].get(name, 0),
            "p50_ms": pct(lat, 50),
            "p95_ms": pct(lat, 95),
            "p99_ms": pct(lat, 99),
            "max_ms": round(max(lat), 1) if lat else None,
        }
    acks = sorted(b[5] for a in client["annotators"] for b in a["acked"])
    samples_per_ack = {b[5]: b[2] for a in client["annotators"] for b in a["acked"]}
    total = sum(b[2] for a in client["annotators"] for b in a["acked"])
    # sustained: samples acknowledged per 10 s window, after the first 20 s (ramp-up)
    windows: list[float] = []
    if acks:
        w0 = t_start + 20
        while w0 + 10 <= t_end:
            n = sum(samples_per_ack.get(t, 30) for t in acks if w0 <= t < w0 + 10)
            windows.append(n / 10)
            w0 += 10
    retries = sum(max(0, b[4] - 1) for a in client["annotators"] for b in a["acked"])
    return {
        "endpoints": endpoints,
        "samples_acked": total,
        "samples_per_s_mean": round(total / max(t_end - t_start, 1e-9), 1),
        "samples_per_s_10s_windows": {
            "min": min(windows) if windows else None,
            "median": sorted(windows)[len(windows) // 2] if windows else None,
            "max": max(windows) if windows else None,
        },
        "batch_retries": retries,
        "errors": dict(sorted(client["errors"].items(), key=lambda kv: -kv[1])[:20]),
        "error_count": int(sum(client["failures"].values())),
    }


def result_key(annotators: int, label_minutes: str, database: str) -> str:
    """The name of a run's section and JSON file (PostgreSQL runs keep their old names)."""
    return f"load_{annotators}x{label_minutes}min" + ("" if database == "postgresql" else f"_{database}")


def write_markdown(path: Path, r: dict[str, Any]) -> None:
    c = r["config"]
    key = result_key(c["annotators"], c["label_minutes"], c["database"])
    pg = c["database"] == "postgresql"
    lines = [
        f"## {key}",
        "",
        f"{r['config']['annotators']} annotators × {r['config']['rate']} samples/s in 1 s batches "
        f"+ {r['config']['dashboard']} dashboard browsers, {r['config']['minutes']} min, "
        f"{r['config']['workers']} uvicorn workers, {DB_NAMES[c['database']]} + Redis, "
        f"{r['machine']['cpus']} CPUs. "
        f"Run at {r['started_at']} (git {r['git']}).",
        "",
        "| endpoint | requests | failures | p50 ms | p95 ms | p99 ms | max ms |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, e in r["summary"]["endpoints"].items():
        lines.append(
            f"| `{name}` | {e['requests']} | {e['failures']} | {e['p50_ms']} | {e['p95_ms']} | "
            f"{e['p99_ms']} | {e['max_ms']} |"
        )
    s, v, m = r["summary"], r["verify"], r["machine"]
    w = s["samples_per_s_10s_windows"]
    lines += [
        "",
        f"- throughput: {s['samples_per_s_mean']} samples/s acknowledged on average "
        f"(offered {r['config']['annotators'] * r['config']['rate']}/s); 10 s windows after ramp-up: "
        f"min {w['min']}, median {w['median']}, max {w['max']}",
        f"- errors (failed requests, each retried): {s['error_count']}; batch retries {s['batch_retries']}",
        f"- lost samples: {v['lost_samples']}, duplicated samples: {v['duplicated_samples']} "
        f"({v['acked_batches']} batches / {v['acked_samples']} samples acknowledged, "
        f"{v['stored_batches']} / {v['stored_samples']} stored; in flight at stop: "
        f"{v['in_flight_at_stop_stored']} stored, {v['in_flight_at_stop_not_stored']} not) "
        f"→ {'OK' if v['ok'] else 'FAILED'}",
        f"- load average before {m['loadavg_before']}, during (mean of 1-min) {m['loadavg_during_mean']}, "
        f"max {m['loadavg_during_max']}; mean CPU: API workers {m['api_cpu_pct_mean']}%, "
        + (f"PostgreSQL backends {m['pg_cpu_pct_mean']}%, " if pg else "")
        + f"locust {m['locust_cpu_pct_mean']}%, "
        f"system {m['system_cpu_pct_mean']}% (of {100 * m['cpus']}%), stolen by the hypervisor "
        f"{m.get('steal_pct_mean')}%; CPU per batch request (all requests "
        f"included): API {m['api_cpu_ms_per_batch_request']} ms"
        + (f", PostgreSQL {m['pg_cpu_ms_per_batch_request']} ms" if pg else ""),
    ]
    if pg:
        lines.append(
            f"- active PostgreSQL backends by wait event (mean per sample): {m['pg_active_by_wait_mean']}"
        )
    lines.append(
        "- one-off calls after the run (full database, no load): "
        + ", ".join(f"`{k}` {x.get('ms')} ms" for k, x in r["one_off_after_run_ms"].items())
    )
    if s["errors"]:
        lines.append(f"- top errors: {json.dumps(s['errors'])[:600]}")
    section = "\n".join(lines) + "\n"
    old = path.read_text() if path.exists() else "# Load test results\n\n"
    parts = old.split("\n## ")
    head, rest = parts[0], [p for p in parts[1:] if not p.startswith(key + "\n")]
    text = head.rstrip() + "\n\n" + "".join("## " + p.rstrip() + "\n\n" for p in rest) + section
    path.write_text(text)


def machine_summary(mon: Monitor, before: tuple[float, float, float]) -> dict[str, Any]:
    ok = [x for x in mon.samples if "error" not in x]

    def mean(key: str) -> float | None:
        vals = [x[key] for x in ok if x.get(key) is not None]
        return round(sum(vals) / len(vals), 1) if vals else None

    waits: dict[str, float] = {}
    for x in ok:
        for k, v in x["pg_active_by_wait"].items():
            waits[k] = waits.get(k, 0) + v / len(ok)
    span = (ok[-1]["t"] - ok[0]["t"] + mon.period) if ok else 0.0
    return {
        "cpus": os.cpu_count(),
        "monitored_s": round(span, 1),
        "loadavg_before": [round(x, 2) for x in before],
        "loadavg_during_mean": round(sum(x["loadavg"][0] for x in ok) / len(ok), 2) if ok else None,
        "loadavg_during_max": max((x["loadavg"][0] for x in ok), default=None),
        "loadavg_after": [round(x, 2) for x in os.getloadavg()],
        "api_cpu_pct_mean": mean("api_cpu_pct"),
        "pg_cpu_pct_mean": mean("pg_cpu_pct"),
        "locust_cpu_pct_mean": mean("locust_cpu_pct"),
        "system_cpu_pct_mean": mean("system_cpu_pct"),
        "steal_pct_mean": mean("steal_pct"),
        "pg_connections_max": max((x["pg_connections"] for x in ok), default=None),
        "pg_active_by_wait_mean": {k: round(v, 2) for k, v in sorted(waits.items())},
    }


def wait_http(url: str, timeout: float, proc: subprocess.Popen) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"uvicorn exited with {proc.returncode}")
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                if r.status == 200:
                    return
        except OSError:
            pass
        time.sleep(0.3)
    raise RuntimeError(f"{url} did not answer within {timeout:.0f} s")


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--annotators", type=int, default=50)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--dashboard", type=int, default=5, help="dashboard browsers")
    ap.add_argument("--rate", type=int, default=30, help="samples per second per annotator")
    ap.add_argument("--workers", type=int, default=3, help="uvicorn API workers")
    ap.add_argument("--spawn-rate", type=float, default=10.0, help="users started per second")
    ap.add_argument("--nice", type=int, default=5, help="nice level of the load generator (0: none)")
    ap.add_argument("--out-dir", type=Path, default=ROOT / "bench" / "results")
    ap.add_argument("--redis-db", type=int, default=12)
    ap.add_argument("--db", choices=["postgresql", "sqlite"], default="postgresql")
    ap.add_argument("--keep", action="store_true", help="keep the database and temp folder")
    args = ap.parse_args(argv)

    import redis
    from sqlalchemy import create_engine, text

    tmp = Path(tempfile.mkdtemp(prefix="backseat-load-"))
    dbname = f"backseat_load_{secrets.token_hex(5)}"
    pg = args.db == "postgresql"
    db_url = PG_ADMIN.rsplit("/", 1)[0] + f"/{dbname}" if pg else f"sqlite:///{tmp / 'backseat.sqlite'}"
    admin = create_engine(PG_ADMIN, isolation_level="AUTOCOMMIT")
    r = redis.Redis(host="127.0.0.1", port=6379, db=args.redis_db)
    r.flushdb()
    env = {
        **os.environ,
        "BACKSEAT_ENV": "production",
        "BACKSEAT_SECRET_KEY": secrets.token_urlsafe(32),
        "BACKSEAT_DATA_DIR": str(tmp / "var"),
        "BACKSEAT_DATABASE_URL": db_url,
        "BACKSEAT_BROKER_URL": f"redis://127.0.0.1:6379/{args.redis_db}",
        "BACKSEAT_STORAGE_URL": str(tmp / "storage"),
        "BACKSEAT_LOG_LEVEL": "WARNING",
        "PYTHONPATH": str(ROOT),
    }
    api = locust = None
    label_minutes = f"{args.minutes:g}"
    result: dict[str, Any] = {}
    if pg:
        with admin.connect() as c:
            c.execute(text(f'CREATE DATABASE "{dbname}"'))
    try:
        t = time.time()
        subprocess.run([str(Path(PY).parent / "backseat"), "db", "upgrade"], env=env, check=True, cwd=ROOT)
        print(f"[load] migrated {dbname} in {time.time() - t:.1f}s", flush=True)
        t = time.time()
        seed_data = seed(env, tmp, args)
        print(f"[load] seeded {args.annotators} annotators/drives in {time.time() - t:.1f}s", flush=True)
        (tmp / "seed.json").write_text(json.dumps(seed_data))
        port = free_port()
        base = f"http://127.0.0.1:{port}"
        api = subprocess.Popen(
            [PY, "-m", "uvicorn", "backend.main:app", "--host", "127.0.0.1", "--port", str(port)]
            + ["--workers", str(args.workers), "--no-access-log", "--log-level", "warning"],
            env=env,
            cwd=ROOT,
            start_new_session=True,
        )
        wait_http(f"{base}/api/health", 60, api)
        mon = Monitor(api.pid, db_url if pg else None, dbname)
        before = os.getloadavg()
        users_total = args.annotators + args.dashboard
        run_s = max(1, int(round(args.minutes * 60)))
        cmd = [PY, "-m", "locust", "-f", str(ROOT / "bench" / "locustfile.py"), "--headless"]
        cmd += ["-u", str(users_total), "-r", str(args.spawn_rate), "-t", f"{run_s}s", "--host", base]
        cmd += ["--stop-timeout", "60", "--only-summary", "--loglevel", "WARNING"]
        if not args.dashboard:  # locust reads a fixed_count of 0 as "weighted": name the class
            cmd.append("Annotator")
        if args.nice:
            cmd = ["nice", "-n", str(args.nice), *cmd]
        lenv = {
            **env,
            "BACKSEAT_LOAD_SEED": str(tmp / "seed.json"),
            "BACKSEAT_LOAD_OUT": str(tmp / "client.json"),
        }
        print(f"[load] locust: {users_total} users for {run_s}s against {args.workers} workers", flush=True)
        started_at = time.strftime("%Y-%m-%d %H:%M:%S")
        t_start = time.time()
        mon.start()
        locust = subprocess.Popen(cmd, env=lenv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        mon.locust_pid = locust.pid
        out, _ = locust.communicate(timeout=run_s + 300)
        t_end = time.time()
        mon.stop.set()
        mon.join(10)
        client = json.loads((tmp / "client.json").read_text())
        print(f"[load] locust exited {locust.returncode}; verifying", flush=True)
        v = verify(db_url, client)
        v["api_history_check"] = api_check(base, seed_data, client)
        one_off = time_one_offs(base, seed_data)
        git = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
        ).stdout.strip()
        result = {
            "config": {
                "annotators": args.annotators,
                "dashboard": args.dashboard,
                "rate": args.rate,
                "minutes": args.minutes,
                "label_minutes": label_minutes,
                "workers": args.workers,
                "spawn_rate": args.spawn_rate,
                "locust_nice": args.nice,
                "database": args.db,
                "broker": f"redis db {args.redis_db}",
            },
            "started_at": started_at,
            "git": git,
            "wall_s": round(t_end - t_start, 1),
            "summary": summarize(client, t_start, t_end),
            "verify": v,
            "one_off_after_run_ms": one_off,
            "machine": machine_summary(mon, before),
            "monitor_samples": mon.samples,
            "locust_tail": out.decode(errors="replace")[-4000:],
        }
        m, n_b = result["machine"], result["summary"]["endpoints"].get(BATCH_NAME, {}).get("requests", 0)
        for who in ("api", "pg"):
            cpu = m.get(f"{who}_cpu_pct_mean")
            m[f"{who}_cpu_ms_per_batch_request"] = (
                round(cpu / 100 * m["monitored_s"] * 1000 / n_b, 1) if cpu is not None and n_b else None
            )
        args.out_dir.mkdir(parents=True, exist_ok=True)
        out_json = args.out_dir / f"{result_key(args.annotators, label_minutes, args.db)}.json"
        out_json.write_text(json.dumps(result, indent=1) + "\n")
        write_markdown(args.out_dir / "load.md", result)
        s = result["summary"]
        b = s["endpoints"].get(BATCH_NAME, {})
        print(
            f"[load] {s['samples_per_s_mean']} samples/s, batches p50 {b.get('p50_ms')} ms "
            f"p99 {b.get('p99_ms')} ms, errors {s['error_count']}, lost {v['lost_samples']}, "
            f"duplicated {v['duplicated_samples']}, ok={v['ok']} -> {out_json}",
            flush=True,
        )
        return result
    finally:
        for proc in (locust, api):
            if proc is not None and proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGTERM) if proc is api else proc.terminate()
                try:
                    proc.wait(20)
                except subprocess.TimeoutExpired:
                    with contextlib.suppress(ProcessLookupError):
                        os.killpg(proc.pid, signal.SIGKILL) if proc is api else proc.kill()
        if not args.keep:
            if pg:
                with admin.connect() as c:
                    c.execute(text(f'DROP DATABASE IF EXISTS "{dbname}" WITH (FORCE)'))
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            print(f"[load] kept database {dbname} and {tmp}", flush=True)
        admin.dispose()
        r.flushdb()


if __name__ == "__main__":
    main()
