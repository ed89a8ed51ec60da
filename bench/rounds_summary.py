"""Pools ``bench/rounds.py`` runs of one mode over training seeds: per arm and round, the test
trials of every seed together, the share at the cap, each seed's count at the cap, and each arm
against the first one, paired on the same test tracks, with a 95% interval from resampling
seeds (a seed's models share their data, so its trials are not independent).

    .venv/bin/python bench/rounds_summary.py bench/results/rounds-labelers{,-seed1,-seed2} \\
        --out bench/results/rounds-labelers-pooled

Writes ``summary.md``, ``summary.json`` and ``rounds.png`` into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.rounds import ARMS, DEFAULT_ARMS, line_chart  # noqa: E402


def load_runs(dirs: list[Path]) -> list[dict[str, Any]]:
    runs = []
    for d in dirs:
        doc = json.loads((d / "results.json").read_text())
        if not doc.get("complete"):
            raise SystemExit(f"{d}: the run is not complete")
        runs.append(doc)

    def config(doc: dict[str, Any]) -> dict[str, Any]:
        # runs from before modes named their arms ran the default ones
        c = {"arms": list(DEFAULT_ARMS), **doc["mode_config"]}
        return {k: v for k, v in c.items() if k != "seed"}

    first = config(runs[0])
    for d, doc in zip(dirs, runs, strict=True):
        other = config(doc)
        if other != first:
            raise SystemExit(f"{d}: another mode than {dirs[0]} ({other} vs {first})")
    seeds = [doc["mode_config"]["seed"] for doc in runs]
    if len(set(seeds)) != len(seeds):
        raise SystemExit(f"two runs with the same training seed: {seeds}")
    return runs


def seed_interval(diffs: list[float], n_boot: int = 4000) -> tuple[float, float]:
    """95% interval of the mean of per-seed mean differences, resampling seeds (seeded)."""
    x = np.asarray(diffs)
    boots = np.random.default_rng(0).choice(x, size=(n_boot, len(x)), replace=True).mean(axis=1)
    return float(np.percentile(boots, 2.5)), float(np.percentile(boots, 97.5))


def pool(runs: list[dict[str, Any]]) -> dict[str, Any]:
    arms = list(runs[0]["mode_config"].get("arms", DEFAULT_ARMS))
    rounds = int(runs[0]["mode_config"]["rounds"])
    cells: dict[str, Any] = {}
    for arm in arms:
        for k in range(rounds + 1):
            ms = [doc["models"][f"{arm}-r{k}"] for doc in runs]
            times = [[t["time_lasted_s"] for t in m["test"]["trials"]] for m in ms]
            at_cap = [sum(t["reason"] == "time_limit" for t in m["test"]["trials"]) for m in ms]
            flat = [t for ts in times for t in ts]
            cells[f"{arm}-r{k}"] = {
                "arm": arm,
                "round": k,
                "minutes": float(np.mean([m["minutes"] for m in ms])),
                "trials": len(flat),
                "time_mean": float(np.mean(flat)),
                "time_std": float(np.std(flat)),
                "at_cap": int(sum(at_cap)),
                "share_at_cap": float(sum(at_cap) / len(flat)),
                "at_cap_per_seed": at_cap,
                "per_seed_mean": [float(np.mean(ts)) for ts in times],
                "per_seed_times": times,
            }
    base = arms[0]
    for c in cells.values():
        if c["arm"] == base:
            continue
        ref = cells[f"{base}-r{c['round']}"]
        diffs = [
            float(np.mean(np.subtract(a, b)))
            for a, b in zip(c["per_seed_times"], ref["per_seed_times"], strict=True)
        ]
        lo, hi = seed_interval(diffs)
        c["vs_" + base] = {"mean_diff_s": float(np.mean(diffs)), "ci95_lo": lo, "ci95_hi": hi}
    return {
        "mode": runs[0]["mode"],
        "mode_config": {**runs[0]["mode_config"], "seed": None},
        "seeds": [doc["mode_config"]["seed"] for doc in runs],
        "arms": arms,
        "base": base,
        "models": cells,
    }


def write(out: Path, dirs: list[Path], pooled: dict[str, Any]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(pooled, indent=1))
    mode, seeds, base = pooled["mode_config"], pooled["seeds"], pooled["base"]
    n_tracks, cap = mode["trials"], float(mode["cap_s"])
    line_chart(
        out / "rounds.png",
        pooled,
        subtitle=f"{len(seeds)} training seeds x {n_tracks} held-out tracks, cap {cap:g} s; "
        "whisker: +/- std over all trials",
    )
    lines = [
        f"# On-policy rounds pooled over {len(seeds)} training seeds (`--{pooled['mode']}`)",
        "",
        "Runs: " + ", ".join(f"`{d}`" for d in dirs) + f" (seeds {', '.join(map(str, seeds))}). "
        f"Every model is tested on the same {n_tracks} held-out tracks (cap {cap:g} s), so a trial "
        f"of one arm pairs with the same trial of another. Command: `python bench/rounds_summary.py "
        + " ".join(str(d) for d in dirs)
        + f" --out {out}`.",
        "",
        "![rounds](rounds.png)",
        "",
        f"| arm | round | minutes | time lasted (s), all trials | at cap | at cap per seed (of {n_tracks}) "
        f"| vs {base}: mean diff (s), 95% over seeds |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in pooled["models"].values():
        vs = c.get("vs_" + base)
        cmp = "–" if not vs else f"{vs['mean_diff_s']:+.1f} [{vs['ci95_lo']:+.1f}, {vs['ci95_hi']:+.1f}]"
        lines.append(
            f"| {ARMS[c['arm']].label} | {c['round']} | {c['minutes']:.2f} | {c['time_mean']:.1f} ± "
            f"{c['time_std']:.1f} | {c['at_cap']}/{c['trials']} ({c['share_at_cap']:.0%}) | "
            f"{' '.join(map(str, c['at_cap_per_seed']))} | {cmp} |"
        )
    lines += [
        "",
        "Round 0 of every corrected arm is the same model (the feedback arm's model 0), so its "
        "rows are equal. The interval resamples the seeds' mean differences (4,000 draws).",
    ]
    (out / "summary.md").write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dirs", type=Path, nargs="+", help="bench/rounds.py output folders of one mode")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    pooled = pool(load_runs(args.dirs))
    write(args.out, args.dirs, pooled)
    print((args.out / "summary.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
