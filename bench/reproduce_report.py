"""The written report of bench/reproduce.py: report.md and its PNG charts, from results.json
alone (so ``reproduce.py --report`` rewrites them without running anything)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from backseat.experiments.machine import cpu_text
from backseat.experiments.report import fmt, interpretation, write_markdown
from bench.charts import bar_chart
from bench.reproduce_protocol import TEST_PRESET, VARIANTS
from bench.stats import paired

PAPER = {"scalar": 113.4, "bc": 72.3}
"""The paper's Figure 5: time lasted (s), mean over 3 training runs x 8 trials."""
PAPER_ERR = {"scalar": (113.4 - 7.3, 113.4 + 14.6), "bc": (72.3 - 67.1, 72.3 + 33.6)}


def aggregate(exp: dict[str, Any], variant: str, where: str) -> dict[str, Any] | None:
    """One variant's final runs (its chosen lr, every seed) on one test place: time lasted per
    seed and over trials, the other metrics' means, where trials failed, and each trial's time
    averaged over seeds (what the paired comparison pairs). None when nothing ran there."""
    lr = exp["selected_lr"].get(variant)
    runs = [
        r for r in exp["runs"] if r["variant"] == variant and r["lr"] == lr and where in r.get("test", {})
    ]
    if not runs:
        return None
    per_seed = [r["test"][where]["summary"]["time_lasted_s"]["mean"] for r in runs]
    trials = [t for r in runs for t in r["test"][where]["trials"]]
    locs: dict[str, int] = {}
    for t in trials:
        locs[t["location"]] = locs.get(t["location"], 0) + 1

    def mean(k: str) -> float:
        return float(np.mean([t[k] for t in trials]))

    times = np.array([t["time_lasted_s"] for t in trials])
    return {
        "variant": variant,
        "lr": lr,
        "seeds": len(runs),
        "trials": len(trials),
        "per_seed_time": per_seed,
        "time_mean": float(np.mean(per_seed)),
        "time_trial_std": float(times.std()),
        "time_seed_min": float(min(per_seed)),
        "time_seed_max": float(max(per_seed)),
        "lasted_cap_share": None,  # set by the report, which knows the cap
        "mean_abs_lateral_m": mean("mean_abs_lateral_m"),
        "smoothness": mean("smoothness"),
        "saturated_share": mean("saturated_share"),
        "distance_m": mean("distance_m"),
        "failures": locs,
        "cloning_error_deg": float(np.mean([r["cloning_error_deg"] or np.nan for r in runs])),
        "per_trial_time": [
            float(np.mean([r["test"][where]["trials"][i]["time_lasted_s"] for r in runs]))
            for i in range(min(len(r["test"][where]["trials"]) for r in runs))
        ],
    }


def _cap(mode: dict[str, Any], where: str) -> float:
    if "@" in where:
        return float(mode["condition_cap_s"])
    return float(mode["cap_s"] if where == TEST_PRESET else mode["unity_cap_s"])


