"""A synthetic intervener: a person driving along with a model (:mod:`backseat.sim.drive_along`)
who takes the wheel when the car goes wrong, the live counterpart of the synthetic backseat
driver (:mod:`backseat.sim.labeler`).

It watches online, one step at a time, seeing only what the car has done so far (the pose
behind the frame on screen):

- **watching**: the stick at rest (every frame the model drives is approved), until the car is
  more than ``takeover_lateral_m`` off the middle of the road or its heading is more than
  ``takeover_heading_deg`` off the road's;
- **reacting**: the person has seen it; ``delay_s`` (+ a uniform draw of up to
  ``delay_spread_s``, new for every takeover) later they take over, whatever the car did since;
- **steering**: the takeover button held, the stick where the expert would steer from the car's
  pose (pure pursuit to the middle of the road, :func:`backseat.sim.demonstrators.pure_pursuit`,
  the scripted demonstrators' look-ahead), until the car has been within
  ``recovered_lateral_m`` and ``recovered_heading_deg`` for ``recovered_s``;
- **handing back**: the button released, the stick still steering like the expert but held
  within the takeover threshold (a hand easing off), for the settings' ``hold_s``; then the stick
  is at rest again and the model has the wheel. Going wrong again meanwhile takes over again at
  once (the person's eyes are still on it).

It can also **nudge** while it watches (``nudge_gain`` > 0): hold the correction the synthetic
backseat driver (:class:`backseat.sim.labeler.Annotator`) would, online: gain · (θ_opt − θ) ·
θ_max answering the error ``nudge_delay_s`` ago (θ_opt pure pursuit with the driver's longer
look-ahead ``nudge_lookahead_s``), smoothed over ``nudge_smoothing_s``, as a stick within the
takeover threshold (at most threshold · ``nudge_range_deg``), 0 inside ``nudge_deadzone``: the
drive-along records it as a correction and does not apply it. No noise (unlike the driver).

It produces the stick and button :meth:`backseat.sim.drive_along.DriveAlong.step` takes, so the
benchmark and the tests drive the product's own state machine. Its hands are the expert's
(exact, no noise): the presets differ in when the person acts, not in how well they steer.

Presets (:data:`INTERVENER_PRESETS`, fixed before any benchmark ran with them):

- ``prompt``: no reaction delay (the bound a delay costs).
- ``human-like-nudging``: ``human-like`` that also nudges with the calibrated backseat driver's
  gain, delay, smoothing and look-ahead (added 2026-12-22 after the first two seeds of
  ``bench/rounds.py --weak-start-live``, before any run with it: on the frames ``human-like``
  lets be, the expert's steering differed from the model's by 4° on average, a third of them by
  more than 5°, and those approvals were teaching the model its own errors).
- ``human-like``: a reaction of 0.5–0.8 s, uniform per takeover (mean 0.65 s). Source: Green
  (2000), "How long does it take to stop? Methodological analysis of driver perception-brake
  times", Transportation Human Factors 2(3):195–216: drivers fully aware of when and where the
  signal comes react in about 0.70–0.75 s (detecting it and moving the foot to the brake);
  unexpected but common signals take about 1.25 s, surprises about 1.5 s. A person driving along
  is the fully aware case (watching for exactly this, thumb already on the stick, no foot to
  move), so 0.5–0.8 s: Green's figure, and up to 0.2 s less for the movement a thumb does not
  make. Takeover-request studies of automated driving report 2–3 s, but for drivers taken out of
  the loop by another task; they are not this setting.

The takeover and recovery bounds are the same for both presets and were chosen from the road's
geometry, not fitted to people (no such data exists here): the expert drives the middle of a
two-lane road 7.4 m wide (the car leaves it about 4.5 m off the middle), so 1 m off the middle
or 10° off the road's heading is clearly not where the expert would be, yet leaves room for a
0.8 s reaction (10° at 10 m/s drifts 1.4 m in 0.8 s). ``bench/calibrate_intervener.py`` measures
what the presets do on the benchmark's rollouts (reaction from the first wrong frame to the
first frame the person steered, takeovers per minute, share of frames steered) and writes
``bench/results/intervener_calibration.json``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from typing import Any, Literal

import numpy as np

from backseat.sim.demonstrators import LOOKAHEAD_S, pure_pursuit
from backseat.sim.drive_along import DriveAlong, TakeoverSettings
from backseat.sim.labeler import Annotator
from backseat.sim.live import LiveDrive

Phase = Literal["watching", "reacting", "steering", "handing_back"]


@dataclass(frozen=True)
class Intervener:
    """Parameters of one synthetic intervener (seconds, metres, degrees)."""

    name: str = "human-like"
    takeover_lateral_m: float = 1.0
    """Takes over when the car is more than this off the middle of the road..."""
    takeover_heading_deg: float = 10.0
    """...or its heading more than this off the road's."""
    recovered_lateral_m: float = 0.3
    """Hands back once the car is within this of the middle..."""
    recovered_heading_deg: float = 3.0
    """...and within this of the road's heading..."""
    recovered_s: float = 0.5
    """...for this long."""
    delay_s: float = 0.5
    """Reaction delay: the takeover comes this long after the first wrong frame..."""
    delay_spread_s: float = 0.3
    """...plus a uniform draw of up to this, new for every takeover."""
    lookahead_s: float = LOOKAHEAD_S
    """The expert's pure-pursuit look-ahead (seconds of travel)."""
    nudge_gain: float = 0.0
    """Nudges while watching: correction per degree of steering error (0: no nudges)."""
    nudge_delay_s: float = 0.0
    """A nudge answers the error this long ago."""
    nudge_smoothing_s: float = 0.0
    """Time constant of the nudging hand's first-order smoothing."""
    nudge_lookahead_s: float = 1.5
    """Look-ahead of the steering a nudge compares against (where the car should be heading)."""
    nudge_deadzone: float = 0.05
    """Nudges below this share of full stick are the stick at rest (the input settings' dead
    zone, ``deadZone`` in frontend/src/lib/labeling/mapping.ts)."""
    seed: int = 0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if name in ("name", "seed"):
                continue
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if self.recovered_lateral_m > self.takeover_lateral_m:
            raise ValueError("recovered_lateral_m must be at most takeover_lateral_m")
        if self.recovered_heading_deg > self.takeover_heading_deg:
            raise ValueError("recovered_heading_deg must be at most takeover_heading_deg")

    def watch(self, drive_along: DriveAlong) -> Watch:
        """A watcher of ``drive_along`` from its first step."""
        return Watch(self, drive_along)

    def drive_along(
        self,
        policy: Callable[[np.ndarray], float],
        live: LiveDrive,
        settings: TakeoverSettings | None = None,
        on_frame: Callable[[np.ndarray], None] | None = None,
    ) -> DriveAlong:
        """Drive ``live`` to its end with ``policy`` (the model: frame -> steering) and this
        intervener at the stick. ``on_frame`` gets each frame the model saw (to keep them)."""
        da = DriveAlong(live, settings)
        watch = self.watch(da)
        while not da.ended:
            obs = live.obs
            if on_frame is not None:
                on_frame(obs)
            stick, button = watch.inputs()
            da.step(float(policy(obs)), stick, button)
        return da

    def describe(self) -> dict[str, Any]:
        return {"annotator": "synthetic-intervener", **asdict(self)}


