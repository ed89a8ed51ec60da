"""Validate the replay evaluation (backseat/replay.py) where the truth is known: drives recorded
in the built-in simulator with a camera *other than* the training default, with per-frame
pitch jitter that the replay does not know about (so a good score cannot come from the replay
and the recorder sharing one renderer).

    .venv/bin/python bench/replay_validation.py            # ~1 h on 2 loaded cores
    .venv/bin/python bench/replay_validation.py --resume   # keeps the models already measured
    .venv/bin/python bench/replay_validation.py --quick    # a minute: every step on tiny budgets

(a) View synthesis: the view synthesized from a recorded frame at lateral offsets up to ±1 m and
    heading errors up to ±10°, against the simulator's true render there (with the same
    jitter): PSNR and SSIM on the road region (below the horizon), and the same for the
    recorded frame used unwarped, as the baseline.
(b) Ranking: models of clearly different quality (losses, training budgets, seeds) trained on
    the paper's drive mix recorded with that camera; each one's replay autonomy on held-out
    recorded drives against its true closed-loop time lasted in the simulator with that
    camera. Spearman rho, and a scatter plot.

Writes results.json (after every model), report.md and PNGs into --out
(default bench/results/replay-validation). Test conditions are fixed above ``main``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from backseat.drive import Drive  # noqa: E402
from backseat.evaluate import evaluate  # noqa: E402
from backseat.experiments.demos import PAPER_MINUTES, record_demo_mix  # noqa: E402
from backseat.experiments.parts import Part, Render, feedback_parts  # noqa: E402
from backseat.experiments.results import write_results  # noqa: E402
from backseat.experiments.training import policy_of  # noqa: E402
from backseat.replay import RecordedDrive, ViewSynthesizer, pool, replay  # noqa: E402
from backseat.sim.camera import Camera, CameraParams  # noqa: E402
from backseat.sim.demonstrators import OptimalDriver  # noqa: E402
from backseat.sim.env import LaneFollowEnv  # noqa: E402
from backseat.sim.record import record  # noqa: E402
from bench.charts import PALETTE, bgr, nice_ticks, text  # noqa: E402
from bench.machine import ROOT, machine  # noqa: E402
from bench.reproduce import datasets, train_run  # noqa: E402
from bench.reproduce_protocol import MODES as REPRODUCE_MODES  # noqa: E402
from bench.reproduce_protocol import TEST_PRESET, TEST_SEED, VARIANTS  # noqa: E402
from bench.stats import spearman  # noqa: E402

# ---- the test conditions, fixed before the first run ------------------------------------------
CAMERA = CameraParams(width=160, height=120, hfov_deg=90.0, height_m=1.0, pitch_deg=10.0, forward_m=1.2)
"""Wider, lower and tilted further down than the default (70°, 1.3 m, 6°): Donkeycar-like."""
JITTER_STD_DEG = 0.5
"""Stationary std of the body's pitch (AR(1)), unknown to the replay."""
JITTER_TAU_S = 0.5
HELD_OUT_TRACKS = tuple(1_500_000 + k for k in range(6))
"""Evaluation-split tracks of the recorded held-out drives (the closed-loop trials draw theirs
from the same split with TEST_SEED)."""
SHIFTS = (
    [(d, 0.0) for d in (-1.0, -0.5, -0.25, 0.25, 0.5, 1.0)]
    + [(0.0, p) for p in (-10.0, -5.0, -2.0, 2.0, 5.0, 10.0)]
    + [(d, p) for d in (-1.0, 1.0) for p in (-10.0, 10.0)]
    + [(d, p) for d in (-0.5, 0.5) for p in (-5.0, 5.0)]
)
"""(lateral m, heading °) of part (a)."""


@dataclass(frozen=True)
class ModelSpec:
    name: str
    variant: str
    max_steps: int
    seed: int = 0


