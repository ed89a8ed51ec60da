"""Corrections ingest (target: >= 1,500 samples/s sustained, batch p99 < 100 ms,
nothing lost or duplicated): 50 annotators posting 30 samples/s each in 1 s batches to the
real API (``uvicorn --workers N`` in its own processes, locust as the client), on SQLite and
on PostgreSQL. It is ``bench/load_test.py`` without the dashboard browsers; the database is
checked against what the clients were acknowledged afterwards.

    .venv/bin/python bench/ingest_speed.py --minutes 2
    .venv/bin/python bench/ingest_speed.py --db sqlite --annotators 50 --minutes 1

Figures go to bench/results/ingest_speed.txt (and the JSON and load.md section of each run).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench import load_test  # noqa: E402 - after the path above

OUT = Path(__file__).resolve().parent / "results"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", choices=["sqlite", "postgresql", "both"], default="both")
    ap.add_argument("--annotators", type=int, default=50)
    ap.add_argument("--rate", type=int, default=30, help="samples per second per annotator")
    ap.add_argument("--minutes", type=float, default=2.0)
    ap.add_argument(
        "--workers",
        type=int,
        default=None,
        help="uvicorn API workers (default: 1 on SQLite, as `make run` serves it; 2 on PostgreSQL)",
    )
    ap.add_argument("--out-dir", type=Path, default=OUT)
    args = ap.parse_args()
    lines = []
    for db in ["sqlite", "postgresql"] if args.db == "both" else [args.db]:
        workers = args.workers or (1 if db == "sqlite" else 2)
        r = load_test.main(
            ["--db", db, "--annotators", str(args.annotators), "--rate", str(args.rate)]
            + ["--minutes", f"{args.minutes:g}", "--dashboard", "0", "--workers", str(workers)]
            + ["--out-dir", str(args.out_dir)]
        )
        s, v, m = r["summary"], r["verify"], r["machine"]
        b = s["endpoints"].get(load_test.BATCH_NAME, {})
        w = s["samples_per_s_10s_windows"]
        lines += [
            f"db={db} annotators={args.annotators} rate={args.rate}/s minutes={args.minutes:g} "
            f"workers={workers} batches={b.get('requests')}",
            f"sustained {s['samples_per_s_mean']} samples/s (offered {args.annotators * args.rate}/s; "
            f"10 s windows min {w['min']} median {w['median']}); batch latency p50 {b.get('p50_ms')} ms "
            f"p95 {b.get('p95_ms')} ms p99 {b.get('p99_ms')} ms max {b.get('max_ms')} ms",
            f"lost {v['lost_samples']}, duplicated {v['duplicated_samples']}, errors {s['error_count']}, "
            f"check {'OK' if v['ok'] else 'FAILED'}; "
            f"API CPU {m['api_cpu_ms_per_batch_request']} ms per batch, "
            f"load average before {m['loadavg_before'][0]} during {m['loadavg_during_mean']}, "
            f"CPU stolen by the hypervisor {m.get('steal_pct_mean')}%",
        ]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    args.out_dir.mkdir(parents=True, exist_ok=True)
    (args.out_dir / "ingest_speed.txt").write_text(text)


if __name__ == "__main__":
    main()
