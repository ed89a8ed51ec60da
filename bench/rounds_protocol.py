"""What bench/rounds.py compares and how much: the arms (who labels what), the modes (sizes
of the rounds) and the track seeds. Kept apart from the runner so the reports
(bench/rounds_report.py, bench/rounds_summary.py) name the arms without importing it."""

from __future__ import annotations

from dataclasses import dataclass, replace

from backseat.experiments.parts import LabeledDrive
from backseat.sim.labeler import Annotator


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


Raw = LabeledDrive
"""A recorded drive with its corrections and how to render its frames."""
