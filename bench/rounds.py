"""On-policy rounds (DAgger-style) with the synthetic backseat driver, against cloning more
demonstrations and against DAgger with the privileged expert's steering.

    .venv/bin/python bench/rounds.py --quick        # seconds of driving, 2 steps: a smoke run
    .venv/bin/python bench/rounds.py --standard     # the committed experiment (2 CPU cores)
    .venv/bin/python bench/rounds.py --weak-start --out bench/results/rounds-weak-start
                                                    # 2 min of demonstrations, 3 rounds of 1 min
    .venv/bin/python bench/rounds.py --weak-start-labelers --out bench/results/rounds-labelers
                                                    # the same, rollouts labeled three ways
    .venv/bin/python bench/rounds.py --weak-start-live --out bench/results/rounds-live
                                                    # the same sizes, rounds of live interventions

Protocol (fixed before any run; the sizes are the mode's, written into the report):

- Round 0: the paper's demonstrations (scripted optimal + swerve / lane-change drives in the
  paper's proportions, on training-split ``paper-like`` tracks, ``demo_minutes`` in all),
  labeled by the synthetic backseat driver (``backseat.sim.labeler.Annotator``, defaults);
  model 0 is trained with the ``corrected`` loss (the product default).
- Round k >= 1: model k-1 drives new training-split ``paper-like`` tracks (a new track seed
  per rollout segment, ``rollout_minutes`` per round); after each failure the car is put back
  on the road (``env.intervene()``, as ``evaluate(interventions=True)`` does) and the rollout
  goes on; a rollout is cut into drives at its interventions. Theta is the steering the car
  drove with (the model's command after the steering-rate limit, as ``backseat.sim.record``
  logs it). The rollouts join the data and a new model is trained from scratch on rounds <= k.
- Arms, each at the same minutes of driving per round:
  (a) ``feedback``: the synthetic backseat driver labels the rollouts; ``corrected`` loss.
  (b) ``bc``: instead of rollouts, more scripted demonstrations (same kind mix, new tracks),
      labeled by the synthetic backseat driver; behavioral cloning (threshold + alpha 0:
      MSE on the frames with f > 0), round 0 included.
  (c) ``dagger``: the rollouts are labeled with the privileged expert's steering
      (``optimal_theta`` at each frame's pose: the correction is ``(optimal - theta) * theta_max``,
      so the corrected target is the expert's steering: the upper bound a perfect critic gives).
      Round 0 is arm (a)'s model 0 (same data, same loss); only rollouts get expert labels.
- ``--weak-start-labelers`` runs ``--weak-start``'s sizes with the feedback arm and two more
  labelings of the same rollouts (``Arm.rollouts``): the driver without its reaction delay and
  smoothing (``feedback-prompt``), and the calibrated driver's labels moved back by its delay
  (``feedback-aligned``): is the driver's late answer why its rounds trail DAgger's?
- ``--weak-start-live`` (fixed 2026-12-22 before any run of it) runs ``--weak-start``'s sizes,
  demonstrations, training seeds, test tracks and model 0 (the feedback arm's, retrained: its
  test trials must equal the committed run's for the arms to pair with the committed ones) with
  rounds of **live interventions**, one arm per synthetic intervener preset
  (``backseat.sim.intervener.INTERVENER_PRESETS``: ``live-human-like``, ``live-prompt``). Round
  k's data are drive-alongs of model k-1 (``backseat.sim.drive_along.DriveAlong`` with the default
  ``TakeoverSettings``, driven by the intervener's stick and button, exactly the product's state
  machine): the same training-split tracks (``ROLLOUT_TRACKS + 1000 k + segment``, a ``LiveDrive``
  started from its track seed), the same ``rollout_minutes`` per round. The model steers until
  the intervener takes over; a drive's θ is the model's steering, its labels
  ``DriveAlong.labels()`` (takeover frames: the person's steering minus the model's; approved
  frames: 0), corrected loss. Every frame is kept and counted: the minutes are the whole
  drive-along (every engaged minute), not only the takeovers. If the car leaves the road despite
  the intervener, the segment's remaining time is a new drive-along on a fresh track (seed
  ``+ RESTART_TRACKS · j``) and the failure is counted as an intervention.
  ``live-nudging`` (the ``human-like-nudging`` intervener, which also nudges on the frames it
  lets be, as the calibrated backseat driver labels) was added 2026-12-22 09:20 after seeds 0-1
  of ``live-human-like`` (round 3: 1/8 and 4/8 at the cap, model 0 6/8 and 5/8) and before any
  run of it: on the frames the human-like intervener approved, the expert's steering differed
  from the model's by 4° on average (a third by more than 5°), so approvals taught the model its
  own errors. ``live-takeovers`` (the same drive-alongs trained on their takeover frames alone,
  HG-DAgger's data, approvals dropped but counted in the minutes) was added 09:50 after those runs
  and before any run of it, to test that reading.
- Feedback f is computed as in ``bench/reproduce.py`` (5 degree tolerance, normalized by the
  largest correction over the arm's labeled drives, optimal drives f = 1; 2 fps, flip-augmented,
  85:15 block split). The corrected loss does not read f; BC keeps the frames with f > 0.
- Training: the core ``Trainer`` at the network's default lr (no sweep), one training seed,
  until the validation loss stops improving (``patience``) or ``max_steps``, best weights kept.
- Test: every model on the same held-out evaluation-split ``paper-like`` tracks (``trials``,
  ``cap_s``, seed ``TEST_SEED`` of bench/reproduce.py). Reported: time lasted mean ± std over
  trials and the share of trials at the cap, against minutes of driving in the training data
  (demonstrations + rollouts: every minute a person would label).
- Target (issue): a round reaches the best offline result (~120 s, the cap, with ~10 minutes
  of labeled driving) with at most half of those minutes. Read here as: >= 90% of trials at the
  cap with <= 5 minutes of driving.

Writes ``results.json``, ``report.md`` and ``rounds.png`` into ``--out`` (default
``bench/results/rounds``) after every model; ``--resume`` skips models already in results.json
(their weights are kept in ``<out>/models`` so later rounds can roll them out again).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from backseat.drive import Drive  # noqa: E402
from backseat.experiments.demos import PAPER_MINUTES, record_demo_mix  # noqa: E402
from backseat.experiments.evaluation import run_eval  # noqa: E402
from backseat.experiments.parts import (  # noqa: E402
    LabeledDrive,
    Part,
    describe_parts,
    feedback_parts,
    minutes_of,
    rendered_by,
    subsample_drive,
)
from backseat.experiments.results import RunState, read_results, rewrite_report  # noqa: E402
from backseat.experiments.training import policy_of  # noqa: E402
from backseat.nets import NET_DEFAULTS  # noqa: E402
from backseat.sim.demonstrators import optimal_theta  # noqa: E402
from backseat.sim.drive_along import TakeoverSettings  # noqa: E402
from backseat.sim.env import LaneFollowEnv  # noqa: E402
from backseat.sim.intervener import INTERVENER_PRESETS  # noqa: E402
from backseat.sim.labeler import Annotator  # noqa: E402
from backseat.sim.live import LiveDrive  # noqa: E402
from backseat.sim.rollout import rollout as drive_with_interventions  # noqa: E402
from backseat.train import TrainConfig, Trainer  # noqa: E402
from bench.reproduce import datasets, train_run  # noqa: E402
from bench.reproduce_protocol import MODES as REPRODUCE_MODES  # noqa: E402
from bench.reproduce_protocol import TEST_PRESET, TEST_SEED, VARIANTS  # noqa: E402
from bench.rounds_protocol import (  # noqa: E402
    ARMS,
    DEMO_TRACKS,
    EXTRA_DEMO_TRACKS,
    MODES,
    PROMPT,
    RESTART_TRACKS,
    ROLLOUT_TRACKS,
    Mode,
    Raw,
)
from bench.rounds_report import write_report  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


# ---- data -------------------------------------------------------------------------------------
def record_demos(
    minutes: float, segment_s: float, track_base: int, seed_base: int, log: Callable[[str], None]
) -> list[Raw]:
    """``minutes`` of scripted demonstrations in the paper's kind mix, labeled by the synthetic
    backseat driver (``backseat.experiments.demos.record_demo_mix``): round 0 on reproduce's
    tracks (``track_base`` ``DEMO_TRACKS``: 1000 * (kind + 1) + segment), BC's extra drives on
    ``track_base + 100 * kind + segment``."""
    return record_demo_mix(
        minutes / sum(PAPER_MINUTES.values()),
        segment_s,
        track_base=None if track_base == DEMO_TRACKS else track_base,
        seed_base=seed_base,
        log=log,
    )


def rollout(
    policy: Any, track_seed: int, seconds: float, seed: int
) -> tuple[list[Drive], LaneFollowEnv, int]:
    """Drive ``policy`` for ``seconds`` on one training track, putting the car back on the road
    after each failure (``backseat.sim.rollout``). Returns the drives (the rollout cut at its
    interventions), the environment (for labels and frames) and the number of interventions."""
    env = LaneFollowEnv(track=TEST_PRESET, split="train", track_seed=track_seed, time_limit_s=seconds + 1)
    r = drive_with_interventions(policy, env, seconds, seed, name=f"rollout-{track_seed}")
    return r.drives, env, r.interventions


def expert_corrections(drive: Drive, env: LaneFollowEnv) -> np.ndarray:
    """Degrees that take each frame's theta to the privileged optimal controller's steering."""
    track = env.track
    assert track is not None
    opt = np.empty(len(drive))
    hint: int | None = None
    for i, (x, y, yaw) in enumerate(drive.pose.astype(np.float64)):
        hint = int(track.project(np.array([[x, y]]), hint).index[0])
        opt[i] = optimal_theta(track, x, y, yaw, float(drive.speed[i]), env.vehicle, hint=hint)
    return ((opt - drive.theta) * drive.theta_max_deg).astype(np.float32)


def align_to_reaction(drive: Drive, c: np.ndarray, delay_s: float) -> tuple[Drive, np.ndarray]:
    """Moves each correction back by the labeler's reaction delay, to the frame it answers:
    frame i gets the correction given ``delay_s`` later. The drive's last ``delay_s`` have no
    answer in it, so they are dropped."""
    n = int(np.searchsorted(drive.t, drive.t[-1] - delay_s + 1e-9))
    answered = np.interp(drive.t[:n] + delay_s, drive.t, c).astype(np.float32)
    return subsample_drive(drive, np.arange(n)), answered


def record_rollouts(
    policy: Any, mode: Mode, round_k: int, labels: str, log: Callable[[str], None]
) -> tuple[list[Raw], dict[str, Any]]:
    """``mode.rollout_minutes`` of ``policy`` on new training tracks, labeled as
    ``Arm.rollouts`` says for ``labels``."""
    if labels.startswith("live:"):
        return record_drive_alongs(policy, mode, round_k, labels.removeprefix("live:"), log)
    if labels.startswith("live-takeovers:"):
        preset = labels.removeprefix("live-takeovers:")
        return record_drive_alongs(policy, mode, round_k, preset, log, takeovers_only=True)
    total = mode.rollout_minutes * 60.0
    n_seg = max(1, int(round(total / mode.rollout_segment_s)))
    raw: list[Raw] = []
    failures, frames, dropped = 0, 0, 0
    for s in range(n_seg):
        track_seed = ROLLOUT_TRACKS + 1000 * round_k + s
        seed = 10_000 * round_k + s
        drives, env, n_fail = rollout(policy, track_seed, total / n_seg, seed)
        failures += n_fail
        assert env.track is not None
        for k, d in enumerate(drives):
            frames += len(d)
            if labels == "expert":
                c = expert_corrections(d, env)
            elif labels == "prompt":
                c = replace(PROMPT, seed=seed * 100 + k).label(d, env.track, env.vehicle)
            else:
                c = Annotator(seed=seed * 100 + k).label(d, env.track, env.vehicle)
            if labels == "aligned":
                n = len(d)
                d, c = align_to_reaction(d, c, Annotator().delay_s)
                dropped += n - len(d)
                if len(d) < 2:
                    continue
            raw.append(LabeledDrive("rollout", d, c, rendered_by(env)))
    minutes = frames / 20.0 / 60.0
    stats = {
        "minutes": round(minutes, 3),
        "unanswered_minutes_dropped": round(dropped / 20.0 / 60.0, 3),
        "segments": n_seg,
        "interventions": failures,
        "interventions_per_min": round(failures / max(minutes, 1e-9), 2),
    }
    log(f"  rollouts round {round_k} ({labels}): {minutes:.2f} min, {failures} interventions")
    return raw, stats


def record_drive_alongs(
    policy: Any,
    mode: Mode,
    round_k: int,
    preset: str,
    log: Callable[[str], None],
    takeovers_only: bool = False,
) -> tuple[list[Raw], dict[str, Any]]:
    """``mode.rollout_minutes`` of drive-alongs of ``policy`` with the synthetic intervener
    ``preset`` on the rollouts' training tracks, each labeled by its drive-along.
    ``takeovers_only``: keep only the takeover spans for training (the rest is counted as
    dropped minutes)."""
    total = mode.rollout_minutes * 60.0
    n_seg = max(1, int(round(total / mode.rollout_segment_s)))
    settings = TakeoverSettings()
    raw: list[Raw] = []
    failures = frames = takeovers = takeover_frames = approved = dropped = 0
    approved_gap: list[float] = []
    for s in range(n_seg):
        left = int(round(total / n_seg * 20.0))  # steps (20 Hz) still to drive on this segment
        j = 0
        while left >= 2:
            track_seed = ROLLOUT_TRACKS + 1000 * round_k + s + RESTART_TRACKS * j
            live = LiveDrive(track=TEST_PRESET, seed=track_seed, time_limit_s=left / 20.0)
            iv = replace(INTERVENER_PRESETS[preset], seed=10_000 * round_k + 100 * s + j)
            da = iv.drive_along(policy, live, settings)
            d = da.to_drive(None, meta={"name": f"drive-along-{track_seed}", "intervener": iv.describe()})
            n = len(d)
            left -= n
            frames += n
            failures += live.reason != "time_limit"
            summary = d.meta["drive_along"]
            takeovers += summary["takeovers"]
            takeover_frames += summary["takeover_frames"]
            approved += summary["approved_frames"]
            # how right the approvals were: the expert's correction on the frames let be
            ok = np.asarray(da.kinds()) == "approved"
            approved_gap += np.abs(expert_corrections(d, live.env)[ok]).tolist()
            render = rendered_by(live.env)
            if takeovers_only:
                for a, b in (d.meta.get("interventions") or {}).get("spans", []):
                    if b - a >= 2:
                        dropped -= b - a
                        idx = np.arange(a, b)
                        # a span alone: its frames are renumbered, so the drive-along's meta
                        # (frame indices of the whole drive) stays behind
                        span = replace(subsample_drive(d, idx), meta={"name": d.meta["name"]})
                        raw.append(LabeledDrive("rollout", span, da.labels()[idx], render))
                dropped += n
            elif n >= 2:
                raw.append(LabeledDrive("rollout", d, da.labels(), render))
            j += 1
    minutes = frames / 20.0 / 60.0
    stats = {
        "minutes": round(minutes, 3),
        "unanswered_minutes_dropped": round(dropped / 20.0 / 60.0, 3),
        "segments": n_seg,
        "interventions": failures,
        "interventions_per_min": round(failures / max(minutes, 1e-9), 2),
        "takeovers": takeovers,
        "takeovers_per_min": round(takeovers / max(minutes, 1e-9), 2),
        "takeover_share": round(takeover_frames / max(frames, 1), 4),
        "approved_share": round(approved / max(frames, 1), 4),
        "approved_expert_gap_deg": round(float(np.mean(approved_gap)), 2) if approved_gap else None,
        "approved_expert_gap_over_5deg": round(float(np.mean(np.asarray(approved_gap) > 5.0)), 3)
        if approved_gap
        else None,
        "intervener": INTERVENER_PRESETS[preset].describe(),
        "takeover_settings": settings.to_dict(),
    }
    log(
        f"  drive-alongs round {round_k} ({preset}): {minutes:.2f} min, {takeovers} takeovers "
        f"({stats['takeover_share']:.0%} of frames), {failures} left the road"
    )
    return raw, stats


# ---- bookkeeping ------------------------------------------------------------------------------
def new_state(out: Path, mode: Mode, args: dict[str, Any], old: dict[str, Any] | None) -> RunState:
    """The run's results document (``models``), going on from ``old`` when resumed."""
    state = RunState(
        out, format="backseat-rounds/1", mode=mode, args=args, report=write_report, sections={"models": {}}
    )
    if old is not None:
        state.resume(old, keep=("models",))
    return state


