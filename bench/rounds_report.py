"""The written report of bench/rounds.py: report.md and rounds.png, from results.json alone
(so ``rounds.py --report`` rewrites them without running anything)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

from backseat.experiments.machine import cpu_text
from backseat.experiments.report import fmt, interpretation, write_markdown
from backseat.nets import NET_DEFAULTS
from bench.charts import PALETTE, bgr, nice_ticks, text
from bench.reproduce_protocol import TEST_SEED
from bench.rounds_protocol import ARMS, DEFAULT_ARMS, OFFLINE_BEST


def series(doc: dict[str, Any]) -> dict[str, list[dict[str, Any]]]:
    arms = doc["mode_config"].get("arms", DEFAULT_ARMS)
    out: dict[str, list[dict[str, Any]]] = {arm: [] for arm in arms}
    for m in doc["models"].values():
        if m["arm"] in out:  # feedback-r0 is every mode's model 0, also where feedback does not run
            out[m["arm"]].append(m)
    for arm in out:
        out[arm].sort(key=lambda m: m["round"])
    return out


def line_chart(
    path: Path, doc: dict[str, Any], width: int = 900, height: int = 580, subtitle: str | None = None
) -> None:
    """Time lasted per round against minutes of driving, one line per arm (mean, whisker ±
    std over trials unless ``subtitle`` says otherwise), with the episode cap dashed."""
    cap = float(doc["mode_config"]["cap_s"])
    ser = series(doc)
    xs = [m["minutes"] for ms in ser.values() for m in ms]
    xmax = max(xs) * 1.05 if xs else 1.0
    xt = nice_ticks(xmax, 8)
    yt = nice_ticks(cap * 1.05)
    extra = 18 * max(0, len(ser) - 4)  # room for a longer legend below the axis label
    height += extra
    img = np.full((height, width, 3), 255, np.uint8)
    left, right, top, bottom = 80, 30, 60, 130 + extra
    pw, ph = width - left - right, height - top - bottom

    def px(x: float, y: float) -> tuple[int, int]:
        return (
            int(round(left + pw * x / xt[-1])),
            int(round(top + ph * (1 - max(0.0, min(y, yt[-1])) / yt[-1]))),
        )

    text(
        img,
        "On-policy rounds: time lasted vs minutes of labeled driving",
        (width // 2, 22),
        0.6,
        thick=2,
        anchor="center",
    )
    text(
        img,
        subtitle
        or f"{doc['mode_config']['trials']} held-out eval-split paper-like tracks, cap {cap:g} s; "
        "whisker: +/- std over trials",
        (width // 2, 44),
        0.42,
        (90, 90, 90),
        anchor="center",
    )
    for tv in yt:
        y = px(0, tv)[1]
        cv2.line(img, (left, y), (left + pw, y), (225, 225, 225), 1)
        text(img, f"{tv:g}", (left - 8, y), 0.42, anchor="right")
    for tv in xt:
        x = px(tv, 0)[0]
        cv2.line(img, (x, top), (x, top + ph), (235, 235, 235), 1)
        text(img, f"{tv:g}", (x, top + ph + 14), 0.42, anchor="center")
    cv2.line(img, (left, top), (left, top + ph), (60, 60, 60), 1)
    cv2.line(img, (left, top + ph), (left + pw, top + ph), (60, 60, 60), 1)
    text(
        img,
        "minutes of driving in the training data (demonstrations + rollouts)",
        (left + pw // 2, top + ph + 36),
        0.45,
        anchor="center",
    )
    text(img, "time lasted (s)", (10, top - 16), 0.45)
    y = px(0, cap)[1]
    for x in range(left, left + pw, 14):
        cv2.line(img, (x, y), (min(x + 7, left + pw), y), (90, 90, 90), 1)
    text(img, f"cap {cap:g} s", (left + pw - 4, y - 9), 0.4, (90, 90, 90), anchor="right")
    for i, (arm, ms) in enumerate(ser.items()):
        colour = bgr(PALETTE[i])
        off = (i - 1) * 4  # a few pixels apart so overlapping points stay visible
        pts = [(px(m["minutes"], m["time_mean"])[0] + off, px(m["minutes"], m["time_mean"])[1]) for m in ms]
        for a, b in zip(pts, pts[1:], strict=False):
            cv2.line(img, a, b, colour, 2, cv2.LINE_AA)
        for m, p in zip(ms, pts, strict=True):
            lo = px(0, m["time_mean"] - m["time_std"])[1]
            hi = px(0, m["time_mean"] + m["time_std"])[1]
            cv2.line(img, (p[0], lo), (p[0], hi), colour, 1)
            cv2.circle(img, p, 5, colour, -1)
        ly = height - 14 - 18 * (len(ser) - 1 - i)
        cv2.line(img, (left + 10, ly), (left + 40, ly), colour, 2)
        text(img, ARMS[arm].label, (left + 48, ly), 0.45)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), img):
        raise OSError(f"{path}: could not write the PNG")


def write_report(out: Path, doc: dict[str, Any]) -> None:
    mode = doc["mode_config"]
    cap = float(mode["cap_s"])
    ser = series(doc)
    line_chart(out / "rounds.png", doc)
    lines = [
        f"# On-policy rounds (`bench/rounds.py --{doc['mode']}`)",
        "",
        f"Started {doc['started']}; {doc.get('elapsed_s', 0) / 60:.1f} min so far"
        + ("" if doc.get("complete") else " (**incomplete**: the run is still going or was interrupted)")
        + f". Machine: {cpu_text(doc['machine'])}, {doc['machine'].get('cpu_count')} cores "
        f"(shared), torch {doc['machine'].get('torch')} on {doc['machine'].get('torch_threads')} thread(s).",
        "",
        "Commands (in order): " + "; ".join(f"`{c}`" for c in doc.get("commands", [])) + ".",
        "",
        "## Protocol (fixed before the run)",
        "",
        f"- Round 0: {mode['demo_minutes']:g} min of scripted demonstrations (optimal, swerve and "
        "lane-change drives in the paper's proportions) on training-split `paper-like` tracks, "
        "labeled by the synthetic backseat driver; model 0 trained with the `corrected` loss.",
        f"- {mode['rounds']} rounds after it. Round k rolls out model k−1 for "
        f"{mode['rollout_minutes']:.3g} min on new training-split tracks "
        f"({mode['rollout_segment_s']:g} s per track), the car put back on the road after each "
        "failure; the rollouts join the data and "
        "the model is retrained from scratch on every round so far.",
        "- Arms at the same minutes per round: "
        + "; ".join(f"**{arm}**: {ARMS[arm].protocol}" for arm in mode.get("arms", DEFAULT_ARMS))
        + ". Every corrected arm's round 0 is the feedback arm's model 0."
        + (
            " **demos** was added after the first (seed 0) run, as a control."
            if mode["name"] == "standard"
            else " All fixed before the run."
        ),
        f"- Training: core `Trainer`, PilotNet, lr {NET_DEFAULTS['pilotnet'].lr:g} (the network's "
        f"default, no sweep), batch {mode['batch_size']}, at most {mode['epochs']} epochs / "
        f"{mode['max_steps']} steps, patience {mode['patience']}, best weights kept; one training "
        f"seed ({mode['seed']}).",
        f"- Test: {mode['trials']} trials on held-out evaluation-split `paper-like` tracks, cap "
        f"{cap:g} s, seed {TEST_SEED} (the same tracks, starts and disturbances for every model).",
        f"- Target: ≥ 90% of trials at the cap with ≤ {OFFLINE_BEST['minutes'] / 2:g} min of driving "
        f"(half of the ~{OFFLINE_BEST['minutes']:g} min of the offline benchmark, whose best model "
        f"lasted {OFFLINE_BEST['time_s']} s).",
        "",
        "## Results",
        "",
        "![rounds](rounds.png)",
        "",
        "| arm | round | minutes of driving | train examples | steps (best) | val loss | time lasted (s) "
        "| at cap | mean abs lateral (m) | smoothness | rollout interventions / min | train + eval (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for arm, ms in ser.items():
        for m in ms:
            tr = m["train"]
            ro = m.get("rollout")
            same = f" (= {m['same_as']})" if m.get("same_as") else ""
            lines.append(
                f"| {ARMS[arm].label} | {m['round']}{same} | {m['minutes']:.2f} | {tr['train_examples']} | "
                f"{tr['steps']} ({tr['best_step']}) | {fmt(tr['val_loss'], 4)} | {m['time_mean']:.1f} ± "
                f"{m['time_std']:.1f} | {m['share_at_cap']:.0%} | "
                f"{m['test']['summary']['mean_abs_lateral_m']['mean']:.2f} | "
                f"{m['test']['summary']['smoothness']['mean']:.4f} | "
                f"{_rollout_cell(ro)} | "
                f"{m['train_wall_s']:.0f} + {m['eval_wall_s']:.0f} |"
            )
    lines += [
        "",
        "Time lasted: mean ± std over the test trials (one training seed per model). Smoothness: "
        "mean |Δθ̂| per step. Rollout interventions / min: how often model k−1 left the road "
        "while its round-k data was recorded; for live rounds also the intervener's takeovers per "
        "minute and the share of frames it steered (minutes of driving: every engaged minute, the "
        "whole drive-along).",
        "",
        "Time lasted per test trial (s):",
        "",
    ]
    for arm, ms in ser.items():
        for m in ms:
            per = ", ".join(f"{t['time_lasted_s']:.1f}" for t in m["test"]["trials"])
            lines.append(f"- {arm} round {m['round']}: {per}")
    lines.append("")
    lines += ["## Target", ""]
    for arm, ms in ser.items():
        hit = [m for m in ms if m["share_at_cap"] >= 0.9]
        if hit:
            m = min(hit, key=lambda m: m["minutes"])
            ok = m["minutes"] <= OFFLINE_BEST["minutes"] / 2
            lines.append(
                f"- {ARMS[arm].label}: first ≥ 90% at cap at round {m['round']} with {m['minutes']:.2f} min "
                f"({m['time_mean']:.1f} s) — target "
                f"{'met' if ok else 'not met (more than half the minutes)'}."
            )
        elif ms:
            best = max(ms, key=lambda m: m["time_mean"])
            lines.append(
                f"- {ARMS[arm].label}: never ≥ 90% at cap; best {best['time_mean']:.1f} s "
                f"({best['share_at_cap']:.0%} at cap) at round {best['round']} with "
                f"{best['minutes']:.2f} min — target not met."
            )
    lines.append("")
    write_markdown(out / "report.md", lines + interpretation(out))


def _rollout_cell(ro: dict[str, Any] | None) -> str:
    if not ro:
        return "–"
    if "takeovers_per_min" not in ro:
        return str(ro["interventions_per_min"])
    return (
        f"{ro['interventions_per_min']} (takeovers {ro['takeovers_per_min']}/min, "
        f"{ro['takeover_share']:.0%} of frames steered by the intervener)"
    )
