"""Named test conditions: seeded, fixed presets that put a policy into states the optimal
drive never visits (covariate shift), for the benchmark's harder tests.

Each condition is a :class:`~backseat.sim.env.Disturbances` for the built-in simulator; the
evaluation seeds stay the same, so every model meets the same tracks, starts and disturbance
streams under each condition. They were fixed before any model was run on them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from backseat.sim.env import Disturbances

BASE = Disturbances()


@dataclass(frozen=True)
class Condition:
    description: str
    disturbances: Disturbances


CONDITIONS: dict[str, Condition] = {
    "nominal": Condition("the simulator's default disturbances", BASE),
    "off-centre": Condition(
        "start 1.5 m off the centre line and 10° off the road's direction",
        replace(BASE, start_lateral_m=1.5, start_heading_deg=10.0),
    ),
    "steering-bias": Condition(
        "every command steers 4% of θ_max (2°) to the right: a misaligned rack",
        replace(BASE, steer_bias=0.04),
    ),
    "latency": Condition(
        "0.15 s between the command and the actuator, on top of its 0.08 s lag",
        replace(BASE, command_delay_s=0.15),
    ),
    "gusts": Condition(
        "side gusts three times as strong (0.35 -> 1.05 m/s)",
        replace(BASE, gust_mps=1.05),
    ),
}
