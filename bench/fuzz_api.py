"""Fuzz the whole REST API with a larger schemathesis budget than the test suite's.

    .venv/bin/python bench/fuzz_api.py [--examples 100] [--out bench/results/fuzz_api.json]

Runs tests/security/test_fuzz_api.py (every schemathesis check in every phase over every
OpenAPI operation, as `schemathesis run --checks all`) with ``--examples`` generated requests
per operation and phase instead of the suite's 3, and records whether it passed and how long
it took. A failure prints schemathesis' reproduction (a curl command) in the pytest output."""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=100, help="generated requests per operation")
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "fuzz_api.json")
    args = parser.parse_args()
    env = dict(os.environ, BACKSEAT_FUZZ_EXAMPLES=str(args.examples), PYTHONPATH=str(ROOT))
    start = time.perf_counter()
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "tests/security/test_fuzz_api.py",
            "-q",
            "-p",
            "no:cacheprovider",
            "-rf",
        ],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
    )
    seconds = time.perf_counter() - start
    out = proc.stdout + proc.stderr
    counts = {
        k: int(n) for n, k in re.findall(r"(\d+) (passed|failed|error)", out.splitlines()[-1] if out else "")
    }
    failed = re.findall(r"^FAILED \S+\[(.+?)\]", out, flags=re.M)
    result = {
        "examples_per_operation": args.examples,
        "operations_passed": counts.get("passed", 0),
        "operations_failed": counts.get("failed", 0) + counts.get("error", 0),
        "failed": failed,
        "seconds": round(seconds, 1),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    if proc.returncode:
        print(out[-20000:])
    return proc.returncode


if __name__ == "__main__":
    raise SystemExit(main())
