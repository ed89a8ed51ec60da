"""Reproduce the paper's comparison (ReNeg scalar loss vs behavioral cloning) through the
core, in the built-in simulator, and again on the authors' real labels.

    .venv/bin/python bench/reproduce.py --quick      # ~1 min: every variant runs, tiny budgets
    .venv/bin/python bench/reproduce.py --standard   # <= 60 min on 2 CPU cores; committed results
    .venv/bin/python bench/reproduce.py --full       # everything; meant for a GPU

Protocol (see docs in the written report): record the paper's drives with the scripted
demonstrators on training-split tracks, label the sub-optimal ones with the synthetic
backseat driver (the optimal drive gets f = 1, as in the paper), compute feedback (5 degree
tolerance, normalized by the largest correction), sample 2 fps, flip-augment, 85:15 block
split. Every variant gets the same learning-rate sweep (seed 0, chosen by time lasted on
*tuning* tracks), then 3 training seeds at its chosen rate, all with the same number of
optimizer steps. Test: held-out evaluation-split tracks at the paper-like preset with seeded
disturbances (the same tracks, starts and disturbance streams for every model), plus the
reneg-unity track rebuilt from the authors' poses.

Writes ``results.json`` (after every run, so an interrupted run still leaves results),
``report.md`` and PNG charts into ``--out`` (default ``bench/results/reproduce-<mode>``).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import torch  # noqa: E402
from tqdm import tqdm  # noqa: E402

from backseat.datasets import PREPROCESS, FeedbackDataset, subsample_indices  # noqa: E402
from backseat.drive import Drive  # noqa: E402
from backseat.evaluate import EvaluationResult, evaluate  # noqa: E402
from backseat.feedback import compute_feedback, feedback_summary  # noqa: E402
from backseat.losses import BEHAVIORAL_CLONING  # noqa: E402
from backseat.policy import Policy  # noqa: E402
from backseat.sim.conditions import CONDITIONS  # noqa: E402
from backseat.sim.demonstrators import OptimalDriver, make_driver, optimal_theta  # noqa: E402
from backseat.sim.env import LaneFollowEnv, make_track  # noqa: E402
from backseat.sim.labeler import Annotator  # noqa: E402
from backseat.sim.record import record  # noqa: E402
from backseat.sim.track import Track  # noqa: E402
from backseat.train import TrainConfig, Trainer  # noqa: E402
from bench.charts import bar_chart  # noqa: E402
from bench.machine import machine  # noqa: E402
from bench.results_file import write_results  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PAPER = {"scalar": 113.4, "bc": 72.3}
"""The paper's Figure 5: time lasted (s), mean over 3 training runs x 8 trials."""
PAPER_ERR = {"scalar": (113.4 - 7.3, 113.4 + 14.6), "bc": (72.3 - 67.1, 72.3 + 33.6)}
PAPER_MINUTES = {
    "optimal": 20.0,
    "swerve_left": 10.0,
    "swerve_right": 10.0,
    "lane_change_left": 10.0,
    "lane_change_right": 10.0,
}
TEST_PRESET = "paper-like"
TEST_SEED = 20_190_115
"""Seed of the test trials (tracks, starts, disturbances); tuning uses another."""
TUNE_SEED = 777
UNITY_SPEED_MPS = 15.2 * 0.44704
"""The authors drove at 15.2 mph; reneg-unity episodes use that speed."""


@dataclass(frozen=True)
class Variant:
    label: str
    train: dict[str, Any]
    data: str = "all"
    """'all' (every drive), 'optimal' (the optimal drive only), 'all_f1' (every drive, f = 1)."""
    note: str = ""


VARIANTS: dict[str, Variant] = {
    "scalar": Variant("Scalar a=1 (ReNeg)", {"loss": "scalar", "alpha": 1.0}),
    "scalar_thresholded": Variant("Scalar thresholded", {"loss": "scalar", "threshold": True, "alpha": 1.0}),
    "scalar_alpha0": Variant("Scalar a=0", {"loss": "scalar", "alpha": 0.0}),
    "bc": Variant(
        "Behavioral cloning",
        dict(BEHAVIORAL_CLONING),
        note="threshold + alpha 0: MSE on the frames with f > 0",
    ),
    "bc_optimal": Variant(
        "BC optimal only", dict(BEHAVIORAL_CLONING), data="optimal", note="MSE on the optimal drive alone"
    ),
    "regression_all": Variant(
        "Regression all frames",
        {"loss": "scalar", "alpha": 1.0},
        data="all_f1",
        note="MSE on every frame, ignoring f",
    ),
    "exponential": Variant("Exponential a=0.1", {"loss": "exponential", "alpha": 0.1}),
    "fnet": Variant("FNet", {"loss": "fnet"}),
    "weighted": Variant("Weighted (AWR-style)", {"loss": "weighted"}),
    "corrected": Variant("Corrected target", {"loss": "corrected"}),
}