MODELS = [
    ModelSpec("corrected-300", "corrected", 300),
    ModelSpec("corrected-300-s1", "corrected", 300, 1),
    ModelSpec("corrected-120", "corrected", 120),
    ModelSpec("corrected-60", "corrected", 60),
    ModelSpec("corrected-20", "corrected", 20),
    ModelSpec("corrected-5", "corrected", 5),
    ModelSpec("bc-300", "bc", 300),
    ModelSpec("bc-120", "bc", 120),
    ModelSpec("bc-60", "bc", 60),
    ModelSpec("bc_optimal-300", "bc_optimal", 300),
    ModelSpec("scalar-300", "scalar", 300),
    ModelSpec("scalar_alpha0-300", "scalar_alpha0", 300),
    ModelSpec("regression_all-300", "regression_all", 300),
    ModelSpec("weighted-300", "weighted", 300),
]


@dataclass(frozen=True)
class Mode:
    name: str
    train_minutes: float
    """Minutes of the paper's drive mix recorded for training (its proportions)."""
    segment_s: float
    held_out_drives: int
    held_out_s: float
    frames_a: int
    """Recorded frames part (a) synthesizes from."""
    trials: int
    cap_s: float
    models: tuple[ModelSpec, ...]
    step_scale: float = 1.0


MODES = {
    "standard": Mode("standard", 10.0, 60.0, 4, 60.0, 60, 8, 60.0, tuple(MODELS)),
    "quick": Mode("quick", 0.5, 10.0, 2, 6.0, 4, 1, 3.0, tuple(MODELS[:3]), step_scale=0.01),
}


# ---- recording with the jittered camera -------------------------------------------------------
def pitch_jitter(n: int, fps: float, seed: int) -> np.ndarray:
    """(n,) degrees: an AR(1) process with std JITTER_STD_DEG and correlation time JITTER_TAU_S."""
    rng = np.random.default_rng(seed)
    a = math.exp(-1.0 / (fps * JITTER_TAU_S))
    out = np.empty(n)
    x = rng.normal(0, JITTER_STD_DEG)
    for i in range(n):
        out[i] = x
        x = a * x + JITTER_STD_DEG * math.sqrt(1 - a * a) * rng.standard_normal()
    return out


def render_jittered(env: LaneFollowEnv, drive: Drive, idx: np.ndarray, jitter: np.ndarray) -> np.ndarray:
    """Frames ``idx`` of ``drive`` as the camera saw them with the body pitched by ``jitter``."""
    assert env.camera is not None
    out = np.empty((len(idx), CAMERA.height, CAMERA.width, 3), np.uint8)
    for k, i in enumerate(idx):
        cam = Camera(env.camera.roadmap, replace(CAMERA, pitch_deg=CAMERA.pitch_deg + float(jitter[i])))
        out[k] = cam.render(*(float(v) for v in drive.pose[i]))
    return out


def record_training(mode: Mode) -> list[Part]:
    """The paper's drive mix with CAMERA, labeled by the synthetic backseat driver; each
    segment's frames rendered with its own pitch jitter."""

    def jittered(env: LaneFollowEnv, d: Drive, n: int) -> Render:
        jit = pitch_jitter(len(d), env.fps, seed=10_000 + n)
        return lambda dr, idx: render_jittered(env, dr, idx, jit)

    scale = mode.train_minutes / sum(PAPER_MINUTES.values())
    return feedback_parts(record_demo_mix(scale, mode.segment_s, camera=CAMERA, render=jittered))


@dataclass
class HeldOut:
    drive: Drive
    frames: np.ndarray
    jitter: np.ndarray
    env: LaneFollowEnv


