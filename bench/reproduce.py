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
The variants and modes are defined in ``bench/reproduce_protocol.py``, the report is written
by ``bench/reproduce_report.py``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import torch  # noqa: E402
from tqdm import tqdm  # noqa: E402

from backseat.datasets import PREPROCESS, FeedbackDataset  # noqa: E402
from backseat.drive import Drive  # noqa: E402
from backseat.experiments.demos import record_demo_mix  # noqa: E402
from backseat.experiments.evaluation import run_eval  # noqa: E402
from backseat.experiments.parts import (  # noqa: E402
    LabeledDrive,
    Part,
    describe_parts,
    feedback_parts,
    subsample_drive,
)
from backseat.experiments.report import fmt  # noqa: E402
from backseat.experiments.results import RunState, read_results, rewrite_report  # noqa: E402
from backseat.experiments.training import fit_recorded, policy_of  # noqa: E402
from backseat.sim.demonstrators import OptimalDriver, optimal_theta  # noqa: E402
from backseat.sim.env import LaneFollowEnv  # noqa: E402
from backseat.sim.labeler import LABELER_PRESETS, Annotator  # noqa: E402
from backseat.sim.record import record  # noqa: E402
from backseat.sim.reneg_unity import UNITY_SPEED_MPS  # noqa: E402
from backseat.sim.track import Track  # noqa: E402
from backseat.train import TrainConfig, Trainer  # noqa: E402
from bench.reproduce_protocol import (  # noqa: E402
    MODES,
    TEST_PRESET,
    TEST_SEED,
    TUNE_SEED,
    VARIANTS,
    Mode,
)
from bench.reproduce_report import write_report  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


# ---- bookkeeping ------------------------------------------------------------------------------
class State(RunState):
    """Everything measured so far (``experiments``, ``references``); saved after every step as
    results.json, with the report."""

    def __init__(self, out: Path, mode: Mode, args: dict[str, Any]) -> None:
        super().__init__(
            out,
            format="backseat-reproduce/1",
            mode=mode,
            args=args,
            report=write_report,
            sections={"experiments": {}, "references": {}},
        )

    def exp(self, name: str) -> dict[str, Any]:
        return self.doc["experiments"].setdefault(  # type: ignore[no-any-return]
            name, {"data": {}, "runs": [], "selected_lr": {}, "skipped": None}
        )


# ---- data -------------------------------------------------------------------------------------
def record_synthetic(mode: Mode, log: Callable[[str], None], labeler: Annotator) -> list[Part]:
    """The paper's drives from the scripted demonstrators on training-split tracks
    (``mode.scale`` x its minutes), labeled by the synthetic backseat driver ``labeler`` (one of
    ``LABELER_PRESETS``), as training parts."""

    def bar(jobs: Any) -> Any:
        return tqdm(jobs, desc="record", mininterval=5, file=sys.stderr)

    return feedback_parts(record_demo_mix(mode.scale, mode.segment_s, labeler=labeler, log=log, progress=bar))


def authors_parts(mode: Mode, log: Callable[[str], None]) -> list[Part]:
    """The authors' four labeled drives replayed on reneg-unity (frames rendered at their
    logged poses) plus the scripted optimal driver on reneg-unity for their unpublished
    optimal drive."""
    from backseat.sim.reneg_unity import DRIVE_FILES, load_authors_drives, to_sim_drive

    drives = load_authors_drives()
    env = LaneFollowEnv(track="reneg-unity", speed=UNITY_SPEED_MPS)
    raw: list[LabeledDrive] = []

    def render(drive: Drive, idx: np.ndarray) -> np.ndarray:
        env.reset(seed=0)
        return env.render_poses(drive.pose[idx])

    for name in DRIVE_FILES:
        a = drives[name]
        keep = np.concatenate([[True], np.diff(a.t) > 0])
        d = to_sim_drive(a, name)
        c = a.correction_deg[keep].astype(np.float32)
        if mode.authors_rows is not None:
            n = mode.authors_rows
            d = subsample_drive(d, np.arange(min(n, len(d))))
            c = c[:n]
        raw.append(LabeledDrive(name, d, c, render))
    n_seg = max(1, int(round(mode.authors_optimal_s / 120.0)))
    for s in range(n_seg):
        seg = mode.authors_optimal_s / n_seg
        renv = LaneFollowEnv(track="reneg-unity", speed=UNITY_SPEED_MPS, time_limit_s=seg + 1)
        d = record(OptimalDriver(), env=renv, seconds=seg, seed=100 + s, frames=False)
        d.meta["name"] = f"optimal-{s}"
        raw.append(LabeledDrive("optimal", d, np.zeros(len(d), np.float32), render))
    log(
        f"  authors' data: {sum(len(d) for k, d, _, _ in raw if k != 'optimal')} logged rows, "
        f"{mode.authors_optimal_s:.0f} s of scripted optimal driving on reneg-unity"
    )
    return feedback_parts(raw)