@dataclass(frozen=True)
class Mode:
    name: str
    scale: float
    """Fraction of the paper's minutes of driving recorded."""
    segment_s: float
    """Each drive is recorded in segments of this long, each on another training track."""
    variants: tuple[str, ...]
    lrs: tuple[float, ...]
    seeds: tuple[int, ...]
    epochs: int = 5
    batch_size: int = 100
    max_steps: int | None = None
    tune_trials: int = 6
    tune_cap_s: float | None = None
    """Episode cap on the tuning tracks (None: the test cap)."""
    test_trials: int = 12
    cap_s: float = 60.0
    unity_trials: int = 4
    unity_cap_s: float = 120.0
    authors_rows: int | None = None
    """Rows per authors' file (None: all)."""
    authors_optimal_s: float = 600.0
    authors_variants: tuple[str, ...] = ("scalar", "bc", "bc_optimal")
    authors_sweep: bool = False
    """Sweep lr for the authors' experiment too (else reuse the synthetic experiment's)."""
    authors_test_trials: int = 0
    """Trials on procedural test tracks for the authors' models (generalization)."""
    patience: int | None = 4
    """Early stopping: validations without improvement before a run stops (best weights kept)."""
    conditions: tuple[str, ...] = ()
    """Covariate-shift test conditions (backseat.sim.conditions) every final model also meets."""
    condition_trials: int = 8
    condition_cap_s: float = 60.0


ALL = tuple(VARIANTS)
MODES = {
    "quick": Mode(
        "quick",
        scale=1 / 60,
        segment_s=10.0,
        variants=ALL,
        lrs=(3e-4, 1e-3),
        seeds=(0, 1),
        epochs=1,
        batch_size=16,
        max_steps=2,
        tune_trials=1,
        test_trials=2,
        cap_s=3.0,
        unity_trials=1,
        unity_cap_s=3.0,
        authors_rows=300,
        authors_optimal_s=20.0,
        authors_test_trials=1,
        conditions=("off-centre",),
        condition_trials=1,
        condition_cap_s=3.0,
    ),
    "standard": Mode(
        "standard",
        scale=1 / 6,
        segment_s=60.0,
        # the product's method and the paper's comparison first: a run cut short has those
        variants=(
            "corrected",
            "bc",
            "bc_optimal",
            "scalar",
            "scalar_alpha0",
            "scalar_thresholded",
            "regression_all",
            "weighted",
            "exponential",
            "fnet",
        ),
        lrs=(1e-3, 3e-3),
        seeds=(0, 1, 2),
        epochs=30,
        batch_size=32,
        max_steps=800,
        tune_trials=4,
        tune_cap_s=60.0,
        test_trials=16,
        cap_s=120.0,
        unity_trials=4,
        unity_cap_s=120.0,
        authors_optimal_s=300.0,
        authors_variants=("scalar", "bc", "bc_optimal", "corrected"),
        authors_test_trials=8,
        conditions=("off-centre", "steering-bias", "latency", "gusts"),
        condition_trials=8,
        condition_cap_s=60.0,
    ),
    "full": Mode(
        "full",
        scale=1.0,
        segment_s=120.0,
        variants=ALL,
        lrs=(1e-4, 3e-4, 1e-3, 3e-3),
        seeds=(0, 1, 2),
        tune_trials=8,
        test_trials=16,
        cap_s=120.0,
        unity_trials=8,
        unity_cap_s=180.0,
        authors_optimal_s=1200.0,
        authors_variants=ALL[:6],
        authors_sweep=True,
        authors_test_trials=12,
        conditions=("off-centre", "steering-bias", "latency", "gusts"),
        condition_trials=16,
        condition_cap_s=120.0,
    ),
}


# ---- bookkeeping ------------------------------------------------------------------------------
class State:
    """Everything measured so far; saved after every step as results.json."""

    def __init__(self, out: Path, mode: Mode, args: dict[str, Any]) -> None:
        self.out = out
        self.doc: dict[str, Any] = {
            "format": "backseat-reproduce/1",
            "mode": mode.name,
            "mode_config": asdict(mode),
            "args": args,
            "machine": machine(),
            "started": time.strftime("%Y-%m-%d %H:%M:%S"),
            "complete": False,
            "experiments": {},
            "references": {},
        }
        self.t0 = time.perf_counter()

    def exp(self, name: str) -> dict[str, Any]:
        return self.doc["experiments"].setdefault(
            name, {"data": {}, "runs": [], "selected_lr": {}, "skipped": None}
        )

    def save(self) -> None:
        self.doc["elapsed_s"] = round(time.perf_counter() - self.t0, 1)
        write_results(self.out, self.doc)
        write_report(self.out, self.doc)


# ---- data -------------------------------------------------------------------------------------
@dataclass
class Part:
    """One recorded (or replayed) drive at 2 fps with frames, feedback and corrections."""

    kind: str
    drive: Drive
    f: np.ndarray
    c: np.ndarray
    stats: dict[str, Any] = field(default_factory=dict)


def _subsample(drive: Drive, frames: np.ndarray, idx: np.ndarray) -> Drive:
    return Drive(
        theta=drive.theta[idx],
        t=drive.t[idx],
        speed=drive.speed[idx],
        pose=drive.pose[idx],
        frames=frames,
        theta_max_deg=drive.theta_max_deg,
        meta=drive.meta,
    )


