"""Run every benchmark script in bench/ and collect the figures in bench/results/.

    .venv/bin/python bench/run_all.py [--quick] [--out bench/results] [--skip NAME ...]

Runs each ``bench/*.py`` that is a benchmark (everything except this runner, the helpers and
``reproduce.py``, which has its own modes and results folders: pass ``--reproduce`` to add
``reproduce.py --quick``), captures its output, and writes ``bench/results/<name>.txt`` per
script plus ``bench/results/throughput.md`` (machine description and every script's output)
and ``throughput.json``. A script that fails is recorded as failed; the others still run.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import machine  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# load_test sets up PostgreSQL + Redis + uvicorn workers and runs for minutes: run it on its own.
# rounds_summary measures nothing: it pools finished rounds.py runs.
NOT_BENCHMARKS = {
    "run_all",
    "reproduce",
    "charts",
    "machine",
    "__init__",
    "load_test",
    "locustfile",
    "rounds_summary",
}
QUICK_ARGS = {
    "sim_speed": ["--seconds", "1"],
    "train_throughput": ["--seconds", "2"],
    "export_speed": ["--sizes", "20000", "--chunks", "50"],
    "ingest_speed": ["--minutes", "0.5"],
}


def scripts() -> list[Path]:
    """Runnable benchmark scripts: bench/*.py with a ``__main__`` block (so helpers and
    configuration files such as a locustfile are left out), except the runner itself."""
    return sorted(
        p
        for p in (ROOT / "bench").glob("*.py")
        if p.stem not in NOT_BENCHMARKS and not p.stem.startswith("_") and "__main__" in p.read_text()
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    ap.add_argument("--quick", action="store_true", help="shorter measurements where a script allows it")
    ap.add_argument("--reproduce", action="store_true", help="also run reproduce.py --quick")
    ap.add_argument("--skip", nargs="*", default=[], help="script names to leave out")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per script")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    mach = machine()
    todo = [p for p in scripts() if p.stem not in args.skip]
    if args.reproduce:
        todo.append(ROOT / "bench" / "reproduce.py")
    results: dict[str, Any] = {}
    for path in todo:
        extra = QUICK_ARGS.get(path.stem, []) if args.quick else []
        if path.stem == "reproduce":
            extra = ["--quick", "--out", str(args.out / "reproduce-quick")]
        cmd = [sys.executable, str(path), *extra]
        print(f"== {path.name} {' '.join(extra)}", flush=True)
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=args.timeout)
            rc, text = proc.returncode, proc.stdout + (proc.stderr if proc.returncode else "")
        except subprocess.TimeoutExpired as e:
            partial = e.stdout.decode(errors="replace") if isinstance(e.stdout, bytes) else (e.stdout or "")
            rc, text = -1, f"timed out after {args.timeout:.0f} s\n{partial}"
        wall = time.perf_counter() - t0
        print(text.rstrip(), flush=True)
        (args.out / f"{path.stem}.txt").write_text(text)
        results[path.stem] = {"returncode": rc, "wall_s": round(wall, 1), "output": text.strip().splitlines()}
    doc = {
        "machine": mach,
        "when": time.strftime("%Y-%m-%d %H:%M:%S"),
        "quick": args.quick,
        "scripts": results,
    }
    (args.out / "throughput.json").write_text(json.dumps(doc, indent=2))
    lines = [
        "# Throughput benchmarks",
        "",
        f"Measured {doc['when']} with `bench/run_all.py`" + (" --quick" if args.quick else "") + ".",
        "",
        "Machine:",
        "",
    ]
    lines += [f"- {k}: {v}" for k, v in mach.items()]
    lines += ["", "Timings on a shared machine depend on its load (load average above).", ""]
    for name, r in results.items():
        status = "ok" if r["returncode"] == 0 else f"FAILED (exit {r['returncode']})"
        lines += [f"## {name} — {status}, {r['wall_s']} s", "", "```", *r["output"], "```", ""]
    (args.out / "throughput.md").write_text("\n".join(lines))
    failed = [n for n, r in results.items() if r["returncode"] != 0]
    print(f"wrote {args.out / 'throughput.md'}" + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