class Watch:
    """One intervener watching one drive-along: :meth:`inputs` before every step."""

    def __init__(self, intervener: Intervener, drive_along: DriveAlong) -> None:
        self.intervener = intervener
        self.drive_along = drive_along
        self.phase: Phase = "watching"
        self.phases: list[Phase] = []
        """The phase at every step so far (what the person was doing)."""
        self.wrong_at: list[int] = []
        """Per takeover, the step at which the person first saw the car go wrong."""
        self._rng = np.random.default_rng(np.random.SeedSequence([intervener.seed, 0x1E7]))
        self._act_at = 0
        self._since = 0
        self._seen: list[tuple[float, float, float, float, int]] = []
        self._err_deg: list[float] = []
        self._nudge_deg = 0.0

    def _steps(self, seconds: float) -> int:
        return int(round(seconds * self.drive_along.live.fps))

    def inputs(self) -> tuple[float, bool]:
        """(stick, button) for the next step, from the state the car is in now."""
        iv, da = self.intervener, self.drive_along
        live, settings = da.live, da.settings
        info = live.info
        k = live.n_frames
        lateral = abs(float(info["lateral"]))
        heading = abs(math.degrees(float(info["heading_error"])))
        wrong = lateral > iv.takeover_lateral_m or heading > iv.takeover_heading_deg
        recovered = lateral < iv.recovered_lateral_m and heading < iv.recovered_heading_deg
        if self.phase == "watching" and wrong:
            delay = iv.delay_s + (
                float(self._rng.uniform(0.0, iv.delay_spread_s)) if iv.delay_spread_s else 0.0
            )
            self.phase, self._act_at = "reacting", k + self._steps(delay)
            self.wrong_at.append(k)
        if self.phase == "reacting" and k >= self._act_at:
            self.phase, self._since = "steering", 0
        if self.phase == "handing_back":
            if wrong:
                self.phase, self._since = "steering", 0
            elif k - self._act_at >= self._steps(settings.hold_s):
                self.phase = "watching"  # the hold is over: the model has the wheel this step
        if self.phase == "steering":
            self._since = self._since + 1 if recovered else 0
            if self._since >= self._steps(iv.recovered_s):
                self.phase, self._act_at = "handing_back", k
        self.phases.append(self.phase)
        self._seen.append(
            (float(info["x"]), float(info["y"]), float(info["yaw"]), float(info["speed"]), live.env.hint)
        )
        if self.phase in ("watching", "reacting"):
            return (self._nudge() if iv.nudge_gain > 0 else 0.0), False
        self._nudge_deg = 0.0
        expert = self._expert(k, iv.lookahead_s)
        if self.phase == "steering":
            return expert, True
        return float(np.clip(expert, -settings.threshold, settings.threshold)), False

    def _expert(self, j: int, lookahead_s: float) -> float:
        """The expert's steering from the pose of step ``j``."""
        track = self.drive_along.live.env.track
        assert track is not None  # a LiveDrive's env has its track from the start
        x, y, yaw, speed, hint = self._seen[j]
        return pure_pursuit(
            track, x, y, yaw, speed, self.drive_along.live.env.vehicle, lookahead_s=lookahead_s, hint=hint
        )

    def _nudge(self) -> float:
        """The nudging stick for this step (see the module docstring)."""
        iv, da = self.intervener, self.drive_along
        records = da.records
        theta_max = da.live.env.vehicle.theta_max_deg
        while len(self._err_deg) < len(records):  # the steps driven since the last call
            j = len(self._err_deg)
            self._err_deg.append((self._expert(j, iv.nudge_lookahead_s) - records[j].model_theta) * theta_max)
        # the newest error known is the last step's: the model's steering of this step is not in
        answered = len(records) - max(1, self._steps(iv.nudge_delay_s))
        # nothing to answer before the first step, nor about steps the person steered
        raw = (
            iv.nudge_gain * self._err_deg[answered]
            if answered >= 0 and records[answered].who == "model"
            else 0.0
        )
        dt = 1.0 / da.live.fps
        a = 1.0 - math.exp(-dt / iv.nudge_smoothing_s) if iv.nudge_smoothing_s > 0 else 1.0
        self._nudge_deg += a * (raw - self._nudge_deg)
        stick = float(
            np.clip(
                self._nudge_deg / da.settings.nudge_range_deg, -da.settings.threshold, da.settings.threshold
            )
        )
        return 0.0 if abs(stick) < iv.nudge_deadzone else stick


_DRIVER = Annotator()
"""The calibrated synthetic backseat driver, whose hand the nudging preset borrows."""

INTERVENER_PRESETS: dict[str, Intervener] = {
    "prompt": replace(Intervener(), name="prompt", delay_s=0.0, delay_spread_s=0.0),
    "human-like": Intervener(),
    "human-like-nudging": replace(
        Intervener(),
        name="human-like-nudging",
        nudge_gain=_DRIVER.gain,
        nudge_delay_s=_DRIVER.delay_s,
        nudge_smoothing_s=_DRIVER.smoothing_s,
        nudge_lookahead_s=_DRIVER.lookahead_s,
    ),
}
"""Named synthetic interveners, fixed before any benchmark runs with them (see the module
docstring for the reaction figures' source)."""