def _render(env: LaneFollowEnv, drive: Drive, idx: np.ndarray) -> np.ndarray:
    p = env.camera_params
    out = np.empty((len(idx), p.height, p.width, 3), np.uint8)
    for k, i in enumerate(idx):
        x, y, yaw = (float(v) for v in drive.pose[i])
        out[k] = env.render_pose(x, y, yaw)
    return out


def feedback_parts(
    raw: list[tuple[str, Drive, np.ndarray, Callable[[Drive, np.ndarray], np.ndarray]]], fps: float = 2.0
) -> list[Part]:
    """Feedback over the labeled drives (one normalization scope: all of them; the optimal
    drives get f = 1 as in the paper), then 2 fps subsampling and frames."""
    labeled = [(d, c) for kind, d, c, _ in raw if kind != "optimal"]
    f_all = (
        compute_feedback(
            np.concatenate([d.theta for d, _ in labeled]),
            np.concatenate([c for _, c in labeled]),
            eps_deg=5.0,
            normalize="max",
        )
        if labeled
        else np.zeros(0, np.float32)
    )
    parts, k = [], 0
    for kind, d, c, render in raw:
        if kind == "optimal":
            f = np.ones(len(d), np.float32)
        else:
            f = np.asarray(f_all[k : k + len(d)], np.float32)
            k += len(d)
        idx = subsample_indices(d.t, fps)
        frames = render(d, idx)
        parts.append(Part(kind, _subsample(d, frames, idx), f[idx], c[idx].astype(np.float32)))
    return parts


def record_synthetic(mode: Mode, log: Callable[[str], None]) -> list[Part]:
    """The paper's drives from the scripted demonstrators on training-split tracks, labeled by
    the synthetic backseat driver."""
    raw: list[tuple[str, Drive, np.ndarray, Callable[[Drive, np.ndarray], np.ndarray]]] = []
    jobs = []
    for j, (kind, minutes) in enumerate(PAPER_MINUTES.items()):
        total = minutes * 60.0 * mode.scale
        n_seg = max(1, int(round(total / mode.segment_s)))
        for s in range(n_seg):
            jobs.append((j, kind, s, total / n_seg))
    for seg_seed, (j, kind, s, seconds) in enumerate(
        tqdm(jobs, desc="record", mininterval=5, file=sys.stderr), start=1
    ):
        track_seed = 1000 * (j + 1) + s
        env = LaneFollowEnv(track=TEST_PRESET, track_seed=track_seed, time_limit_s=seconds + 1)
        name, _, side = kind.rpartition("_") if kind != "optimal" else ("optimal", "", "")
        driver = OptimalDriver() if kind == "optimal" else make_driver(name, side)
        d = record(driver, env=env, seconds=seconds, seed=seg_seed, frames=False)
        d.meta["name"] = f"{kind}-{s}"
        if d.meta.get("reason") == "off_road":
            log(f"  note: {kind} segment {s} left the road after {d.duration_s:.0f} s (kept)")
        assert env.track is not None
        c = (
            np.zeros(len(d), np.float32)
            if kind == "optimal"
            else Annotator(seed=seg_seed).label(d, env.track, env.vehicle)
        )

        raw.append((kind, d, c, functools.partial(_render, env)))
    return feedback_parts(raw)


def authors_parts(mode: Mode, log: Callable[[str], None]) -> list[Part]:
    """The authors' four labeled drives replayed on reneg-unity (frames rendered at their
    logged poses) plus the scripted optimal driver on reneg-unity for their unpublished
    optimal drive."""
    from backseat.sim.reneg_unity import DRIVE_FILES, load_authors_drives, to_sim_drive

    drives = load_authors_drives()
    env = LaneFollowEnv(track="reneg-unity", speed=UNITY_SPEED_MPS)
    raw: list[tuple[str, Drive, np.ndarray, Callable[[Drive, np.ndarray], np.ndarray]]] = []

    def render(drive: Drive, idx: np.ndarray) -> np.ndarray:
        env.reset(seed=0)
        return _render(env, drive, idx)

    for name in DRIVE_FILES:
        a = drives[name]
        keep = np.concatenate([[True], np.diff(a.t) > 0])
        d = to_sim_drive(a, name)
        c = a.correction_deg[keep].astype(np.float32)
        if mode.authors_rows is not None:
            n = mode.authors_rows
            d = Drive(
                theta=d.theta[:n],
                t=d.t[:n],
                speed=d.speed[:n],
                pose=d.pose[:n],
                theta_max_deg=d.theta_max_deg,
                meta=d.meta,
            )
            c = c[:n]
        raw.append((name, d, c, render))
    n_seg = max(1, int(round(mode.authors_optimal_s / 120.0)))
    for s in range(n_seg):
        seg = mode.authors_optimal_s / n_seg
        renv = LaneFollowEnv(track="reneg-unity", speed=UNITY_SPEED_MPS, time_limit_s=seg + 1)
        d = record(OptimalDriver(), env=renv, seconds=seg, seed=100 + s, frames=False)
        d.meta["name"] = f"optimal-{s}"
        raw.append(("optimal", d, np.zeros(len(d), np.float32), render))
    log(
        f"  authors' data: {sum(len(d) for k, d, _, _ in raw if k != 'optimal')} logged rows, "
        f"{mode.authors_optimal_s:.0f} s of scripted optimal driving on reneg-unity"
    )
    return feedback_parts(raw)


