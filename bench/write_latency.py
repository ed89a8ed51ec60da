"""Label-batch (and login) latency while a large drive import or a large snapshot runs
(issue #23 item 2: on SQLite one import or snapshot held the write lock for its whole
duration, and every other write waited for it).

For each database (SQLite file, and a fresh PostgreSQL database ``backseat_wl_<random>`` on
127.0.0.1:5432, dropped at the end) it migrates, starts ``uvicorn backend.main:app`` (one
process, as ``backseat serve`` runs on SQLite), and seeds one small drive and pass per label
client. Then, each phase with the label clients posting a 30-sample batch every 0.5 s and one
client logging in every 2 s:

- ``idle``: nothing else, ``--idle-s`` seconds;
- ``import``: ``POST /api/projects/{id}/drives`` of a core-format tar of ``--members``
  members (``--members - 2`` tiny JPEG frames + telemetry + drive.json);
- ``import_stream``: the same with ``?stream=true`` (skip with ``--no-stream``);
- ``snapshot``: ``POST /api/projects/{id}/datasets`` over ``--snapshot-rows`` labeled frames
  (drives of 100,000 frames with one pass labeling every frame, inserted in bulk beforehand).

Latency counts from sending to the answer; p50/p95/p99/max in ms of the requests that
started while the phase's long request ran. ``--code DIR`` runs the server from another
checkout (e.g. a ``git worktree`` of the commit before a change), for a before/after.
Results go to ``bench/results/write_latency.json`` under ``<label>/<database>``, with the
load average before and after each phase.

    .venv/bin/python bench/write_latency.py --members 100000 --snapshot-rows 1000000
    .venv/bin/python bench/write_latency.py --db sqlite --code /tmp/before --label before
    .venv/bin/python bench/write_latency.py --db sqlite --members 10000 --phases idle,import

``--phases`` runs some of the phases (the snapshot's rows are inserted only for its phase).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tarfile
import tempfile
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
PY = sys.executable
PG_ADMIN = os.environ.get("BACKSEAT_TEST_PG", "postgresql+psycopg://postgres@127.0.0.1:5432/postgres")
TARGET_P99_MS = 250.0
PHASES = ("idle", "import", "import_stream", "snapshot")
DRIVE_FRAMES = 100_000
"""Frames per drive of the snapshot's data."""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def stats(ms: list[float]) -> dict[str, Any]:
    import numpy as np

    if not ms:
        return {"n": 0}
    a = np.asarray(ms)
    return {
        "n": len(ms),
        "p50_ms": round(float(np.percentile(a, 50)), 1),
        "p95_ms": round(float(np.percentile(a, 95)), 1),
        "p99_ms": round(float(np.percentile(a, 99)), 1),
        "max_ms": round(float(a.max()), 1),
    }


def core_tar(path: Path, members: int) -> Path:
    """A core-format drive as a tar: drive.json, telemetry.csv and ``members - 2`` frames."""
    import cv2
    import numpy as np

    n = members - 2
    img = np.random.default_rng(0).integers(0, 256, (24, 32, 3), dtype=np.uint8)
    jpg = cv2.imencode(".jpg", img)[1].tobytes()
    rows = ["t,theta,speed,x,y,yaw"] + [
        f"{i / 20:.6f},{0.5 * np.sin(i / 50):.6f},5.0,0,0,0" for i in range(n)
    ]
    doc = {"format": "backseat-drive/1", "theta_max_deg": 25.0, "fps": 20.0, "frames": True, "meta": {}}
    with tarfile.open(path, "w") as tf:

        def add(name: str, data: bytes) -> None:
            info = tarfile.TarInfo(name)
            info.size = len(data)
            info.mtime = 0
            tf.addfile(info, io.BytesIO(data))

        add("drive.json", json.dumps(doc).encode())
        add("telemetry.csv", ("\n".join(rows) + "\n").encode())
        for i in range(n):
            add(f"frames/{i:06d}.jpg", jpg)
    return path