# ---- training ---------------------------------------------------------------------------------
def train_model(
    state: RunState,
    name: str,
    arm: str,
    round_k: int,
    raw: list[Raw],
    mode: Mode,
    device: str,
    log: Callable[[str], None],
    extra: dict[str, Any],
    dropped_minutes: float = 0.0,
) -> Any:
    """Train (or, resumed, load) one model on ``raw``, test it, save the results; returns its
    policy. ``dropped_minutes``: driving that was labeled but is not in ``raw`` (the
    unanswered ends of aligned rollouts), counted in the model's minutes."""
    variant = ARMS[arm].variant
    rmode = replace(
        REPRODUCE_MODES["standard"],
        batch_size=mode.batch_size,
        epochs=mode.epochs,
        max_steps=mode.max_steps,
        patience=mode.patience,
    )
    lr = NET_DEFAULTS["pilotnet"].lr
    weights = state.out / "models" / f"{name}.pt"
    parts: list[Part] = feedback_parts(raw)
    data = datasets(parts, {"all"})
    done = state.doc["models"].get(name)
    if done and weights.is_file():
        tr, _ = data["all"]
        v = VARIANTS[variant]
        trainer = Trainer(TrainConfig(**v.train, lr=lr, seed=mode.seed, device=device), tr, None)
        trainer.net.load_state_dict(torch.load(weights, map_location=device))
        log(f"  {name}: kept from results.json ({done['time_mean']:.1f} s)")
        return policy_of(trainer)
    t0 = time.perf_counter()
    trainer, rec = train_run(variant, lr, mode.seed, data, rmode, device)
    policy = policy_of(trainer)
    weights.parent.mkdir(parents=True, exist_ok=True)
    (weights.parent / ".gitignore").write_text("*\n")
    torch.save(trainer.net.state_dict(), weights)
    train_s = time.perf_counter() - t0
    ev = run_eval(policy, TEST_PRESET, mode.trials, TEST_SEED, mode.cap_s, None)
    eval_s = time.perf_counter() - t0 - train_s
    times = [t["time_lasted_s"] for t in ev["trials"]]
    at_cap = [t["reason"] == "time_limit" for t in ev["trials"]]
    rec.pop("history", None)
    state.doc["models"][name] = {
        "arm": arm,
        "round": round_k,
        "minutes": round(minutes_of(raw) + dropped_minutes, 3),
        "data": describe_parts(parts),
        "train": rec,
        "test": ev,
        "time_mean": float(np.mean(times)),
        "time_std": float(np.std(times)),
        "share_at_cap": float(np.mean(at_cap)),
        "train_wall_s": round(train_s, 1),
        "eval_wall_s": round(eval_s, 1),
        **extra,
    }
    m = state.doc["models"][name]
    log(
        f"  {name}: {m['minutes']:.2f} min of driving, {rec['steps']} steps "
        f"(best {rec['best_step']}), val {rec['val_loss']:.4g}; test {m['time_mean']:.1f} ± "
        f"{m['time_std']:.1f} s, {m['share_at_cap']:.0%} at cap; train {train_s:.0f} s, eval {eval_s:.0f} s"
    )
    state.save()
    return policy