def record_held_out(mode: Mode) -> list[HeldOut]:
    """Optimal driving on held-out tracks, every frame, with jitter."""
    out = []
    for k, seed in enumerate(HELD_OUT_TRACKS[: mode.held_out_drives]):
        env = LaneFollowEnv(
            track=TEST_PRESET, track_seed=seed, split="eval", time_limit_s=mode.held_out_s + 1, camera=CAMERA
        )
        d = record(OptimalDriver(), env=env, seconds=mode.held_out_s, seed=500 + k, frames=False)
        jit = pitch_jitter(len(d), env.fps, seed=20_000 + k)
        out.append(HeldOut(d, render_jittered(env, d, np.arange(len(d)), jit), jit, env))
    return out


# ---- (a) the synthesized view against the truth -----------------------------------------------
def ssim(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    """Wang et al. (2004) SSIM on luminance, Gaussian window σ = 1.5, averaged over ``mask``."""
    x = cv2.cvtColor(a, cv2.COLOR_RGB2GRAY).astype(np.float64)
    y = cv2.cvtColor(b, cv2.COLOR_RGB2GRAY).astype(np.float64)
    c1, c2 = (0.01 * 255) ** 2, (0.03 * 255) ** 2

    def blur(z: np.ndarray) -> np.ndarray:
        return cv2.GaussianBlur(z, (11, 11), 1.5)

    mx, my = blur(x), blur(y)
    sxx, syy, sxy = blur(x * x) - mx * mx, blur(y * y) - my * my, blur(x * y) - mx * my
    s = ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx * mx + my * my + c1) * (sxx + syy + c2))
    return float(s[mask].mean())


