"""Pools ``bench/rounds.py`` runs of one mode over training seeds: per arm and round, the test
trials of every seed together, the share at the cap, each seed's count at the cap, and each arm
against the first one, paired on the same test tracks, with a 95% interval from resampling
seeds (a seed's models share their data, so its trials are not independent).

    .venv/bin/python bench/rounds_summary.py bench/results/rounds-labelers{,-seed1,-seed2} \\
        --out bench/results/rounds-labelers-pooled

``--with`` adds the arms of runs of another mode with the same sizes (``--weak-start-live``
beside ``--weak-start``), each to the run of its training seed; a model both runs have (model 0)
must have the same test trials, or their arms would not pair. Those runs may be unfinished:
an arm's round is pooled over the seeds that have it, and each pair of arms over the seeds both
have. ``--versus`` lists arms to compare paired with every other arm (time lasted and share of
trials at the cap, 95% intervals over seeds).

    .venv/bin/python bench/rounds_summary.py bench/results/rounds-weak-start{,-seed1,...} \\
        --with bench/results/rounds-live{,-seed1,...} --versus live-human-like,live-prompt \\
        --out bench/results/rounds-live-pooled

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

from bench.rounds_protocol import ARMS, DEFAULT_ARMS  # noqa: E402
from bench.rounds_report import line_chart  # noqa: E402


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


SIZE_IGNORED = ("seed", "arms", "name")
"""Mode fields two runs may differ in and still pair (the training seed is matched instead)."""

ANCHORS = [
    "HACO (Li et al., ICLR 2022): success rate 0.83 with about 50 minutes of human takeovers in "
    "MetaDrive, where behavioral cloning reaches 0.01",
    "PVP (Peng et al., NeurIPS 2023): takeover with a gamepad or a wheel, about 1 hour of human time "
    "in MetaDrive",
    "PPL (NeurIPS 2025): success 0.76 with about 12 minutes of human time, against PVP's 0.46 at the "
    "same budget",
]
"""The field's human-in-the-loop anchors, as quoted in the issue (their settings and their numbers:
other simulators, tasks and success measures, not comparable one to one with time lasted here)."""


def merge_runs(runs: list[dict[str, Any]], dirs: list[Path]) -> list[str]:
    """Add the arms of the runs in ``dirs`` to ``runs`` (same sizes, matched by training seed).
    Returns the names of the shared models that were checked equal."""
    by_seed = {doc["mode_config"]["seed"]: doc for doc in runs}

    def sizes(doc: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in doc["mode_config"].items() if k not in SIZE_IGNORED}

    checked: list[str] = []
    for d in dirs:
        doc = json.loads((d / "results.json").read_text())
        seed = doc["mode_config"]["seed"]
        if seed not in by_seed:
            raise SystemExit(f"{d}: no run of training seed {seed} to add its arms to")
        base = by_seed[seed]
        if sizes(doc) != sizes(base):
            raise SystemExit(f"{d}: other sizes than the seed-{seed} run ({sizes(doc)} vs {sizes(base)})")
        for name, m in doc["models"].items():
            if name in base["models"]:
                ours = [t["time_lasted_s"] for t in m["test"]["trials"]]
                theirs = [t["time_lasted_s"] for t in base["models"][name]["test"]["trials"]]
                if ours != theirs:
                    raise SystemExit(
                        f"{d}: {name} is not the seed-{seed} run's model (test trials {ours} vs {theirs}): "
                        "the runs' arms would not pair"
                    )
                # bit for bit only on the same CPU extension (docs/benchmarks.md, Reproducibility)
                va, vb = m["train"]["val_loss"], base["models"][name]["train"]["val_loss"]
                same = "the same" if va == vb else f"{va:.10g} vs {vb:.10g}"
                checked.append(f"{name} (seed {seed}, validation loss {same})")
            else:
                base["models"][name] = m
        arms = base["mode_config"].get("arms", list(DEFAULT_ARMS))
        new = [a for a in doc["mode_config"]["arms"] if a not in arms]
        base["mode_config"] = {**base["mode_config"], "arms": [*arms, *new]}
        base.setdefault("merged", []).append(str(d))
    return checked


def seed_interval(diffs: list[float], n_boot: int = 4000) -> tuple[float, float]:
    """95% interval of the mean of per-seed mean differences, resampling seeds (seeded)."""
    x = np.asarray(diffs)
    boots = np.random.default_rng(0).choice(x, size=(n_boot, len(x)), replace=True).mean(axis=1)
    return float(np.percentile(boots, 2.5)), float(np.percentile(boots, 97.5))


def pool(runs: list[dict[str, Any]]) -> dict[str, Any]:
    arms: list[str] = []
    for doc in runs:
        arms += [a for a in doc["mode_config"].get("arms", DEFAULT_ARMS) if a not in arms]
    rounds = int(runs[0]["mode_config"]["rounds"])
    cells: dict[str, Any] = {}
    for arm in arms:
        for k in range(rounds + 1):
            have = [doc for doc in runs if f"{arm}-r{k}" in doc["models"]]
            if not have:
                continue
            ms = [doc["models"][f"{arm}-r{k}"] for doc in have]
            times = [[t["time_lasted_s"] for t in m["test"]["trials"]] for m in ms]
            at_cap = [sum(t["reason"] == "time_limit" for t in m["test"]["trials"]) for m in ms]
            flat = [t for ts in times for t in ts]
            cells[f"{arm}-r{k}"] = {
                "arm": arm,
                "round": k,
                "seeds": [doc["mode_config"]["seed"] for doc in have],
                "minutes": float(np.mean([m["minutes"] for m in ms])),
                "trials": len(flat),
                "time_mean": float(np.mean(flat)),
                "time_std": float(np.std(flat)),
                "at_cap": int(sum(at_cap)),
                "share_at_cap": float(sum(at_cap) / len(flat)),
                "at_cap_per_seed": at_cap,
                "per_seed_mean": [float(np.mean(ts)) for ts in times],
                "per_seed_times": times,
                "per_seed_at_cap": [[t["reason"] == "time_limit" for t in m["test"]["trials"]] for m in ms],
            }
    base = arms[0]
    for c in cells.values():
        ref = cells.get(f"{base}-r{c['round']}")
        if c["arm"] != base and ref is not None:
            c["vs_" + base] = paired(c, ref)
    return {
        "mode": runs[0]["mode"],
        "mode_config": {**runs[0]["mode_config"], "seed": None, "arms": arms},
        "seeds": [doc["mode_config"]["seed"] for doc in runs],
        "arms": arms,
        "base": base,
        "models": cells,
    }


def paired(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """Cell ``a`` against cell ``b`` on the seeds both have, trial by trial on the same tracks:
    mean difference of time lasted and of the share of trials at the cap, 95% over seeds."""
    common = [s for s in a["seeds"] if s in b["seeds"]]
    ia = [a["seeds"].index(s) for s in common]
    ib = [b["seeds"].index(s) for s in common]
    dt = [
        float(np.mean(np.subtract(a["per_seed_times"][i], b["per_seed_times"][j])))
        for i, j in zip(ia, ib, strict=True)
    ]
    dc = [
        float(np.mean(np.subtract(a["per_seed_at_cap"][i], b["per_seed_at_cap"][j], dtype=float)))
        for i, j in zip(ia, ib, strict=True)
    ]
    lo, hi = seed_interval(dt)
    clo, chi = seed_interval(dc)
    return {
        "seeds": common,
        "mean_diff_s": float(np.mean(dt)),
        "ci95_lo": lo,
        "ci95_hi": hi,
        "at_cap_diff": float(np.mean(dc)),
        "at_cap_ci95_lo": clo,
        "at_cap_ci95_hi": chi,
    }


def versus(pooled: dict[str, Any], arms: list[str]) -> list[dict[str, Any]]:
    """Each of ``arms`` against every other arm, round by round."""
    rows = []
    cells = pooled["models"]
    for arm in arms:
        for c in cells.values():
            if c["arm"] != arm:
                continue
            for other in pooled["arms"]:
                ref = cells.get(f"{other}-r{c['round']}")
                if other == arm or ref is None:
                    continue
                rows.append({"arm": arm, "other": other, "round": c["round"], **paired(c, ref)})
    return rows


def write(
    out: Path,
    dirs: list[Path],
    pooled: dict[str, Any],
    with_dirs: list[Path] | None = None,
    versus_arms: list[str] | None = None,
) -> None:
    out.mkdir(parents=True, exist_ok=True)
    mode, seeds, base = pooled["mode_config"], pooled["seeds"], pooled["base"]
    n_tracks, cap = mode["trials"], float(mode["cap_s"])
    rows = versus(pooled, versus_arms) if versus_arms else []
    (out / "summary.json").write_text(json.dumps({**pooled, "versus": rows}, indent=1))
    line_chart(
        out / "rounds.png",
        pooled,
        subtitle=f"{len(seeds)} training seeds x {n_tracks} held-out tracks, cap {cap:g} s; "
        "whisker: +/- std over all trials",
    )
    cmd = " ".join(str(d) for d in dirs)
    if with_dirs:
        cmd += " --with " + " ".join(str(d) for d in with_dirs)
    if versus_arms:
        cmd += " --versus " + ",".join(versus_arms)
    lines = [
        f"# On-policy rounds pooled over {len(seeds)} training seeds (`--{pooled['mode']}`)",
        "",
        "Runs: "
        + ", ".join(f"`{d}`" for d in [*dirs, *(with_dirs or [])])
        + f" (seeds {', '.join(map(str, seeds))}). "
        f"Every model is tested on the same {n_tracks} held-out tracks (cap {cap:g} s), so a trial "
        f"of one arm pairs with the same trial of another. Command: `python bench/rounds_summary.py "
        + cmd
        + f" --out {out}`.",
        "",
    ]
    if pooled.get("checked"):
        lines += [
            "The added runs' shared models were retrained and gave the same test trials as the runs they "
            "join: " + ", ".join(pooled["checked"]) + ".",
            "",
        ]
    lines += [
        "![rounds](rounds.png)",
        "",
        "| arm | round | seeds | minutes | time lasted (s), all trials | at cap "
        f"| at cap per seed (of {n_tracks}) "
        f"| vs {base}: mean diff (s), 95% over seeds |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in pooled["models"].values():
        vs = c.get("vs_" + base)
        cmp = "–" if not vs else f"{vs['mean_diff_s']:+.1f} [{vs['ci95_lo']:+.1f}, {vs['ci95_hi']:+.1f}]"
        lines.append(
            f"| {ARMS[c['arm']].label} | {c['round']} | {len(c['seeds'])} | {c['minutes']:.2f} | "
            f"{c['time_mean']:.1f} ± {c['time_std']:.1f} | "
            f"{c['at_cap']}/{c['trials']} ({c['share_at_cap']:.0%}) | "
            f"{' '.join(map(str, c['at_cap_per_seed']))} | {cmp} |"
        )
    lines += [
        "",
        "Round 0 of every corrected arm is the same model (the feedback arm's model 0), so its "
        "rows are equal. The interval resamples the seeds' mean differences (4,000 draws).",
    ]
    if rows:
        lines += [
            "",
            "## Paired differences",
            "",
            "Each arm against every other at the same round, on the seeds both have and the same test "
            "tracks: mean difference of time lasted per trial and of the share of trials at the cap, "
            "95% intervals resampling seeds.",
            "",
            "| arm | round | vs | seeds | time lasted diff (s) [95%] | at-cap share diff [95%] |",
            "|---|---|---|---|---|---|",
        ]
        for r in rows:
            if r["round"] == 0:
                continue  # model 0 is shared
            lines.append(
                f"| {r['arm']} | {r['round']} | {r['other']} | {len(r['seeds'])} | "
                f"{r['mean_diff_s']:+.1f} [{r['ci95_lo']:+.1f}, {r['ci95_hi']:+.1f}] | "
                f"{r['at_cap_diff']:+.0%} [{r['at_cap_ci95_lo']:+.0%}, {r['at_cap_ci95_hi']:+.0%}] |"
            )
    if any(a.startswith("live-") for a in pooled["arms"]):
        lines += [
            "",
            "## The field's anchors (their figures, in their settings)",
            "",
            *[f"- {a}." for a in ANCHORS],
            "",
            "They measure success rates on other simulators and tasks; they are quoted for the human "
            "minutes they needed, not as a like-for-like comparison with time lasted here. Minutes "
            "here are every engaged minute (demonstrations and whole drive-alongs).",
        ]
    notes = out / "interpretation.md"
    if notes.is_file():
        lines += ["", "## Interpretation", "", notes.read_text().strip()]
    (out / "summary.md").write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dirs", type=Path, nargs="+", help="bench/rounds.py output folders of one mode")
    ap.add_argument(
        "--with",
        dest="with_dirs",
        type=Path,
        nargs="+",
        default=[],
        help="output folders of another mode with the same sizes whose arms join the runs of their seeds",
    )
    ap.add_argument("--versus", default="", help="arms to compare with every other arm, comma-separated")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    runs = load_runs(args.dirs)
    checked = merge_runs(runs, args.with_dirs)
    pooled = {**pool(runs), "checked": checked}
    arms = [a.strip() for a in args.versus.split(",") if a.strip()]
    unknown = sorted(set(arms) - set(pooled["arms"]))
    if unknown:
        ap.error(f"--versus: {unknown} not among the runs' arms {pooled['arms']}")
    write(args.out, args.dirs, pooled, args.with_dirs, arms)
    print((args.out / "summary.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
