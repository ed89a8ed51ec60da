"""On-policy rounds through the product: "Start next round" on a Demo project, round after
round, through the real API and a real Celery worker on the embedded set-up (what `make run`
gives), with the synthetic backseat driver labeling each round's rollouts. Each round's model
(the preset's) and behavioral cloning trained on the same snapshot are evaluated alike.

The protocol is fixed here, before any run: a small Demo (each of the 5 kinds of drive once,
20 s each: 100 s of driving, where one model is not yet enough), the default preset, 4
rollouts of at most 2 minutes in all per round, evaluation on 8 paper-like trials capped at
120 s, 3 rounds.

    .venv/bin/python bench/product_rounds.py [--rounds 3] [--screenshot docs/screenshots/rounds.png]

Writes bench/results/product-rounds/results.json after every round and time-lasted.png (time
lasted per round, model and BC, min-max over trials); prints each round as it ends.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from backseat.experiments.results import write_results  # noqa: E402
from bench.charts import bar_chart  # noqa: E402
from bench.demo_service import PASSWORD, DemoService, demo_service  # noqa: E402
from bench.machine import ROOT, machine  # noqa: E402

DEMO_SECONDS = 20.0
TRACKS_PER_KIND = 1
ROLLOUTS = 4
ROLLOUT_MINUTES = 2.0
EVAL = {"trials": 8, "max_seconds": 120.0}


def start_round(svc: DemoService, preset: str | None) -> dict[str, Any]:
    body: dict[str, Any] = {
        "trials": ROLLOUTS,
        "max_minutes": ROLLOUT_MINUTES,
        "labeler": "synthetic",
        "compare_bc": True,
        "evaluate": EVAL,
    }
    if preset:
        body["preset"] = preset
    r = svc.client.post(f"/api/projects/{svc.project_id}/rounds", json=body)
    r.raise_for_status()
    return r.json()


def bc_done(svc: DemoService, rd: dict[str, Any]) -> bool:
    bc = rd.get("bc")
    if bc is None:
        return True
    if bc["status"] in ("failed", "cancelled"):
        return True
    return bc.get("time_lasted_s") is not None


def screenshot(svc: DemoService, path: Path) -> None:
    from playwright.sync_api import sync_playwright

    url = svc.serve()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        page.goto(url + "/login")
        page.get_by_label("Username").fill(svc.username)
        page.get_by_label("Password").fill(PASSWORD)
        page.get_by_role("button", name="Log in").click()
        page.wait_for_url(lambda u: "/login" not in u)
        page.goto(f"{url}/rounds?project={svc.project_id}")
        page.get_by_role("img", name="Time lasted per round against labeled minutes").wait_for()
        page.wait_for_timeout(500)
        path.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(path), full_page=True)
        browser.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--preset", default=None, help="training preset (default: the API's default)")
    ap.add_argument("--threads", type=int, default=2, help="torch threads of the worker")
    ap.add_argument("--timeout-min", type=float, default=40.0, help="per round")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "product-rounds", help="folder")
    ap.add_argument("--screenshot", type=Path, default=None, help="a PNG of the Rounds page at the end")
    args = ap.parse_args(argv)

    doc: dict[str, Any] = {
        "when": time.strftime("%Y-%m-%d %H:%M:%S"),
        "machine": machine(),
        "protocol": {
            "demo_seconds_per_drive": DEMO_SECONDS,
            "tracks_per_kind": TRACKS_PER_KIND,
            "rollouts_per_round": ROLLOUTS,
            "rollout_minutes_per_round": ROLLOUT_MINUTES,
            "evaluate": EVAL,
            "preset": args.preset or "(default)",
            "threads": args.threads,
        },
        "rounds": [],
        "complete": False,
    }
    with demo_service(threads=args.threads, seconds=DEMO_SECONDS, tracks_per_kind=TRACKS_PER_KIND) as svc:
        print(f"demo seeded in {svc.seed_s:.1f} s", flush=True)
        for _ in range(args.rounds):
            t = time.perf_counter()
            rd = start_round(svc, args.preset)
            path = f"/api/rounds/{rd['id']}"
            rd = svc.wait(path, lambda b: b["status"] != "running", args.timeout_min * 60, every_s=2)
            rd = svc.wait(path, lambda b: bc_done(svc, b), args.timeout_min * 60, every_s=2)
            row = {
                "number": rd["number"],
                "status": rd["status"],
                "message": rd["message"],
                "trained_on_rounds": rd["spec"]["rounds"],
                "labeled_minutes": rd["labeled_minutes"],
                "model": rd["model"],
                "bc": rd["bc"],
                "wall_s": round(time.perf_counter() - t, 1),
                "load_avg_1min": round(os.getloadavg()[0], 2),
            }
            doc["rounds"].append(row)
            write_results(args.out, doc)
            m = (rd["model"] or {}).get("time_lasted_s") or {}
            b = (rd["bc"] or {}).get("time_lasted_s") or {}
            print(
                f"round {rd['number']} ({rd['status']}, {row['wall_s']} s): "
                f"{row['labeled_minutes']:.2f} labeled min; model {m.get('mean', float('nan')):.1f} s, "
                f"BC {b.get('mean', float('nan')):.1f} s — {rd['message']}",
                flush=True,
            )
            if rd["status"] != "succeeded":
                break
        if args.screenshot:
            screenshot(svc, args.screenshot)
    doc["complete"] = True
    write_results(args.out, doc)
    plot(args.out / "time-lasted.png", doc)
    return 0


def plot(path: Path, doc: dict[str, Any]) -> None:
    labels, values, lo, hi = [], [], [], []
    for r in doc["rounds"]:
        for who, key in (("model", "model"), ("BC", "bc")):
            s = (r.get(key) or {}).get("time_lasted_s")
            if not s:
                continue
            labels.append(f"round {r['number']} {who} ({r['labeled_minutes']:.1f} min)")
            values.append(s["mean"])
            lo.append(s["min"])
            hi.append(s["max"])
    if labels:
        bar_chart(
            path,
            title="Rounds through the product: time lasted per round (min-max over trials)",
            ylabel="time lasted (s)",
            labels=labels,
            values=values,
            err_lo=lo,
            err_hi=hi,
            hlines=[(EVAL["max_seconds"], "cap")],
        )


if __name__ == "__main__":
    raise SystemExit(main())
