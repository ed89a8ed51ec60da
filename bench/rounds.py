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
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from backseat.drive import Drive  # noqa: E402
from backseat.experiments.demos import PAPER_MINUTES, record_demo_mix  # noqa: E402
from backseat.experiments.machine import cpu_text  # noqa: E402
from backseat.experiments.parts import (  # noqa: E402
    LabeledDrive,
    Part,
    describe_parts,
    feedback_parts,
    minutes_of,
    rendered_by,
    subsample_drive,
)
from backseat.experiments.report import fmt, interpretation, write_markdown  # noqa: E402
from backseat.experiments.results import RunState, read_results, rewrite_report  # noqa: E402
from backseat.nets import NET_DEFAULTS  # noqa: E402
from backseat.sim.demonstrators import optimal_theta  # noqa: E402
from backseat.sim.drive_along import TakeoverSettings  # noqa: E402
from backseat.sim.env import LaneFollowEnv  # noqa: E402
from backseat.sim.intervener import INTERVENER_PRESETS  # noqa: E402
from backseat.sim.labeler import Annotator  # noqa: E402
from backseat.sim.live import LiveDrive  # noqa: E402
from backseat.sim.rollout import rollout as drive_with_interventions  # noqa: E402
from backseat.train import TrainConfig, Trainer  # noqa: E402
from bench.charts import PALETTE, bgr, nice_ticks, text  # noqa: E402
from bench.reproduce import (  # noqa: E402
    MODES as REPRODUCE_MODES,
)
from bench.reproduce import (  # noqa: E402
    TEST_PRESET,
    TEST_SEED,
    VARIANTS,
    datasets,
    make_policy,
    run_eval,
    train_run,
)

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Arm:
    label: str
    variant: str
    """The bench/reproduce.py variant that trains the arm's models."""
    protocol: str
    """How its rollouts or extra data are labeled, for the report."""
    rollouts: str | None = None
    """Who labels its rollouts: ``annotator`` the calibrated synthetic backseat driver;
    ``expert`` the privileged expert's steering; ``prompt`` the same driver without its reaction
    delay and smoothing (``PROMPT``); ``aligned`` the calibrated driver's labels, each moved back
    by its reaction delay to the frame it answers (``align_to_reaction``), what a product could do
    with people's labels; ``live:<preset>`` drive-alongs with that synthetic intervener (the model
    drives, the intervener takes over; labeled by the drive-along itself). None: the arm adds
    scripted demonstrations instead of rollouts."""