# ---- the experiment ---------------------------------------------------------------------------
def round0_training(arm: str) -> dict[str, Any]:
    """The training settings of an arm's round-0 model (demonstrations alone)."""
    train = dict(VARIANTS[ARMS[arm].variant].train)
    train.pop("approved_weight", None)
    return train


def run(mode: Mode, state: RunState, device: str, log: Callable[[str], None]) -> None:
    t0 = time.perf_counter()
    demos = record_demos(mode.demo_minutes, mode.demo_segment_s, DEMO_TRACKS, 0, log)
    state.doc["demo_record_s"] = round(time.perf_counter() - t0, 1)
    state.doc["annotator"] = Annotator().describe()
    data: dict[str, list[Raw]] = {arm: list(demos) for arm in mode.arms}
    dropped: dict[str, float] = {arm: 0.0 for arm in mode.arms}
    rolling = [arm for arm in mode.arms if ARMS[arm].rollouts]
    policies: dict[str, Any] = {}
    log(f"round 0: {minutes_of(demos):.2f} min of demonstrations")
    p0 = train_model(state, "feedback-r0", "feedback", 0, demos, mode, device, log, {})
    for arm in rolling:
        policies[arm] = p0
    # every arm with model 0's loss has model 0 as its round 0 (same data, same loss)
    # round 0 is demonstrations alone, with no approved frames: the approved weight is moot there
    same_as_0 = [
        a for a in mode.arms if a != "feedback" and round0_training(a) == round0_training("feedback")
    ]
    # (feedback-r0 is model 0 even when the feedback arm does not run: reports skip its row)
    for arm in same_as_0:
        if f"{arm}-r0" not in state.doc["models"]:
            state.doc["models"][f"{arm}-r0"] = {
                **state.doc["models"]["feedback-r0"],
                "arm": arm,
                "same_as": "feedback-r0",
            }
            state.save()
    for arm in mode.arms:
        if arm != "feedback" and arm not in same_as_0:
            train_model(state, f"{arm}-r0", arm, 0, demos, mode, device, log, {})
    for k in range(1, mode.rounds + 1):
        log(f"round {k}")
        for arm in rolling:
            new, stats = record_rollouts(policies[arm], mode, k, str(ARMS[arm].rollouts), log)
            data[arm] += new
            dropped[arm] += stats["unanswered_minutes_dropped"]
            policies[arm] = train_model(
                state, f"{arm}-r{k}", arm, k, data[arm], mode, device, log, {"rollout": stats}, dropped[arm]
            )
        demo_arms = [arm for arm in mode.arms if not ARMS[arm].rollouts]
        if demo_arms:
            extra_demos = record_demos(
                mode.rollout_minutes, mode.rollout_segment_s, EXTRA_DEMO_TRACKS + 1000 * k, 1000 * k, log
            )
            for arm in demo_arms:
                data[arm] += extra_demos
                train_model(state, f"{arm}-r{k}", arm, k, data[arm], mode, device, log, {})