def seed_users(env: dict[str, str]) -> tuple[str, str]:
    """Admin (token) and an annotator that logs in."""
    from backend.db import make_engine, write_session
    from backend.models import Role
    from backend.services import users

    engine = make_engine(env["BACKSEAT_DATABASE_URL"])
    with write_session(engine) as db:
        root = users.create_user(db, username="root", password="correct horse battery", role=Role.admin)
        users.create_user(db, username="ann", password="correct horse battery", role=Role.annotator)
        token, _ = users.create_api_token(db, user=root, name="bench", expires_in_days=1)
    engine.dispose()
    return token, "ann"


def seed_snapshot_data(db_url: str, project_id: int, rows: int) -> None:
    """Drives of DRIVE_FRAMES telemetry-only frames each, every frame labeled by root."""
    import numpy as np
    from sqlalchemy import insert, select

    from backend.db import make_engine, write_session
    from backend.models import Correction, Drive, Frame, LabelBatch, LabelingPass, User

    engine = make_engine(db_url)
    left = rows
    k = 0
    while left > 0:
        n = min(DRIVE_FRAMES, left)
        with write_session(engine) as db:
            root = db.scalar(select(User).where(User.username == "root"))
            assert root is not None
            d = Drive(
                project_id=project_id,
                name=f"bulk-{k}",
                theta_max_deg=25.0,
                fps=20.0,
                n_frames=n,
                duration_s=n / 20.0,
                has_images=False,
                source_format="backseat",
                storage_prefix=f"drives/bulk-{k}",
                meta={},
            )
            db.add(d)
            db.flush()
            lp = LabelingPass(
                drive_id=d.id, user_id=root.id, number=1, device={}, range_deg=None, source="import"
            )
            db.add(lp)
            db.flush()
            theta = 0.5 * np.sin(np.arange(n) / 50.0)
            for start in range(0, n, 10_000):
                db.execute(
                    insert(Frame),
                    [
                        {"drive_id": d.id, "index": i, "t": i / 20.0, "theta": float(theta[i]), "speed": 5.0}
                        for i in range(start, min(n, start + 10_000))
                    ],
                )
            for seq, start in enumerate(range(0, n, 2000)):
                b = LabelBatch(
                    pass_id=lp.id, client_batch_id=f"bulk-{seq}", seq=seq, n_samples=2000, digest="-"
                )
                db.add(b)
                db.flush()
                db.execute(
                    insert(Correction),
                    [
                        {
                            "batch_id": b.id,
                            "pass_id": lp.id,
                            "drive_id": d.id,
                            "user_id": root.id,
                            "frame_index": i,
                            "c_deg": float(3.0 * np.sin(i / 30.0)),
                            "client_t": 0.0,
                            "order_key": i,
                            "current": True,
                        }
                        for i in range(start, min(n, start + 2000))
                    ],
                )
            lp.n_batches = -(-n // 2000)
            lp.max_seq = lp.n_batches - 1
            lp.labeled_frames = n
        left -= n
        k += 1
    engine.dispose()


class Clients:
    """Label clients (one pass each, a 30-sample batch every 0.5 s) and a login client."""

    def __init__(self, base: str, token: str, passes: list[int], login_user: str | None) -> None:
        self.base, self.token, self.passes, self.login_user = base, token, passes, login_user
        self.stop = threading.Event()
        self.samples: list[tuple[float, float, str, int]] = []  # (start, ms, kind, status)
        self.seq = dict.fromkeys(passes, 0)
        self.lock = threading.Lock()
        self.threads: list[threading.Thread] = []

    def _label(self, pass_id: int) -> None:
        import httpx

        with httpx.Client(
            base_url=self.base, headers={"Authorization": f"Bearer {self.token}"}, timeout=300
        ) as c:
            while not self.stop.is_set():
                seq = self.seq[pass_id]
                self.seq[pass_id] += 1
                body = {
                    "batch_id": f"wl-{pass_id}-{seq}",
                    "seq": seq,
                    "samples": [{"frame": (seq * 30 + j) % 200, "c_deg": 1.0} for j in range(30)],
                }
                t0 = time.perf_counter()
                r = c.post(f"/api/passes/{pass_id}/batches", json=body)
                self._record(t0, "label_batch", r.status_code)
                self.stop.wait(0.5)

    def _login(self) -> None:
        import httpx

        with httpx.Client(base_url=self.base, timeout=300) as c:
            while not self.stop.is_set():
                t0 = time.perf_counter()
                r = c.post(
                    "/api/auth/login", json={"username": self.login_user, "password": "correct horse battery"}
                )
                self._record(t0, "login", r.status_code)
                c.cookies.clear()
                self.stop.wait(2.0)

    def _record(self, t0: float, kind: str, status: int) -> None:
        with self.lock:
            self.samples.append((t0, (time.perf_counter() - t0) * 1000, kind, status))

    def start(self) -> None:
        self.stop.clear()
        self.samples = []
        self.threads = [threading.Thread(target=self._label, args=(p,), daemon=True) for p in self.passes]
        if self.login_user:
            self.threads.append(threading.Thread(target=self._login, daemon=True))
        for t in self.threads:
            t.start()

    def finish(self, t_from: float, t_to: float) -> dict[str, Any]:
        self.stop.set()
        for t in self.threads:
            t.join(600)
        out: dict[str, Any] = {}
        for kind in ("label_batch", "login"):
            sel = [s for s in self.samples if s[2] == kind and t_from <= s[0] <= t_to]
            out[kind] = stats([s[1] for s in sel])
            out[kind]["errors"] = sum(1 for s in sel if s[3] >= 400)
        return out


def run_phase(name: str, clients: Clients, work, idle_s: float = 0.0) -> dict[str, Any]:  # type: ignore[no-untyped-def]
    load_before = [round(x, 2) for x in os.getloadavg()]
    clients.start()
    time.sleep(1.0)  # the clients' first requests (new connections) before the phase starts
    t0 = time.perf_counter()
    result: dict[str, Any] = {}
    if work is None:
        time.sleep(idle_s)
    else:
        result = work()
    t1 = time.perf_counter()
    figures = clients.finish(t0, t1)
    stages = result.pop("_stages", None)
    if stages:  # label batches by the import stage (progress lines) they started in
        ends = [t for t, _ in stages[1:]] + [t1]
        by_stage: dict[str, Any] = {}
        for (start, stage), end in zip(stages, ends, strict=True):
            ms = [x[1] for x in clients.samples if x[2] == "label_batch" and start <= x[0] < end]
            by_stage[stage] = {"s": round(end - start, 1), **stats(ms)}
        figures["label_batch_by_stage"] = by_stage
    out = {
        "phase_s": round(t1 - t0, 1),
        **figures,
        **result,
        "load_before": load_before,
        "load_after": [round(x, 2) for x in os.getloadavg()],
    }
    lb = figures["label_batch"]
    print(
        f"[wl] {name}: {out['phase_s']} s, label batch n={lb.get('n')} p50={lb.get('p50_ms')} "
        f"p99={lb.get('p99_ms')} max={lb.get('max_ms')} ms; login p99={figures['login'].get('p99_ms')} ms",
        flush=True,
    )
    return out


def wait_up(url: str, proc: subprocess.Popen, timeout: float = 90) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the server exited with {proc.returncode}")
        try:
            with urllib.request.urlopen(url, timeout=2):
                return
        except urllib.error.HTTPError:
            return  # it answers
        except OSError:
            time.sleep(0.3)
    raise RuntimeError(f"{url} did not answer within {timeout:.0f} s")


def run_db(kind: str, args: argparse.Namespace, tar: Path) -> dict[str, Any]:
    import httpx
    from sqlalchemy import create_engine, text

    code = (args.code or ROOT).resolve()
    tmp = Path(tempfile.mkdtemp(prefix="backseat-wl-"))
    dbname = f"backseat_wl_{secrets.token_hex(5)}"
    pg = kind == "postgresql"
    db_url = PG_ADMIN.rsplit("/", 1)[0] + f"/{dbname}" if pg else f"sqlite:///{tmp / 'backseat.sqlite'}"
    admin = create_engine(PG_ADMIN, isolation_level="AUTOCOMMIT") if pg else None
    env = {
        **os.environ,
        "BACKSEAT_ENV": "production",
        "BACKSEAT_SECRET_KEY": secrets.token_urlsafe(32),
        "BACKSEAT_DATA_DIR": str(tmp / "var"),
        "BACKSEAT_DATABASE_URL": db_url,
        "BACKSEAT_BROKER_URL": "memory://",
        "BACKSEAT_STORAGE_URL": str(tmp / "storage"),
        "BACKSEAT_LOG_LEVEL": "WARNING",
        "PYTHONPATH": str(code),
    }
    if admin is not None:
        with admin.connect() as c:
            c.execute(text(f'CREATE DATABASE "{dbname}"'))
    api = None
    out: dict[str, Any] = {"database": kind, "code": str(code)}
    try:
        migrate = "import sys; from backend.migrate import upgrade; upgrade(sys.argv[1])"
        subprocess.run([PY, "-c", migrate, db_url], env=env, check=True, cwd=code)
        token, login_user = seed_users(env)
        port = free_port()
        base = f"http://127.0.0.1:{port}"
        api = subprocess.Popen(
            [PY, "-m", "uvicorn", "backend.main:app", "--host", "127.0.0.1", "--port", str(port)]
            + ["--no-access-log", "--log-level", "warning"],
            env=env,
            cwd=code,
            start_new_session=True,
        )
        wait_up(f"{base}/api/health", api)
        auth = {"Authorization": f"Bearer {token}"}
        with httpx.Client(base_url=base, headers=auth, timeout=600) as c:
            pid = c.post("/api/projects", json={"name": "bench"}).raise_for_status().json()["id"]
            passes = []
            small = core_tar(tmp / "small.tar", 202)
            for k in range(args.clients):
                files = [("file", (f"small{k}.tar", small.read_bytes()))]
                r = c.post(f"/api/projects/{pid}/drives", data={"format": "backseat"}, files=files)
                did = r.raise_for_status().json()["id"]
                passes.append(c.post(f"/api/drives/{did}/passes", json={}).raise_for_status().json()["id"])
        if "snapshot" in args.phases:
            t = time.time()
            seed_snapshot_data(db_url, pid, args.snapshot_rows)
            print(
                f"[wl] {kind}: {args.snapshot_rows} labeled frames inserted in {time.time() - t:.0f} s",
                flush=True,
            )
        clients = Clients(base, token, passes, login_user if args.login else None)
        phases: dict[str, Any] = {}
        if "idle" in args.phases:
            phases["idle"] = run_phase(f"{kind} idle", clients, None, args.idle_s)

        def upload(stream: bool):  # type: ignore[no-untyped-def]
            def go() -> dict[str, Any]:
                stages: list[tuple[float, str]] = [(time.perf_counter(), "upload_request")]
                lines: list[str] = []
                with (
                    httpx.Client(base_url=base, headers=auth, timeout=1800) as c,
                    open(tar, "rb") as fh,
                    c.stream(
                        "POST",
                        f"/api/projects/{pid}/drives",
                        params={"stream": "true"} if stream else None,
                        data={"format": "backseat"},
                        files=[("file", ("big.tar", fh))],
                    ) as r,
                ):
                    for line in r.iter_lines():
                        if line.strip():
                            lines.append(line)
                            if stream:
                                stage = json.loads(line).get("stage", "?")
                                if stage != stages[-1][1]:
                                    stages.append((time.perf_counter(), stage))
                last = json.loads(lines[-1]) if lines else {}
                ok = r.status_code == (200 if stream else 201) and (not stream or last.get("stage") == "done")
                if not ok:
                    print(f"[wl] import failed: {r.status_code} {lines[-1:]}", flush=True)
                return {"status": r.status_code, "ok": ok, "_stages": stages if stream else None}

            return go

        if "import" in args.phases:
            phases["import"] = run_phase(f"{kind} import {args.members} members", clients, upload(False))
        if args.stream and "import_stream" in args.phases:
            phases["import_stream"] = run_phase(f"{kind} import ?stream=true", clients, upload(True))

        def snapshot() -> dict[str, Any]:
            with httpx.Client(base_url=base, headers=auth, timeout=1800) as c:
                r = c.post(f"/api/projects/{pid}/datasets", json={"name": "big", "fps": None, "labels": {}})
            ok = r.status_code == 201
            if not ok:
                print(f"[wl] snapshot failed: {r.status_code} {r.text[-500:]}", flush=True)
            return {"status": r.status_code, "ok": ok, "n_frames": r.json().get("n_frames") if ok else None}

        if "snapshot" in args.phases:
            phases["snapshot"] = run_phase(f"{kind} snapshot {args.snapshot_rows} rows", clients, snapshot)
        out["phases"] = phases
        out["meets_target"] = all(
            (p["label_batch"].get("p99_ms") or 0) < TARGET_P99_MS and p["label_batch"]["errors"] == 0
            for p in phases.values()
        )
    finally:
        if api is not None and api.poll() is None:
            os.killpg(api.pid, signal.SIGTERM)
            with contextlib.suppress(subprocess.TimeoutExpired):
                api.wait(30)
            if api.poll() is None:
                os.killpg(api.pid, signal.SIGKILL)
        if admin is not None:
            with admin.connect() as c:
                c.execute(text(f'DROP DATABASE IF EXISTS "{dbname}" WITH (FORCE)'))
            admin.dispose()
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", choices=["sqlite", "postgresql", "both"], default="both")
    ap.add_argument("--members", type=int, default=100_000, help="archive members of the imported tar")
    ap.add_argument("--snapshot-rows", type=int, default=1_000_000, help="labeled frames in the snapshot")
    ap.add_argument("--clients", type=int, default=4, help="label clients")
    ap.add_argument("--idle-s", type=float, default=10.0)
    ap.add_argument("--no-stream", dest="stream", action="store_false", help="skip the ?stream=true import")
    ap.add_argument("--no-login", dest="login", action="store_false", help="no login client")
    ap.add_argument(
        "--phases",
        type=lambda v: v.split(","),
        default=list(PHASES),
        help=f"comma-separated, of {','.join(PHASES)} (default: all)",
    )
    ap.add_argument("--code", type=Path, default=None, help="run the server from this checkout")
    ap.add_argument("--label", default="current", help="results key (e.g. before / after)")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "write_latency.json")
    args = ap.parse_args(argv)
    if unknown := set(args.phases) - set(PHASES):
        ap.error(f"--phases: unknown {', '.join(sorted(unknown))} (valid: {', '.join(PHASES)})")

    from bench.machine import machine

    with tempfile.TemporaryDirectory(prefix="backseat-wl-tar-") as t:
        tar = core_tar(Path(t) / "big.tar", args.members)
        print(f"[wl] {args.members}-member tar: {tar.stat().st_size / 1e6:.0f} MB", flush=True)
        dbs = ["sqlite", "postgresql"] if args.db == "both" else [args.db]
        results = {kind: run_db(kind, args, tar) for kind in dbs}
    doc = json.loads(args.out.read_text()) if args.out.exists() else {}
    doc.setdefault("target_p99_ms", TARGET_P99_MS)
    run = {
        "when": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
        "command": "bench/write_latency.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "members": args.members,
        "snapshot_rows": args.snapshot_rows,
        "label_clients": args.clients,
        "logins": args.login,
        "phases": args.phases,
        "machine": machine(),
    }
    for kind, r in results.items():  # one entry per label and database; other databases' stay
        doc.setdefault(args.label, {})[kind] = {**run, **r}
    args.out.write_text(json.dumps(doc, indent=2) + "\n")
    print(f"[wl] wrote {args.out}", flush=True)
    return doc


if __name__ == "__main__":
    main()