ARMS = {
    "feedback": Arm(
        "Rounds + synthetic backseat driver (corrected)",
        "corrected",
        "the synthetic backseat driver labels the rollouts (corrected loss)",
        "annotator",
    ),
    "bc": Arm(
        "BC on more demonstrations",
        "bc",
        "more scripted demonstrations instead of rollouts, behavioral cloning (threshold + α 0)",
    ),
    "dagger": Arm(
        "DAgger, expert labels (corrected)",
        "corrected",
        "the rollouts labeled with the privileged expert's steering (`optimal_theta`), corrected "
        "loss, i.e. regression toward the expert (the upper bound a perfect critic gives)",
        "expert",
    ),
    "demos": Arm(
        "Corrected on more demonstrations",
        "corrected",
        "the corrected loss on the bc arm's data (more demonstrations instead of rollouts), so "
        "feedback vs demos isolates on-policy data from more data under the same loss",
    ),
    "feedback-prompt": Arm(
        "Rounds + prompt backseat driver (corrected)",
        "corrected",
        "the feedback arm's driver without its 0.8 s reaction delay and 0.3 s smoothing labels the "
        "rollouts (corrected loss)",
        "prompt",
    ),
    "feedback-aligned": Arm(
        "Rounds + synthetic driver, labels moved 0.8 s earlier",
        "corrected",
        "the feedback arm's driver labels the rollouts, and each correction is moved back 0.8 s (its "
        "reaction delay) to the frame it answers; a drive's last 0.8 s have no answer and are "
        "dropped from training but counted in the minutes (corrected loss)",
        "aligned",
    ),
    "live-human-like": Arm(
        "Live rounds + human-like intervener (corrected)",
        "corrected_approvals",
        "drive-alongs of model k−1 with the human-like synthetic intervener (takes over past 1 m or "
        "10° after a 0.5–0.8 s reaction, steers like the expert, hands back when recovered), labeled "
        "by the drive-along: takeover frames the person's steering, approved frames 0 (corrected loss); "
        "minutes are the whole drive-along",
        "live:human-like",
    ),
    "live-nudging": Arm(
        "Live rounds + human-like intervener that nudges (corrected)",
        "corrected_approvals",
        "the live-human-like arm with the intervener also nudging on the frames it lets the model "
        "drive, as the calibrated synthetic backseat driver would label them (gain 1.3, 0.8 s late, "
        "0.3 s smoothing, within the takeover threshold; recorded, not applied); added after "
        "live-human-like's first two seeds, before its own first run",
        "live:human-like-nudging",
    ),
    "live-takeovers": Arm(
        "Live rounds + human-like intervener, takeover frames only (corrected)",
        "corrected",
        "drive-alongs as in live-human-like (of this arm's model k−1), trained on their takeover frames "
        "alone (HG-DAgger): "
        "the frames the intervener let be are dropped from training but counted in the minutes; "
        "added after the live-human-like and live-nudging runs, before its own first run",
        "live-takeovers:human-like",
    ),
    "live-default": Arm(
        "Live rounds + human-like intervener, the product's training (corrected)",
        "corrected",
        "drive-alongs as in live-human-like, trained as a Backseat job trains them: the corrected "
        "loss with TrainConfig.approved_weight at its default 0, so the frames the intervener let "
        "be weigh nothing (found by backseat.interventions.approved_mask from the saved drive-along) "
        "and its takeovers and nudges train; minutes are the whole drive-along. Added with that "
        "default, after the live-takeovers arm pointed to it, and run on six new training seeds "
        "(6-11) beside demos and dagger in --weak-start-live-default",
        "live:human-like",
    ),
    "live-prompt": Arm(
        "Live rounds + prompt intervener (corrected)",
        "corrected_approvals",
        "the live-human-like arm with the intervener reacting at once (no reaction delay)",
        "live:prompt",
    ),
}
"""Every arm a mode can run. ``demos`` was added to ``--standard`` after its first (seed 0) run.
The last two are the rollouts of arm (a) labeled another way."""
PROMPT = replace(Annotator(), delay_s=0.0, smoothing_s=0.0)
"""The calibrated synthetic backseat driver without its 0.8 s reaction delay and 0.3 s
smoothing (gain and noise kept)."""
DEFAULT_ARMS = ("feedback", "bc", "dagger", "demos")
OFFLINE_BEST = {"time_s": 119.3, "minutes": 10.0}
"""The best offline result the target refers to (bench/reproduce.py --standard: the
corrected target, 16 held-out tracks, 120 s cap)."""
Raw = LabeledDrive


@dataclass(frozen=True)
class Mode:
    name: str
    demo_minutes: float
    """Minutes of round-0 demonstrations (the paper's kind mix)."""
    demo_segment_s: float
    """Demonstrations are recorded in segments of this long, each on its own track."""
    rounds: int
    """Rounds after round 0."""
    rollout_minutes: float
    """Minutes of rollout (or, for BC, of extra demonstrations) per round."""
    rollout_segment_s: float
    """Each rollout drives one track for this long (a new track seed per segment)."""
    batch_size: int = 32
    epochs: int = 30
    max_steps: int | None = 600
    patience: int | None = 4
    seed: int = 0
    trials: int = 8
    cap_s: float = 120.0
    arms: tuple[str, ...] = DEFAULT_ARMS
    """The arms this mode runs (keys of ``ARMS``). Model 0 is always trained, as
    ``feedback-r0`` (the feedback arm's round 0), whether or not the feedback arm runs."""