# ---- main -------------------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group()
    for m in MODES:
        g.add_argument(f"--{m}", dest="mode", action="store_const", const=m)
    ap.add_argument("--out", type=Path, default=None, help="output folder (default bench/results/rounds)")
    ap.add_argument("--rounds", type=int, default=None, help="override the mode's rounds after round 0")
    ap.add_argument("--seed", type=int, default=None, help="override the training seed (default 0)")
    ap.add_argument(
        "--arms", default=None, help=f"override the mode's arms, comma-separated, of {', '.join(ARMS)}"
    )
    ap.add_argument(
        "--resume",
        action="store_true",
        help="skip the models already in results.json (their arms stay in the report, whatever --arms says)",
    )
    ap.add_argument("--report", action="store_true", help="only rewrite report.md and rounds.png")
    args = ap.parse_args(argv)
    mode = MODES[args.mode or "quick"]
    if args.rounds is not None:
        mode = replace(mode, rounds=args.rounds)
    if args.seed is not None:
        mode = replace(mode, seed=args.seed)
    if args.arms is not None:
        arms = tuple(a.strip() for a in args.arms.split(",") if a.strip())
        unknown = sorted(set(arms) - set(ARMS))
        if unknown or not arms:
            ap.error(f"--arms: unknown {unknown}" if unknown else "--arms: name at least one arm")
        mode = replace(mode, arms=arms)
    out = args.out or ROOT / "bench" / "results" / "rounds"
    if args.report:
        rewrite_report(out, write_report)
        return 0
    # 1 thread: the machine has 2 cores shared with other benchmarks
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    device = "cuda" if torch.cuda.is_available() else "cpu"
    old = read_results(out) if args.resume and (out / "results.json").is_file() else None
    state = new_state(out, mode, {k: str(v) for k, v in vars(args).items()}, old)
    state.doc["mode_config"] = asdict(mode)
    # resumed with other --arms: the arms already in results.json stay in the report
    kept = [a for a in (old or {}).get("mode_config", {}).get("arms", []) if a not in mode.arms]
    state.doc["mode_config"]["arms"] = [*kept, *mode.arms]
    cmd = "python bench/rounds.py " + " ".join(sys.argv[1:] if argv is None else argv)
    state.doc["commands"] = [*(old or {}).get("commands", []), cmd.strip()]

    def log(msg: str) -> None:
        print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)

    log(f"rounds --{mode.name}: device {device}, output {out}")
    run(mode, state, device, log)
    state.doc["complete"] = True
    state.save()
    log(f"done in {state.doc['elapsed_s'] / 60:.1f} min: {out / 'report.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