def datasets(parts: list[Part], names: set[str]) -> dict[str, tuple[FeedbackDataset, FeedbackDataset]]:
    out = {}
    for name in names:
        sel = [p for p in parts if name != "optimal" or p.kind == "optimal"]
        fs = [np.ones_like(p.f) if name == "all_f1" else p.f for p in sel]
        ds = FeedbackDataset.from_drives(
            [p.drive for p in sel],
            fs,
            corrections_deg=[p.c for p in sel],
            approved=[np.zeros(len(p.c), bool) if p.approved is None else p.approved for p in sel],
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
    label = f"train {variant} lr={lr:g} seed={seed}"
    return trainer, {"variant": variant, **fit_recorded(trainer, data[VARIANTS[variant].data][0], label)}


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
                            policy_of(trainer),
                            TEST_PRESET,
                            mode.tune_trials,
                            TUNE_SEED,
                            mode.tune_cap_s or mode.cap_s,
                            reneg_track,
                        )
                    else:
                        ev = run_eval(
                            policy_of(trainer),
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
                    f"val loss {fmt(rec['val_loss'], 4)}, {rec['samples_per_s']:.0f} samples/s"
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
            policy = policy_of(trainer)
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
    phases = [p for p in ("synthetic", "authors") if p in args.parts.split(",")]
    for phase in phases:
        procs = []
        for k, (g, d) in enumerate(zip(groups, dirs, strict=True)):
            d.mkdir(parents=True, exist_ok=True)
            if (out / "results.json").is_file():
                shutil.copy(out / "results.json", d / "results.json")
            cmd = [sys.executable, str(Path(__file__).resolve()), f"--{mode.name}", "--parts", phase]
            cmd += ["--variants", ",".join(g), "--out", str(d), "--threads", "1", "--resume"]
            cmd += ["--device", args.device, "--jobs", "1", "--labeler", args.labeler]
            forwarded = ("seeds", "conditions", "max_steps", "cap")
            cmd += [f"--{k.replace('_', '-')}={v}" for k in forwarded if (v := getattr(args, k)) is not None]
            if args.lr_from is not None:
                cmd += ["--lr-from", str(args.lr_from.resolve())]
            if args.authors_sweep:
                cmd.append("--authors-sweep")
            if k != len(groups) - 1 or args.no_references:  # references run once, in the last job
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
        if phase != phases[-1]:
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
    ap.add_argument("--seeds", default=None, help="override the mode's training seeds (comma-separated)")
    ap.add_argument(
        "--conditions", default=None, help="override the mode's test conditions (comma-separated; 'none')"
    )
    ap.add_argument(
        "--labeler",
        default="calibrated",
        choices=list(LABELER_PRESETS),
        help="the synthetic backseat driver labeling the synthetic drives (backseat.sim.labeler)",
    )
    ap.add_argument("--resume", action="store_true", help="keep results.json's finished experiments")
    ap.add_argument(
        "--jobs", type=int, default=None, help="child processes, 1 thread each (default: 2 for --standard)"
    )
    ap.add_argument("--no-references", action="store_true", help="skip the scripted reference policies")
    ap.add_argument("--max-steps", type=int, default=None, help="override the optimizer steps (0: 5 epochs)")
    ap.add_argument(
        "--cap",
        type=float,
        default=None,
        help="override the episode cap (s) on every test track (procedural, reneg-unity, conditions); "
        "tuning keeps the mode's",
    )
    ap.add_argument(
        "--lr-from",
        type=Path,
        default=None,
        help="skip the sweep: take the chosen lrs from this results.json",
    )
    ap.add_argument(
        "--authors-sweep",
        action="store_true",
        help="sweep the lr on the authors' labels too (else reuse the synthetic experiment's)",
    )
    ap.add_argument(
        "--report", action="store_true", help="only rewrite report.md and charts from results.json"
    )
    args = ap.parse_args(argv)
    mode = MODES[args.mode or "quick"]
    if args.variants:
        mode = replace(mode, variants=tuple(args.variants.split(",")))
    if args.seeds:
        mode = replace(mode, seeds=tuple(int(x) for x in args.seeds.split(",")))
    if args.conditions:
        mode = replace(
            mode, conditions=() if args.conditions == "none" else tuple(args.conditions.split(","))
        )
    if args.max_steps is not None:
        mode = replace(mode, max_steps=args.max_steps or None)
    if args.cap is not None:
        tune_cap = mode.tune_cap_s or mode.cap_s
        mode = replace(
            mode, tune_cap_s=tune_cap, cap_s=args.cap, unity_cap_s=args.cap, condition_cap_s=args.cap
        )
    if args.authors_sweep:
        mode = replace(mode, authors_sweep=True)
    lr_source: dict[str, float] | None = None
    if args.lr_from is not None:
        lr_source = json.loads(args.lr_from.read_text())["experiments"]["synthetic"]["selected_lr"]
    labeled_by = "" if args.labeler == "calibrated" else f"-{args.labeler}"
    out = args.out or ROOT / "bench" / "results" / f"reproduce-{mode.name}{labeled_by}"
    if args.report:
        rewrite_report(out, write_report)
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
        old = read_results(out)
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
        labeler = LABELER_PRESETS[args.labeler]
        parts = record_synthetic(mode, log, labeler)
        state.exp("synthetic")["record_s"] = round(time.perf_counter() - t0, 1)
        # the synthetic labels depend on the labeler's defaults: keep them with the results
        state.exp("synthetic")["annotator"] = {"preset": args.labeler, **labeler.describe()}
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
            variants = tuple(v for v in mode.authors_variants if v in mode.variants)  # this job's share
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