def write_report(out: Path, doc: dict[str, Any]) -> None:
    mode = doc["mode_config"]
    lines = [f"# Reproduction of the paper's comparison — `--{doc['mode']}`", ""]
    status = "complete" if doc.get("complete") else "**PARTIAL (run still going or interrupted)**"
    lines += [
        f"Status: {status}; elapsed {doc.get('elapsed_s', 0) / 60:.1f} min; started {doc['started']}.",
        f"Machine: {cpu_text(doc['machine'])}, {doc['machine'].get('cpu_count')} cores, "
        f"torch {doc['machine']['torch']} ({doc['machine']['torch_threads']} threads), "
        f"CUDA: {doc['machine'].get('gpu', 'none')}.",
        "",
        f"Protocol: {mode['scale'] * 60:.0f} min of driving ({mode['scale']:.3g} × the paper's hour), "
        f"2 fps, flip augmentation, 85:15 block split; PilotNet; batch {mode['batch_size']}; "
        f"lr sweep {', '.join(f'{x:g}' for x in mode['lrs'])} (seed 0, chosen by time lasted on "
        f"{mode['tune_trials']} tuning tracks); seeds {list(mode['seeds'])} at the chosen lr. "
        f"Test: {mode['test_trials']} held-out `{TEST_PRESET}` tracks (evaluation split, never "
        f"recorded on), seeded disturbances, episode cap {mode['cap_s']:g} s, the same "
        f"tracks/starts/disturbances for every model; reneg-unity: {mode['unity_trials']} trials, "
        f"cap {mode['unity_cap_s']:g} s at the authors' 6.8 m/s.",
        "",
    ]
    refs = doc.get("references", {})
    if refs:
        lines += [
            "## Calibration (scripted, privileged policies)",
            "",
            "| policy | paper-like tracks: time lasted (s) | reneg-unity (s) | mean abs lateral (m) |",
            "|---|---|---|---|",
        ]
        for _key, r in refs.items():
            s = r["test"][TEST_PRESET]["summary"]
            u = r["test"].get("reneg-unity", {}).get("summary", {}).get("time_lasted_s")
            lines.append(
                f"| {r['label']} | {fmt(s['time_lasted_s']['mean'])} ± "
                f"{fmt(s['time_lasted_s']['std'])} | "
                f"{fmt(u['mean']) + ' ± ' + fmt(u['std']) if u else '–'} | "
                f"{fmt(s['mean_abs_lateral_m']['mean'], 2)} |"
            )
        lines.append("")
    for name, exp in doc["experiments"].items():
        title = {
            "synthetic": "Synthetic data (scripted demonstrators + synthetic backseat driver)",
            "authors": "The authors' real labels, replayed on reneg-unity",
        }.get(name, name)
        lines += [f"## {title}", ""]
        if exp.get("skipped"):
            lines += [f"Skipped: {exp['skipped']}", ""]
            continue
        a = exp.get("annotator")
        if a:
            lines += [
                f"Labeled by the synthetic backseat driver `{a.get('preset', 'calibrated')}` (gain "
                f"{a['gain']:g}, reaction delay {a['delay_s']:g} s, noise {a['noise_deg']:g}°; "
                "backseat.sim.labeler.LABELER_PRESETS).",
                "",
            ]
        if exp.get("data"):
            lines += [
                "Data (at 2 fps):",
                "",
                "| drive | min | frames | f>0 | f<0 | f>0 but abs c>5° (under-correcting) | mean f | "
                "mean abs c (deg) |",
                "|---|---|---|---|---|---|---|---|",
            ]
            for kind, s in exp["data"].items():
                lines.append(
                    f"| {kind} | {s['minutes']:.1f} | {s['frames_2fps']} | {s['positive']:.0%} | "
                    f"{s['negative']:.0%} | {s.get('positive_but_corrected', float('nan')):.0%} | "
                    f"{s['mean']:.2f} | {s['mean_abs_correction_deg']:.1f} |"
                )
            lines += [
                "",
                f"Each model trains until its validation loss stops improving (patience "
                f"{mode.get('patience')} epochs, best weights kept), at most {mode['epochs']} epochs or "
                f"{exp.get('optimizer_steps')} optimizer steps.",
                "",
            ]
        restarted = [r for r in exp["runs"] if r.get("restarts")]
        if restarted:
            lines += [
                "Collapses: the trainer started these runs over from fresh weights at half the lr "
                "after their network collapsed to a constant output: "
                + "; ".join(
                    f"{VARIANTS[r['variant']].label} lr {r['lr']:g} seed {r['seed']} at step "
                    + ", ".join(f"{x['step']:.0f}" for x in r["restarts"])
                    for r in restarted
                )
                + ".",
                "",
            ]
        places = list(dict.fromkeys(w for r in exp["runs"] for w in r.get("test", {})))
        wheres = [w for w in (TEST_PRESET, "reneg-unity") if w in places] + [w for w in places if "@" in w]
        by_where: dict[str, dict[str, dict[str, Any]]] = {}
        for where in wheres:
            aggs = [a for v in VARIANTS if (a := aggregate(exp, v, where)) is not None]
            if not aggs:
                continue
            cap = _cap(mode, where)
            for a in aggs:
                times = [
                    t["time_lasted_s"]
                    for r in exp["runs"]
                    if r["variant"] == a["variant"] and r["lr"] == a["lr"] and where in r.get("test", {})
                    for t in r["test"][where]["trials"]
                ]
                a["lasted_cap_share"] = float(np.mean([t >= cap - 1e-6 for t in times])) if times else None
            by_where[where] = {a["variant"]: a for a in aggs}
            paper_col = (
                name == "synthetic" and where == TEST_PRESET or name == "authors" and where == "reneg-unity"
            )
            lines += [
                f"### Test on {where}",
                "",
                "| model | lr | seeds × trials | time lasted (s): mean ± std over trials | min–max over "
                "seeds | at the cap | paper (s) | mean abs lateral (m) | smoothness (mean abs dθ) | "
                "saturated | cloning err (deg) | failures |",
                "|---|---|---|---|---|---|---|---|---|---|---|---|",
            ]
            for a in aggs:
                paper = PAPER.get(a["variant"]) if paper_col else None
                fails = (
                    ", ".join(f"{k}: {n}" for k, n in sorted(a["failures"].items()) if k != "none") or "none"
                )
                lines.append(
                    f"| {VARIANTS[a['variant']].label} | {a['lr']:g} | "
                    f"{a['seeds']} × {a['trials'] // a['seeds']} "
                    f"| {a['time_mean']:.1f} ± {a['time_trial_std']:.1f} | {a['time_seed_min']:.1f}–"
                    f"{a['time_seed_max']:.1f} | {fmt(a['lasted_cap_share'] * 100, 0)}% | {fmt(paper)} | "
                    f"{a['mean_abs_lateral_m']:.2f} | "
                    f"{a['smoothness']:.3f} | {a['saturated_share']:.1%} | {fmt(a['cloning_error_deg'])} | "
                    f"{fails} |"
                )
            lines.append("")
            by = by_where[where]
            for other in ("bc", "bc_optimal"):
                if other not in by or not by[other]["per_trial_time"]:
                    continue
                lines += [
                    "",
                    f"Paired against {VARIANTS[other].label} (by test trial, seeds averaged first):",
                    "",
                ]
                for v, a in by.items():
                    if v == other or len(a["per_trial_time"]) != len(by[other]["per_trial_time"]):
                        continue
                    # trials paired by track/start/disturbance seed, seeds averaged first
                    p = paired(a["per_trial_time"], by[other]["per_trial_time"])
                    ratio = (
                        a["time_mean"] / by[other]["time_mean"] if by[other]["time_mean"] else float("nan")
                    )
                    lines.append(
                        f"- {VARIANTS[v].label} − {VARIANTS[other].label}: {p['mean_diff_s']:+.1f} s "
                        f"({ratio:.2f}×; 95% bootstrap CI {p['ci95_lo']:+.1f} to {p['ci95_hi']:+.1f}); "
                        f"longer on {p['wins']}, shorter on {p['losses']}, equal on {p['ties']} trials."
                    )
            chart = f"{name}-{where}.png"
            ref_lines: list[tuple[float, str]] = [(cap, f"episode cap {cap:g} s")]
            bar_chart(
                out / chart,
                title=f"{title.split(' (')[0]}: time lasted on {where}",
                ylabel="time lasted (s)",
                labels=[VARIANTS[a["variant"]].label for a in aggs],
                values=[a["time_mean"] for a in aggs],
                err_lo=[a["time_seed_min"] for a in aggs],
                err_hi=[a["time_seed_max"] for a in aggs],
                points=[a["per_seed_time"] for a in aggs],
                hlines=ref_lines,
                note=f"{aggs[0]['trials'] // max(aggs[0]['seeds'], 1)} trials per "
                f"seed, disturbances on; bars are not comparable with the paper's Unity seconds",
            )
            lines += ["", f"![{name} {where}]({chart})", ""]
        conds = [w for w in by_where if "@" in w]
        if conds:
            base = by_where.get(TEST_PRESET, {})
            lines += [
                "### Every model on every test condition (mean time lasted, s; cap "
                f"{mode['condition_cap_s']:g} s; the paper's ordering is scalar > BC)",
                "",
                "| model | " + " | ".join([TEST_PRESET] + [w.split("@")[1] for w in conds]) + " |",
                "|---|" + "---|" * (len(conds) + 1),
            ]
            for v in VARIANTS:
                cells = [fmt(base[v]["time_mean"]) if v in base else "–"]
                cells += [fmt(by_where[w][v]["time_mean"]) if v in by_where[w] else "–" for w in conds]
                lines.append(f"| {VARIANTS[v].label} | " + " | ".join(cells) + " |")
            lines.append("")
            for w in [TEST_PRESET, *conds]:
                b = by_where.get(w, {})
                if "scalar" in b and "bc" in b and b["bc"]["time_mean"]:
                    order = (
                        "scalar > BC (the paper's)"
                        if b["scalar"]["time_mean"] > b["bc"]["time_mean"]
                        else "BC ≥ scalar"
                    )
                    lines.append(
                        f"- {w}: {order}, scalar/BC = {b['scalar']['time_mean'] / b['bc']['time_mean']:.2f}×"
                    )
            lines.append("")
        sweep = [r for r in exp["runs"] if "tune" in r]
        if sweep:
            lines += [
                "LR sweep (seed 0; tuning tracks, not the test tracks):",
                "",
                "| model | lr | tune time (s) | val loss | cloning err (deg) | train s | samples/s |",
                "|---|---|---|---|---|---|---|",
            ]
            for r in sweep:
                t = r["tune"]["summary"]["time_lasted_s"]
                chosen = " (chosen)" if exp["selected_lr"].get(r["variant"]) == r["lr"] else ""
                lines.append(
                    f"| {VARIANTS[r['variant']].label} | {r['lr']:g}{chosen} | {t['mean']:.1f} ± "
                    f"{t['std']:.1f} | {fmt(r['val_loss'], 4)} | {fmt(r['cloning_error_deg'])} | "
                    f"{r['train_s']:.0f} | {r['samples_per_s']:.0f} |"
                )
            lines.append("")
    bar_chart(
        out / "paper.png",
        title="The paper (Unity, Inception v3): time lasted",
        ylabel="time lasted (s)",
        labels=["Scalar (ReNeg)", "Behavioral cloning"],
        values=[PAPER["scalar"], PAPER["bc"]],
        err_lo=[PAPER_ERR["scalar"][0], PAPER_ERR["bc"][0]],
        err_hi=[PAPER_ERR["scalar"][1], PAPER_ERR["bc"][1]],
        note="Figure 5 of the paper: 3 training runs x 8 trials; whiskers as published",
    )
    lines += ["For comparison, the paper's Figure 5 redrawn: ![paper](paper.png)", ""]
    write_markdown(out / "report.md", lines + interpretation(out))