def psnr(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    err = float(((a.astype(np.float64) - b.astype(np.float64)) ** 2)[mask].mean())
    return 99.0 if err == 0 else 10 * math.log10(255.0**2 / err)


def road_mask(synth: ViewSynthesizer) -> np.ndarray:
    """Rows below the nominal horizon, with a two-row margin for the jitter."""
    horizon = synth.cy - synth.f * math.tan(synth.pitch)
    m = np.zeros((CAMERA.height, CAMERA.width), bool)
    m[int(math.ceil(horizon + 2 * JITTER_STD_DEG / CAMERA.hfov_deg * CAMERA.width)) + 2 :] = True
    return m


def view_table(held: list[HeldOut], mode: Mode) -> tuple[list[dict[str, Any]], np.ndarray]:
    synth = ViewSynthesizer(CAMERA)
    mask = road_mask(synth)
    rows: dict[tuple[float, float], dict[str, list[float]]] = {}
    per_drive = max(1, mode.frames_a // len(held))
    example = None
    for h in held:
        for i in np.linspace(0, len(h.drive) - 1, per_drive).round().astype(int):
            x, y, yaw = (float(v) for v in h.drive.pose[i])
            assert h.env.camera is not None
            cam = Camera(
                h.env.camera.roadmap, replace(CAMERA, pitch_deg=CAMERA.pitch_deg + float(h.jitter[i]))
            )
            for dl, dp in SHIFTS:
                truth = cam.render(x - dl * math.sin(yaw), y + dl * math.cos(yaw), yaw + math.radians(dp))
                view, miss = synth.render(h.frames[i], dl, math.radians(dp))
                r = rows.setdefault((dl, dp), {k: [] for k in ("psnr", "ssim", "psnr0", "ssim0", "miss")})
                r["psnr"].append(psnr(view, truth, mask))
                r["ssim"].append(ssim(view, truth, mask))
                r["psnr0"].append(psnr(h.frames[i], truth, mask))
                r["ssim0"].append(ssim(h.frames[i], truth, mask))
                r["miss"].append(miss)
                if example is None and (dl, dp) == (1.0, 10.0):
                    example = np.hstack([h.frames[i], view, truth])
    table = [
        {
            "lateral_m": dl,
            "heading_deg": dp,
            "frames": len(r["psnr"]),
            "psnr_db": float(np.mean(r["psnr"])),
            "ssim": float(np.mean(r["ssim"])),
            "psnr_unwarped_db": float(np.mean(r["psnr0"])),
            "ssim_unwarped": float(np.mean(r["ssim0"])),
            "uncovered_share": float(np.mean(r["miss"])),
        }
        for (dl, dp), r in rows.items()
    ]
    assert example is not None
    return table, example


# ---- (b) the models ------------------------------------------------------------------------
def measure_model(spec: ModelSpec, data: Any, held: list[HeldOut], mode: Mode, out: Path) -> dict[str, Any]:
    rmode = REPRODUCE_MODES["standard"]
    steps = max(1, int(round(spec.max_steps * mode.step_scale)))
    rmode = replace(rmode, max_steps=steps, patience=None if steps < 200 else rmode.patience)
    weights = out / "models" / f"{spec.name}.pt"
    t0 = time.perf_counter()
    lr = 1e-3
    trainer, rec = train_run(spec.variant, lr, spec.seed, data, rmode, "cpu")
    rec.pop("history", None)
    weights.parent.mkdir(parents=True, exist_ok=True)
    (weights.parent / ".gitignore").write_text("*\n")
    torch.save(trainer.net.state_dict(), weights)
    policy = policy_of(trainer)
    train_s = time.perf_counter() - t0
    ev = evaluate(
        policy,
        trials=mode.trials,
        seed=TEST_SEED,
        track=TEST_PRESET,
        split="eval",
        time_limit_s=mode.cap_s,
        camera=CAMERA,
    )
    times = [t.time_lasted_s for t in ev.trials]
    eval_s = time.perf_counter() - t0 - train_s
    drives = [RecordedDrive(h.frames, h.drive.theta, h.drive.speed, h.drive.t) for h in held]
    results = replay(policy.steer_batch, drives, camera=CAMERA, vehicle=held[0].env.vehicle)
    replay_s = time.perf_counter() - t0 - train_s - eval_s
    return {
        **asdict(spec),
        "train": rec,
        "closed_loop": {
            "time_lasted_mean_s": float(np.mean(times)),
            "time_lasted_s": times,
            "at_cap": int(sum(t.reason == "time_limit" for t in ev.trials)),
            "trials": len(times),
        },
        "replay": pool(results),
        "replay_per_drive": [r.summary() for r in results],
        "wall_s": {"train": round(train_s, 1), "closed_loop": round(eval_s, 1), "replay": round(replay_s, 1)},
    }


def rank_summary(models: dict[str, Any]) -> dict[str, Any]:
    ms = list(models.values())
    truth = [m["closed_loop"]["time_lasted_mean_s"] for m in ms]
    out: dict[str, Any] = {"models": len(ms)}
    if len(ms) >= 3:
        out["spearman_autonomy"] = spearman([m["replay"]["autonomy_pct"] for m in ms], truth)
        out["spearman_neg_interventions_per_km"] = spearman(
            [-m["replay"]["interventions_per_km"] for m in ms], truth
        )
        out["spearman_neg_mean_abs_offset"] = spearman([-m["replay"]["mean_abs_offset_m"] for m in ms], truth)
    return out


def scatter(path: Path, models: dict[str, Any], cap_s: float, rho: float | None) -> None:
    w, hgt, left, right, top, bottom = 900, 600, 80, 200, 60, 70
    img = np.full((hgt, w, 3), 255, np.uint8)
    pw, ph = w - left - right, hgt - top - bottom
    xt, yt = nice_ticks(cap_s), [0.0, 20.0, 40.0, 60.0, 80.0, 100.0]

    def px(x: float, y: float) -> tuple[int, int]:
        return int(left + pw * x / xt[-1]), int(top + ph * (1 - y / 100.0))

    title = "Replay autonomy vs closed-loop time lasted"
    text(
        img,
        title + (f"  (Spearman rho = {rho:.2f})" if rho is not None else ""),
        (w // 2, 22),
        0.6,
        thick=2,
        anchor="center",
    )
    for v in xt:
        x, _ = px(v, 0)
        cv2.line(img, (x, top), (x, top + ph), (230, 230, 230), 1)
        text(img, f"{v:g}", (x, top + ph + 14), 0.42, anchor="center")
    for v in yt:
        _, y = px(0, v)
        cv2.line(img, (left, y), (left + pw, y), (230, 230, 230), 1)
        text(img, f"{v:g}", (left - 8, y), 0.42, anchor="right")
    cv2.rectangle(img, (left, top), (left + pw, top + ph), (60, 60, 60), 1)
    text(
        img,
        "time lasted in the simulator, mean over trials (s)",
        (left + pw // 2, hgt - 22),
        0.45,
        anchor="center",
    )
    text(img, "replay autonomy (%)", (8, top - 20), 0.45)
    for k, (name, m) in enumerate(models.items()):
        colour = bgr(PALETTE[k % len(PALETTE)])
        x, y = px(m["closed_loop"]["time_lasted_mean_s"], m["replay"]["autonomy_pct"])
        cv2.circle(img, (x, y), 6, colour, -1, cv2.LINE_AA)
        text(img, name, (left + pw + 14, top + 10 + 18 * k), 0.4, colour)
        cv2.circle(img, (left + pw + 8, top + 10 + 18 * k), 4, colour, -1, cv2.LINE_AA)
    cv2.imwrite(str(path), img)


def write_report(out: Path, doc: dict[str, Any]) -> None:
    lines = [
        "# Replay evaluation, validated in the simulator",
        "",
        f"Written by `bench/replay_validation.py --{doc['mode']}` on {doc['started']} "
        f"({doc['machine'].get('cpu_count')} CPUs, load {doc['machine'].get('load_average')} at the start); "
        f"{'complete' if doc.get('complete') else 'in progress'}, {doc.get('elapsed_s', 0) / 60:.0f} min.",
        "",
        f"Camera: {CAMERA.width}×{CAMERA.height}, {CAMERA.hfov_deg:g}° horizontal field of view, "
        f"{CAMERA.height_m:g} m high, pitched {CAMERA.pitch_deg:g}° down (the training default is "
        f"70°, 1.3 m, 6°); every recorded frame has body-pitch jitter (AR(1), std {JITTER_STD_DEG}°, "
        f"{JITTER_TAU_S} s) that the replay does not know about.",
        "",
        "## (a) The synthesized view against the simulator's true render",
        "",
        "Road region (below the horizon). *Unwarped*: the recorded frame used as it is, the baseline. "
        "*Uncovered*: share of the synthesized view's pixels outside the recorded frame, filled by "
        "replicating the frame's edge.",
        "",
        "| lateral (m) | heading (°) | frames | PSNR (dB) | SSIM | PSNR unwarped | SSIM unwarped "
        "| uncovered |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in doc.get("views", []):
        lines.append(
            f"| {r['lateral_m']:+g} | {r['heading_deg']:+g} | {r['frames']} | {r['psnr_db']:.1f} "
            f"| {r['ssim']:.3f} "
            f"| {r['psnr_unwarped_db']:.1f} | {r['ssim_unwarped']:.3f} | {r['uncovered_share']:.1%} |"
        )
    lines += ["", "![recorded, synthesized at +1 m and +10°, true render](view_example.png)", ""]
    rank = doc.get("ranking", {})
    lines += [
        "## (b) Replay autonomy against closed-loop time lasted",
        "",
        f"{rank.get('models', 0)} models. Closed loop: {doc['mode_config']['trials']} trials of at most "
        f"{doc['mode_config']['cap_s']:g} s on evaluation-split {TEST_PRESET} tracks with the same camera. "
        f"Replay: {doc['mode_config']['held_out_drives']} recorded drives of "
        f"{doc['mode_config']['held_out_s']:g} s "
        "of optimal driving on other held-out tracks, 1 m bound, 6 s per intervention.",
        "",
    ]
    if "spearman_autonomy" in rank:
        lines += [
            f"- Spearman ρ, replay autonomy vs time lasted: **{rank['spearman_autonomy']:.2f}**",
            f"- ρ, −interventions/km vs time lasted: {rank['spearman_neg_interventions_per_km']:.2f}",
            f"- ρ, −mean |offset| vs time lasted: {rank['spearman_neg_mean_abs_offset']:.2f}",
            "",
        ]
    lines += [
        "![scatter](scatter.png)",
        "",
        "| model | closed loop: time lasted (s) | at cap | replay autonomy | interventions/km "
        "| mean abs offset (m) | uncovered |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, m in doc.get("models", {}).items():
        c, r = m["closed_loop"], m["replay"]
        lines.append(
            f"| {name} | {c['time_lasted_mean_s']:.1f} | {c['at_cap']}/{c['trials']} "
            f"| {r['autonomy_pct']:.1f} % "
            f"| {r['interventions_per_km']:.1f} | {r['mean_abs_offset_m']:.2f} | {r['uncovered_share']:.1%} |"
        )
    if doc.get("findings"):
        lines += ["", "## What it says", "", doc["findings"]]
    (out / "report.md").write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--standard", action="store_const", dest="mode", const="standard")
    g.add_argument("--quick", action="store_const", dest="mode", const="quick")
    ap.add_argument("--resume", action="store_true", help="keep the models results.json already has")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--threads", type=int, default=1, help="torch threads (1 is fastest on a loaded machine)")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    mode = MODES[args.mode or "standard"]
    out = args.out or ROOT / "bench" / "results" / (
        "replay-validation" + ("" if mode.name == "standard" else f"-{mode.name}")
    )
    out.mkdir(parents=True, exist_ok=True)
    doc: dict[str, Any] = {
        "format": "backseat-replay-validation/1",
        "mode": mode.name,
        "mode_config": {k: v for k, v in asdict(mode).items() if k != "models"},
        "camera": asdict(CAMERA),
        "jitter": {"std_deg": JITTER_STD_DEG, "tau_s": JITTER_TAU_S},
        "machine": machine(),
        "started": time.strftime("%Y-%m-%d %H:%M:%S"),
        "complete": False,
        "models": {},
    }
    path = out / "results.json"
    if args.resume and path.is_file():
        old = json.loads(path.read_text())
        if old.get("mode") == mode.name:
            doc["models"] = old.get("models", {})
            doc["views"] = old.get("views")
            doc["findings"] = old.get("findings")  # written by hand after reading the results
    t0 = time.perf_counter()

    def save() -> None:
        doc["elapsed_s"] = round(time.perf_counter() - t0, 1)
        doc["ranking"] = rank_summary(doc["models"])
        write_results(out, doc)
        write_report(out, doc)
        if doc["models"]:
            scatter(out / "scatter.png", doc["models"], mode.cap_s, doc["ranking"].get("spearman_autonomy"))

    print(f"recording {mode.held_out_drives} held-out drives", flush=True)
    held = record_held_out(mode)
    if not doc.get("views"):
        doc["views"], example = view_table(held, mode)
        cv2.imwrite(
            str(out / "view_example.png"),
            cv2.cvtColor(cv2.resize(example, None, fx=2, fy=2), cv2.COLOR_RGB2BGR),
        )
        save()
        print("view synthesis table written", flush=True)
    print(f"recording {mode.train_minutes:g} min of training drives", flush=True)
    data = datasets(record_training(mode), {VARIANTS[m.variant].data for m in mode.models})
    for spec in mode.models:
        if spec.name in doc["models"]:
            continue
        m = measure_model(spec, data, held, mode, out)
        doc["models"][spec.name] = m
        save()
        print(
            f"{spec.name}: lasted {m['closed_loop']['time_lasted_mean_s']:.1f} s, replay autonomy "
            f"{m['replay']['autonomy_pct']:.1f} % ({m['replay']['interventions']} interventions), "
            f"wall {m['wall_s']}",
            flush=True,
        )
    doc["complete"] = True
    save()
    print(json.dumps(doc["ranking"]), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
