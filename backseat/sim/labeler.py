"""A synthetic backseat driver: labels a drive the way a person holding a wheel or stick would.

At every frame the annotator compares the demonstrated steering θ with what the optimal
controller (:func:`backseat.sim.demonstrators.optimal_theta`, pure pursuit to the middle of
the road) would steer from the same pose, and holds a correction toward it:

    raw(t)  = gain · (θ_opt(t − delay) − θ(t − delay)) · θ_max_deg       [degrees]
    c(t)    = clip(lowpass_τ(raw)(t) + noise(t), ±saturation_deg), 0 inside the dead zone

with a reaction ``delay``, first-order smoothing ``smoothing_s`` (a hand does not jump),
Ornstein–Uhlenbeck noise of std ``noise_deg`` and the device's range ``saturation_deg``
(22°, the authors' wheel). Corrections follow the drive format's sign convention
(positive = steer more to the right). The optimal steering is judged with a longer look-ahead
(``lookahead_s`` = 1.5 s) than the demonstrators drive with: a person in the back seat cares
where the car is heading, not its next metre.

Defaults (gain 1.3, delay 0.8 s, smoothing 0.3 s, look-ahead 1.5 s, noise 1°) are calibrated
against the authors' real labels by ``bench/calibrate_labeler.py``: on the scripted swerve and
lane-change drives recorded on their track (``reneg-unity``), the share of negative feedback
per drive kind is within 5 percentage points of theirs and the mean |c| outside the 5° dead
zone is 7–11° (theirs 9–14°); see ``bench/results/labeler_calibration.json``.

Labels are per-annotator data, not part of the drive: :meth:`Annotator.label` returns an
(N,) float32 array of degrees, one per frame of the drive.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from backseat.drive import Drive
from backseat.feedback import DEFAULT_DEVICE_RANGE_DEG
from backseat.sim.demonstrators import pure_pursuit
from backseat.sim.dynamics import VehicleParams
from backseat.sim.track import Track


@dataclass(frozen=True)
class Annotator:
    """Parameters of one synthetic annotator (all times in seconds, angles in degrees)."""

    name: str = "synthetic-0"
    gain: float = 1.3
    """Correction per degree of steering error."""
    delay_s: float = 0.8
    """Reaction delay: the correction at t answers the error at t − delay."""
    smoothing_s: float = 0.3
    """Time constant of the hand's first-order smoothing."""
    noise_deg: float = 1.0
    """Stationary std of the correction's noise."""
    noise_tau_s: float = 0.5
    """Correlation time of the noise."""
    saturation_deg: float = DEFAULT_DEVICE_RANGE_DEG
    """The device's range: corrections are clipped to ±this."""
    deadzone_deg: float = 0.0
    """Corrections with |c| at most this are recorded as 0 (the authors' first pass used 5°)."""
    lookahead_s: float = 1.5
    """How far ahead (seconds of travel) the annotator looks when judging where the car should
    be heading: the optimal steering it compares against is pure pursuit to the middle of the
    road with this look-ahead."""
    seed: int = 0

    def label(self, drive: Drive, track: Track, vehicle: VehicleParams | None = None) -> np.ndarray:
        """(N,) float32 corrections in degrees for ``drive`` driven on ``track``."""
        vehicle = vehicle or VehicleParams(theta_max_deg=drive.theta_max_deg)
        n = len(drive)
        if n == 0:
            return np.zeros(0, np.float32)
        opt = np.empty(n)
        hint: int | None = None
        for i in range(n):
            x, y, yaw = (float(v) for v in drive.pose[i])
            if hint is None:
                hint = int(track.project(np.array([[x, y]])).index[0])
            opt[i] = pure_pursuit(
                track, x, y, yaw, float(drive.speed[i]), vehicle, lookahead_s=self.lookahead_s, hint=hint
            )
            hint = int(track.project(np.array([[x, y]]), hint).index[0])
        err_deg = (opt - drive.theta.astype(np.float64)) * drive.theta_max_deg
        t = drive.t
        delayed = np.interp(t - self.delay_s, t, err_deg)
        raw = self.gain * delayed
        out = np.empty(n)
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, 0xB5D]))
        c = raw[0]
        noise = rng.standard_normal() * self.noise_deg
        for i in range(n):
            dt = float(t[i] - t[i - 1]) if i else 0.0
            if self.smoothing_s > 0 and i:
                c += (1 - math.exp(-dt / self.smoothing_s)) * (raw[i] - c)
            else:
                c = raw[i]
            if self.noise_deg > 0 and i:
                a = math.exp(-dt / self.noise_tau_s)
                noise = a * noise + self.noise_deg * math.sqrt(1 - a * a) * rng.standard_normal()
            out[i] = c + (noise if self.noise_deg > 0 else 0.0)
        out = np.clip(out, -self.saturation_deg, self.saturation_deg)
        out[np.abs(out) <= self.deadzone_deg] = 0.0
        return out.astype(np.float32)

    def describe(self) -> dict[str, Any]:
        return {"annotator": "synthetic", **asdict(self)}


LABELER_PRESETS: dict[str, Annotator] = {
    "calibrated": Annotator(),
    # The authors' own labels: 25–45% of frames get positive feedback although the correction
    # is beyond the 5° tolerance (the person asks for more of the same steering: under-
    # correcting driving that feedback still calls good). Ours gives 1–12%; a harder hand
    # (gain 2.5) with a shakier one (noise 3°) gives 20–43% on the scripted swerves and lane
    # changes (tests/core/sim/test_labeler_presets.py checks it).
    "people-like": replace(Annotator(), name="people-like", gain=2.5, noise_deg=3.0),
    "noisy": replace(Annotator(), name="noisy", noise_deg=4.0),
    "late": replace(Annotator(), name="late", delay_s=1.6),
}
"""Named synthetic backseat drivers, fixed before any benchmark runs with them: the calibrated
default and imperfections people measurably have (``bench/reproduce.py --labeler``)."""


def annotators(n: int = 3, seed: int = 0) -> list[Annotator]:
    """``n`` seeded annotators whose parameters spread around the defaults (some react later,
    correct harder, or are noisier), like a team of people."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xA77]))
    base = Annotator()
    out = []
    for i in range(n):
        out.append(
            replace(
                base,
                name=f"synthetic-{i}",
                seed=int(rng.integers(2**31)),
                gain=float(base.gain * rng.uniform(0.7, 1.4)),
                delay_s=float(rng.uniform(0.2, 0.5)),
                smoothing_s=float(rng.uniform(0.08, 0.3)),
                noise_deg=float(rng.uniform(0.5, 2.0)),
            )
        )
    return out


def track_for_drive(drive: Drive) -> Track:
    """Rebuild the track a simulated drive was recorded on, from its meta."""
    from backseat.sim.env import make_track

    meta = drive.meta
    if "track" not in meta:
        raise ValueError("drive meta has no 'track': it was not recorded by backseat.sim")
    return make_track(str(meta["track"]), int(meta.get("track_seed") or 0))