def describe_parts(parts: list[Part]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for kind in dict.fromkeys(p.kind for p in parts):
        ps = [p for p in parts if p.kind == kind]
        f = np.concatenate([p.f for p in ps])
        th = np.concatenate([p.drive.theta for p in ps])
        c = np.concatenate([p.c for p in ps])
        out[kind] = {
            "frames_2fps": int(len(f)),
            "minutes": round(sum(p.drive.duration_s for p in ps) / 60, 2),
            **{k: round(v, 4) for k, v in feedback_summary(f).items()},
            "mean_abs_theta_deg": round(float(np.abs(th).mean() * 50), 2) if len(th) else 0.0,
            "mean_abs_correction_deg": round(float(np.abs(c).mean()), 2) if len(c) else 0.0,
            # positive only because the driver already steers the way the correction says:
            # under-correcting frames, which thresholding (behavioral cloning) weighs as fully good
            "positive_but_corrected": round(float(np.mean((f > 0) & (np.abs(c) > 5.0))), 4)
            if len(f)
            else 0.0,
        }
    return out


def datasets(parts: list[Part], names: set[str]) -> dict[str, tuple[FeedbackDataset, FeedbackDataset]]:
    out = {}
    for name in names:
        sel = [p for p in parts if name != "optimal" or p.kind == "optimal"]
        fs = [np.ones_like(p.f) if name == "all_f1" else p.f for p in sel]
        ds = FeedbackDataset.from_drives(
            [p.drive for p in sel],
            fs,
            corrections_deg=[p.c for p in sel],
            preprocess=PREPROCESS["pilotnet"],
            fps=None,
        )
        out[name] = ds.split(val_frac=0.15, how="blocks", block_len=20, seed=0)
    return out


# ---- training and evaluation -----------------------------------------------------------------
def make_trainer(
    variant: str,
    lr: float,
    seed: int,
    data: dict[str, tuple[FeedbackDataset, FeedbackDataset]],
    mode: Mode,
    device: str,
) -> Trainer:
    """An untrained model of ``variant`` with the mode's training settings."""
    v = VARIANTS[variant]
    tr, va = data[v.data]
    cfg = TrainConfig(
        **v.train,
        lr=lr,
        seed=seed,
        batch_size=mode.batch_size,
        epochs=mode.epochs,
        max_steps=mode.max_steps,
        patience=mode.patience,
        device=device,
    )
    return Trainer(cfg, tr, va)


def train_run(
    variant: str,
    lr: float,
    seed: int,
    data: dict[str, tuple[FeedbackDataset, FeedbackDataset]],
    mode: Mode,
    device: str,
) -> tuple[Trainer, dict[str, Any]]:
    """One model, trained as the workers train it: the core Trainer, until the validation loss
    stops improving (``mode.patience``) or ``mode.max_steps``, ending with its best weights."""
    trainer = make_trainer(variant, lr, seed, data, mode, device)
    tr, va = trainer.train_ds, trainer.val_ds
    assert va is not None
    bar = tqdm(
        total=trainer.total_steps,
        desc=f"train {variant} lr={lr:g} seed={seed}",
        leave=False,
        mininterval=10,
        file=sys.stderr,
    )

    def progress(p: Any) -> None:
        if p.kind == "step":
            bar.update(1)

    t0 = time.perf_counter()
    res = trainer.fit(progress=progress)
    bar.close()
    wall = time.perf_counter() - t0
    best = next(
        (r for r in res.history if r.get("step") == res.best_step), res.history[-1] if res.history else {}
    )
    rec = {
        "variant": variant,
        "lr": lr,
        "seed": seed,
        "steps": res.step,
        "best_step": res.best_step,
        "stopped_early": res.stopped_early,
        "train_s": round(wall, 1),
        "samples_per_s": round(res.step * mode.batch_size / max(wall, 1e-9), 1),
        "train_examples": len(tr),
        "val_frames": va.n_frames,
        "val_loss": best.get("val_loss"),
        "cloning_error_deg": best.get("cloning_error_deg"),
        "history": res.history,
    }
    return trainer, rec


def _smoothed_curvature(track: Track, window_m: float = 10.0) -> np.ndarray:
    k = max(1, int(round(window_m / float(np.median(track.seg_len)))))
    c = np.concatenate([track.curvature[-k:], track.curvature, track.curvature[:k]])
    return np.convolve(c, np.ones(k) / k, mode="same")[k:-k]


_TRACKS: dict[tuple[str, int], tuple[Track, np.ndarray]] = {}


def failure_location(trial: dict[str, Any], reneg_track: Track | None) -> str:
    """Where a failure happened: 'corner, outside' (under-steered: ran wide),
    'corner, inside' (over-steered), 'straight', or the failure reason."""
    if trial["reason"] == "time_limit":
        return "none"
    if trial["reason"] != "off_road":
        return str(trial["reason"])
    key = (str(trial.get("track")), int(trial.get("track_seed") or 0))
    if key not in _TRACKS:
        track = reneg_track if key[0] == "reneg-unity" and reneg_track is not None else make_track(*key)
        _TRACKS[key] = (track, _smoothed_curvature(track))
    track, curv = _TRACKS[key]
    p = track.project(np.array([trial["end_xy"]], dtype=np.float64))
    i = int(p.index[0])
    back = int(round(20.0 / float(np.median(track.seg_len))))
    window = curv[(i - np.arange(back)) % len(curv)]
    kmax = window[np.argmax(np.abs(window))]
    if abs(kmax) < 1.0 / 40.0:  # no corner tighter than 40 m radius in the last 20 m
        return "straight"
    # left turn (k > 0): running wide means ending right of the road (lateral > 0)
    outside = (kmax > 0) == (float(p.lateral[0]) > 0)
    return "corner, outside" if outside else "corner, inside"


def summarize_eval(res: EvaluationResult, reneg_track: Track | None) -> dict[str, Any]:
    d = res.to_dict()
    for t in d["trials"]:
        t["location"] = failure_location(t, reneg_track)
    return d


def run_eval(
    policy: Any, where: str, trials: int, seed: int, cap: float, reneg_track: Track | None
) -> dict[str, Any]:
    """``where``: 'reneg-unity', the test preset, or '<preset>@<condition>' (a covariate-shift
    condition of backseat.sim.conditions on the test preset's tracks)."""
    if where == "reneg-unity":
        res = evaluate(
            policy,
            lambda: LaneFollowEnv(track="reneg-unity", speed=UNITY_SPEED_MPS, time_limit_s=cap),
            trials=trials,
            seed=seed,
        )
    else:
        preset, _, condition = where.partition("@")
        extra = {"disturbances": CONDITIONS[condition].disturbances} if condition else {}
        res = evaluate(
            policy, trials=trials, seed=seed, track=preset, split="eval", time_limit_s=cap, **extra
        )
    return summarize_eval(res, reneg_track)


def make_policy(trainer: Trainer) -> Policy:
    return Policy(trainer.net, trainer.config, PREPROCESS["pilotnet"], device=trainer.device)


def _tune_score(ev: dict[str, Any]) -> tuple[float, float]:
    s = ev["summary"]
    return (s["time_lasted_s"]["mean"], -s["mean_abs_lateral_m"]["mean"])


def run_experiment(
    name: str,
    parts: list[Part],
    mode: Mode,
    variants: tuple[str, ...],
    state: State,
    device: str,
    *,
    sweep: bool,
    test_where: list[tuple[str, int, float]],
    reneg_track: Track | None,
    log: Callable[[str], None],
    lr_source: dict[str, float] | None = None,
) -> None:
    """Variant by variant (so the first ones are complete when a run is cut short): the lr
    sweep (seed 0, tuning tracks), then every seed at the chosen lr, then the tests. With
    ``--resume`` finished runs are kept and each trained model is reloaded from ``models/``."""
    exp = state.exp(name)
    exp["data"] = describe_parts(parts)
    data = datasets(parts, {VARIANTS[v].data for v in variants})
    exp["datasets"] = {
        k: {"train_examples": len(tr), "val_frames": va.n_frames} for k, (tr, va) in data.items()
    }
    exp["optimizer_steps"] = mode.max_steps  # a cap: each run stops when its validation loss does
    state.save()
    tune_where = test_where[0][0] if name == "authors" else "tune"
    lrs = mode.lrs if sweep and lr_source is None else None
    source = lr_source if lr_source is not None else state.exp("synthetic")["selected_lr"]
    models = state.out / "models"

    def done(v: str, lr: float, seed: int, key: str) -> dict[str, Any] | None:
        return next(
            (r for r in exp["runs"] if (r["variant"], r["lr"], r["seed"]) == (v, lr, seed) and key in r), None
        )

    def trained(v: str, lr: float, seed: int) -> tuple[Trainer, dict[str, Any] | None]:
        """The model of (v, lr, seed): reloaded when a finished run saved it, else trained."""
        path = models / f"{name}-{v}-{lr:g}-{seed}.pt"
        rec = next((r for r in exp["runs"] if (r["variant"], r["lr"], r["seed"]) == (v, lr, seed)), None)
        if rec is not None and path.is_file():
            trainer = make_trainer(v, lr, seed, data, mode, device)
            trainer.net.load_state_dict(torch.load(path, map_location=trainer.device, weights_only=True))
            return trainer, rec
        trainer, new = train_run(v, lr, seed, data, mode, device)
        models.mkdir(parents=True, exist_ok=True)
        torch.save(trainer.net.state_dict(), path)
        if rec is None:
            exp["runs"].append(new)
            return trainer, new
        rec.update({k: x for k, x in new.items() if k not in rec})  # a swept run, its model not kept
        return trainer, rec

    for v in variants:
        if lrs is None:
            exp["selected_lr"][v] = source.get(v, mode.lrs[len(mode.lrs) // 2])
        else:
            scores = {}
            for lr in lrs:
                rec = done(v, lr, mode.seeds[0], "tune")
                if rec is None:
                    trainer, rec = trained(v, lr, mode.seeds[0])
                    assert rec is not None
                    if tune_where == "tune":
                        ev = run_eval(
                            make_policy(trainer),
                            TEST_PRESET,
                            mode.tune_trials,
                            TUNE_SEED,
                            mode.tune_cap_s or mode.cap_s,
                            reneg_track,
                        )
                    else:
                        ev = run_eval(
                            make_policy(trainer),
                            "reneg-unity",
                            mode.tune_trials,
                            TUNE_SEED,
                            mode.unity_cap_s,
                            reneg_track,
                        )
                    rec.update(phase="sweep", tune=ev)
                    state.save()
                scores[lr] = _tune_score(rec["tune"])
                log(
                    f"  [{name}] {v} lr={lr:g}: tune time {scores[lr][0]:.1f} s, "
                    f"val loss {_fmt(rec['val_loss'], 4)}, {rec['samples_per_s']:.0f} samples/s"
                )
            exp["selected_lr"][v] = max(lrs, key=lambda lr: scores[lr])
            log(f"  [{name}] {v}: chose lr={exp['selected_lr'][v]:g}")
            state.save()
        lr = exp["selected_lr"][v]
        for seed in mode.seeds:
            if done(v, lr, seed, "test") is not None:
                continue
            trainer, rec = trained(v, lr, seed)
            assert rec is not None
            rec["phase"] = "sweep+final" if rec.get("phase") == "sweep" else "final"
            policy = make_policy(trainer)
            tests = {}
            for where, trials, cap in test_where:
                if trials > 0:
                    tests[where] = run_eval(policy, where, trials, TEST_SEED, cap, reneg_track)
            rec["test"] = tests
            first = tests[test_where[0][0]]["summary"]["time_lasted_s"]
            log(f"  [{name}] {v} seed={seed}: test time {first['mean']:.1f} ± {first['std']:.1f} s")
            state.save()


class UnderCorrecting:
    """A reference policy that follows the road's shape but corrects deviations only weakly:
    the steering for the curvature ahead (feed-forward) plus ``gain`` times the optimal
    controller's correction on top of it. Disturbances then accumulate into drift."""

    def __init__(self, gain: float) -> None:
        self.gain = gain

    def bind(self, env: Any) -> UnderCorrecting:
        self.env = env.unwrapped
        return self

    def __call__(self, obs: np.ndarray) -> float:
        e = self.env
        track = e.track
        ahead = (e.hint + np.arange(0, 20)) % len(track.curvature)  # the next ~10 m
        ff = e.vehicle.theta_for_curvature(float(track.curvature[ahead].mean()))
        opt = optimal_theta(track, e.car.x, e.car.y, e.car.yaw, e.car.speed, e.vehicle, hint=e.hint)
        return float(np.clip(ff + self.gain * (opt - ff), -1.0, 1.0))


def run_references(mode: Mode, state: State, reneg_track: Track | None, log: Callable[[str], None]) -> None:
    """Scripted, privileged policies that calibrate the test: the expert should last the cap,
    an under-correcting one should not."""
    refs = {
        "expert": (OptimalDriver(), "scripted optimal (privileged pose)"),
        "under_0.1": (UnderCorrecting(0.1), "road shape + 0.1 x the expert's correction"),
        "under_0": (UnderCorrecting(0.0), "road shape only, no correction"),
        "straight": (lambda obs: 0.0, "always straight"),
    }
    for key, (pol, label) in refs.items():
        rec: dict[str, Any] = {"label": label, "test": {}}
        rec["test"][TEST_PRESET] = run_eval(
            pol, TEST_PRESET, mode.test_trials, TEST_SEED, mode.cap_s, reneg_track
        )
        if reneg_track is not None:
            rec["test"]["reneg-unity"] = run_eval(
                pol, "reneg-unity", mode.unity_trials, TEST_SEED, mode.unity_cap_s, reneg_track
            )
        state.doc["references"][key] = rec
        t = rec["test"][TEST_PRESET]["summary"]["time_lasted_s"]
        log(f"  reference {key}: {t['mean']:.1f} ± {t['std']:.1f} s (cap {mode.cap_s:g})")
    state.save()


# ---- aggregation and report -------------------------------------------------------------------
def aggregate(exp: dict[str, Any], variant: str, where: str) -> dict[str, Any] | None:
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


def paired(a: dict[str, Any], b: dict[str, Any], n_boot: int = 4000) -> dict[str, float]:
    """Mean over trials of (a - b), trials paired by track/start/disturbance seed (each trial's
    time averaged over training seeds first), with a 95% bootstrap interval over trials."""
    x = np.array(a["per_trial_time"]) - np.array(b["per_trial_time"])
    rng = np.random.default_rng(0)
    boots = rng.choice(x, size=(n_boot, len(x)), replace=True).mean(axis=1)
    return {
        "mean_diff_s": float(x.mean()),
        "ci95_lo": float(np.percentile(boots, 2.5)),
        "ci95_hi": float(np.percentile(boots, 97.5)),
        "wins": int((x > 0).sum()),
        "losses": int((x < 0).sum()),
        "ties": int((x == 0).sum()),
    }


def _fmt(v: Any, nd: int = 1) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:.{nd}f}"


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
        f"Machine: {doc['machine'].get('cpu', '?')}, {doc['machine'].get('cpu_count')} cores, "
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
                f"| {r['label']} | {_fmt(s['time_lasted_s']['mean'])} ± "
                f"{_fmt(s['time_lasted_s']['std'])} | "
                f"{_fmt(u['mean']) + ' ± ' + _fmt(u['std']) if u else '–'} | "
                f"{_fmt(s['mean_abs_lateral_m']['mean'], 2)} |"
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
                    f"{a['time_seed_max']:.1f} | {_fmt(a['lasted_cap_share'] * 100, 0)}% | {_fmt(paper)} | "
                    f"{a['mean_abs_lateral_m']:.2f} | "
                    f"{a['smoothness']:.3f} | {a['saturated_share']:.1%} | {_fmt(a['cloning_error_deg'])} | "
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
                    p = paired(a, by[other])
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
                cells = [_fmt(base[v]["time_mean"]) if v in base else "–"]
                cells += [_fmt(by_where[w][v]["time_mean"]) if v in by_where[w] else "–" for w in conds]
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
                    f"{t['std']:.1f} | {_fmt(r['val_loss'], 4)} | {_fmt(r['cloning_error_deg'])} | "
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
    notes = out / "interpretation.md"
    if notes.is_file():
        lines += ["## Interpretation", "", notes.read_text().strip(), ""]
    (out / "report.md").write_text("\n".join(lines) + "\n")


# ---- parallel jobs ----------------------------------------------------------------------------
def merge_results(dirs: list[Path], out: Path, state: State) -> None:
    """Combine the results.json of job folders into ``state`` (runs deduplicated)."""
    seen: set[tuple[Any, ...]] = set()
    complete = True
    state.doc["experiments"] = {}
    for d in dirs:
        path = d / "results.json"
        if not path.is_file():
            complete = False
            continue
        doc = json.loads(path.read_text())
        complete &= bool(doc.get("complete"))
        state.doc["references"].update(doc.get("references", {}))
        for name, exp in doc.get("experiments", {}).items():
            mine = state.exp(name)
            for k in ("data", "datasets", "optimizer_steps", "record_s"):
                if exp.get(k) and not mine.get(k):
                    mine[k] = exp[k]
            mine["selected_lr"].update(exp.get("selected_lr", {}))
            if exp.get("skipped"):
                mine["skipped"] = exp["skipped"]
            for r in exp.get("runs", []):
                key = (name, r["variant"], r["lr"], r["seed"])
                if key not in seen:
                    seen.add(key)
                    mine["runs"].append(r)
    state.doc["complete"] = complete
    state.doc["jobs"] = [d.name for d in dirs]


def run_jobs(
    mode: Mode, args: argparse.Namespace, out: Path, state: State, log: Callable[[str], None]
) -> int:
    """Split the variants over ``--jobs`` child processes (1 torch thread each), phase by
    phase (synthetic first: the authors' experiment reuses its learning rates)."""
    import shutil
    import subprocess

    groups = [list(mode.variants[k :: args.jobs]) for k in range(args.jobs)]
    groups = [g for g in groups if g]
    dirs = [out / f"job-{k}" for k in range(len(groups))]
    for phase in [p for p in ("synthetic", "authors") if p in args.parts.split(",")]:
        procs = []
        for k, (g, d) in enumerate(zip(groups, dirs, strict=True)):
            d.mkdir(parents=True, exist_ok=True)
            if (out / "results.json").is_file():
                shutil.copy(out / "results.json", d / "results.json")
            cmd = [sys.executable, str(Path(__file__).resolve()), f"--{mode.name}", "--parts", phase]
            cmd += ["--variants", ",".join(g), "--out", str(d), "--threads", "1", "--resume"]
            cmd += ["--device", args.device, "--jobs", "1"]
            if args.max_steps is not None:
                cmd += ["--max-steps", str(args.max_steps)]
            if args.lr_from is not None:
                cmd += ["--lr-from", str(args.lr_from.resolve())]
            if k != len(groups) - 1:
                cmd.append("--no-references")
            log(f"{phase}: job {k} runs {', '.join(g)} -> {d}/log.txt")
            with open(d / "log.txt", "w") as fh:
                procs.append(subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT))
        while any(p.poll() is None for p in procs):
            time.sleep(20)
            merge_results(dirs, out, state)
            state.doc["complete"] = False
            state.save()
        merge_results(dirs, out, state)
        if any(p.returncode for p in procs):
            state.doc["complete"] = False
            state.save()
            log(f"{phase}: a job failed; see {out}/job-*/log.txt")
            return 1
        if phase != "authors":
            state.doc["complete"] = False
        state.save()
    log(f"done in {(time.perf_counter() - state.t0) / 60:.1f} min: {out / 'report.md'}")
    return 0


# ---- main -------------------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group()
    for m in MODES:
        g.add_argument(f"--{m}", dest="mode", action="store_const", const=m)
    ap.add_argument("--out", type=Path, default=None, help="output folder")
    ap.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda"])
    ap.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch CPU threads (default 1: on a shared 2-core machine 2 threads were "
        "3-25x slower than 1 under load)",
    )
    ap.add_argument("--parts", default="synthetic,authors", help="experiments to run, comma-separated")
    ap.add_argument("--variants", default=None, help="override the mode's variants (comma-separated)")
    ap.add_argument("--resume", action="store_true", help="keep results.json's finished experiments")
    ap.add_argument(
        "--jobs", type=int, default=None, help="child processes, 1 thread each (default: 2 for --standard)"
    )
    ap.add_argument("--no-references", action="store_true", help="skip the scripted reference policies")
    ap.add_argument("--max-steps", type=int, default=None, help="override the optimizer steps (0: 5 epochs)")
    ap.add_argument(
        "--lr-from",
        type=Path,
        default=None,
        help="skip the sweep: take the chosen lrs from this results.json",
    )
    ap.add_argument(
        "--report", action="store_true", help="only rewrite report.md and charts from results.json"
    )
    args = ap.parse_args(argv)
    mode = MODES[args.mode or "quick"]
    if args.variants:
        mode = replace(mode, variants=tuple(args.variants.split(",")))
    if args.max_steps is not None:
        mode = replace(mode, max_steps=args.max_steps or None)
    lr_source: dict[str, float] | None = None
    if args.lr_from is not None:
        lr_source = json.loads(args.lr_from.read_text())["experiments"]["synthetic"]["selected_lr"]
    out = args.out or ROOT / "bench" / "results" / f"reproduce-{mode.name}"
    if args.report:
        write_report(out, json.loads((out / "results.json").read_text()))
        print(f"wrote {out / 'report.md'}")
        return 0
    torch.set_num_threads(max(1, args.threads))
    try:
        import cv2

        cv2.setNumThreads(1)
    except ImportError:
        pass
    if args.device == "cuda" and not torch.cuda.is_available():
        print("reproduce: --device cuda, but torch sees no CUDA GPU on this machine; nothing to do.")
        return 0
    device = "cuda" if (args.device in ("auto", "cuda") and torch.cuda.is_available()) else "cpu"
    print(
        f"reproduce --{mode.name}: device {device}"
        + ("" if device == "cuda" else " (no CUDA GPU: training on CPU)")
        + f", {torch.get_num_threads()} threads, output {out}",
        flush=True,
    )

    def log(msg: str) -> None:
        tqdm.write(msg, file=sys.stdout)
        sys.stdout.flush()

    state = State(out, mode, {k: str(v) for k, v in vars(args).items()})
    jobs = args.jobs if args.jobs is not None else (2 if mode.name == "standard" else 1)
    if jobs > 1:
        args.jobs = jobs
        return run_jobs(mode, args, out, state, log)
    parts_wanted = args.parts.split(",")
    if args.resume and (out / "results.json").is_file():
        old = json.loads((out / "results.json").read_text())
        for k, v in old.get("experiments", {}).items():
            if k not in parts_wanted:
                state.doc["experiments"][k] = v
            else:  # finished runs of the experiments about to run are kept (and skipped)
                state.exp(k)["runs"] = [r for r in v.get("runs", []) if r["variant"] in mode.variants]
                state.exp(k)["selected_lr"] = {
                    x: lr for x, lr in v.get("selected_lr", {}).items() if x in mode.variants
                }
        if not set(parts_wanted) & {"synthetic", "references"}:
            state.doc["references"] = old.get("references", {})
    from backseat.sim.reneg_unity import reneg_unity_track

    reneg_track: Track | None
    try:
        reneg_track = reneg_unity_track()
    except FileNotFoundError as e:
        log(f"reneg-unity: skipped ({e})")
        reneg_track = None
    unity = [("reneg-unity", mode.unity_trials, mode.unity_cap_s)] if reneg_track is not None else []
    if "synthetic" in parts_wanted:
        log("synthetic: recording the paper's drives")
        t0 = time.perf_counter()
        parts = record_synthetic(mode, log)
        state.exp("synthetic")["record_s"] = round(time.perf_counter() - t0, 1)
        # the synthetic labels depend on the labeler's defaults: keep them with the results
        state.exp("synthetic")["annotator"] = Annotator().describe()
        if not args.no_references:
            run_references(mode, state, reneg_track, log)
        run_experiment(
            "synthetic",
            parts,
            mode,
            mode.variants,
            state,
            device,
            sweep=True,
            test_where=[
                (TEST_PRESET, mode.test_trials, mode.cap_s),
                *unity,
                *[
                    (f"{TEST_PRESET}@{c}", mode.condition_trials, mode.condition_cap_s)
                    for c in mode.conditions
                ],
            ],
            reneg_track=reneg_track,
            log=log,
            lr_source=lr_source,
        )
        del parts
    if "authors" in parts_wanted:
        if reneg_track is None:
            state.exp("authors")["skipped"] = "../shared/data/reneg-authors is missing"
            log("authors: skipped (../shared/data/reneg-authors is missing)")
        else:
            log("authors: replaying the authors' labeled drives on reneg-unity")
            aparts = authors_parts(mode, log)
            variants = tuple(v for v in mode.authors_variants if v in mode.variants or mode.authors_sweep)
            run_experiment(
                "authors",
                aparts,
                mode,
                variants,
                state,
                device,
                sweep=mode.authors_sweep,
                test_where=[
                    ("reneg-unity", mode.unity_trials, mode.unity_cap_s),
                    (TEST_PRESET, mode.authors_test_trials, mode.cap_s),
                ],
                reneg_track=reneg_track,
                log=log,
            )
    state.doc["complete"] = True
    state.save()
    log(f"done in {(time.perf_counter() - state.t0) / 60:.1f} min: {out / 'report.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