MODES = {
    "quick": Mode(
        "quick",
        demo_minutes=0.25,
        demo_segment_s=5.0,
        rounds=1,
        rollout_minutes=5 / 60,
        rollout_segment_s=5.0,
        batch_size=16,
        epochs=1,
        max_steps=2,
        trials=1,
        cap_s=3.0,
    ),
    "standard": Mode(
        "standard",
        demo_minutes=5.0,
        demo_segment_s=50.0,
        rounds=3,
        rollout_minutes=1.5,
        rollout_segment_s=30.0,
    ),
    # Fixed 2026-12-20 after --standard showed its model 0 never left the road in a rollout (so
    # its rounds had no recoveries to label) and before any run of this mode: a smaller start
    # whose models should fail in their rollouts, ending at the target's 5 minutes.
    "weak-start": Mode(
        "weak-start",
        demo_minutes=2.0,
        demo_segment_s=20.0,
        rounds=3,
        rollout_minutes=1.0,
        rollout_segment_s=30.0,
    ),
    # Fixed 2026-12-20 (evening) before any run of this mode, after --weak-start's synthetic-
    # driver rounds fell short of DAgger's: is the driver's late, smoothed answer the reason?
    # The same sizes and rollouts as --weak-start, labeled three ways: the calibrated driver
    # (the same-run control), the driver without delay or smoothing, and the calibrated
    # driver's labels moved 0.8 s earlier.
    "weak-start-labelers": Mode(
        "weak-start-labelers",
        demo_minutes=2.0,
        demo_segment_s=20.0,
        rounds=3,
        rollout_minutes=1.0,
        rollout_segment_s=30.0,
        arms=("feedback", "feedback-prompt", "feedback-aligned"),
    ),
    # Fixed 2026-12-22 before any run of this mode: --weak-start's sizes, seeds and model 0 with
    # rounds of live interventions by each synthetic intervener preset (issue: live rounds with
    # the human-like intervener at >= 90% of trials at the cap with <= 5 engaged minutes, and
    # ahead of more demonstrations with an interval excluding 0; compared per seed with the
    # committed --weak-start runs by bench/rounds_summary.py --with).
    "weak-start-live": Mode(
        "weak-start-live",
        demo_minutes=2.0,
        demo_segment_s=20.0,
        rounds=3,
        rollout_minutes=1.0,
        rollout_segment_s=30.0,
        arms=("live-human-like", "live-nudging", "live-prompt", "live-takeovers"),
    ),
    # Fixed 2026-12-22 12:30 before any run of this mode or arm: the product's default training
    # of drive-alongs (TrainConfig.approved_weight 0), chosen after the exploratory live-takeovers
    # arm, tested on six new training seeds (6-11; the tracks, intervener seeds and test tracks
    # are --weak-start's) beside the two arms it is compared with, run in the same processes.
    "weak-start-live-default": Mode(
        "weak-start-live-default",
        demo_minutes=2.0,
        demo_segment_s=20.0,
        rounds=3,
        rollout_minutes=1.0,
        rollout_segment_s=30.0,
        arms=("demos", "dagger", "live-default"),
    ),
}

DEMO_TRACKS = 1000
"""Track seeds of the round-0 demonstrations: bench/reproduce.py's (1000 * (kind + 1) + segment)."""
EXTRA_DEMO_TRACKS = 300_000
"""Track seeds of BC's extra demonstrations: 300000 + 1000 * round + 100 * kind + segment."""
ROLLOUT_TRACKS = 200_000
"""Track seeds of the rollouts: 200000 + 1000 * round + segment (the same for arms a and c)."""
RESTART_TRACKS = 500
"""A drive-along the car left the road in goes on, for the segment's remaining time, on track
seed ``ROLLOUT_TRACKS + 1000 * round + segment + RESTART_TRACKS * j`` (j-th restart)."""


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
        return make_policy(trainer)
    t0 = time.perf_counter()
    trainer, rec = train_run(variant, lr, mode.seed, data, rmode, device)
    policy = make_policy(trainer)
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


# ---- report -----------------------------------------------------------------------------------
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
