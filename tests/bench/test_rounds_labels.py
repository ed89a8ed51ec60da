"""How bench/rounds.py's labeler arms label a rollout: the aligned arm gives each frame the
correction the driver gave one reaction delay later, and drops the frames whose answer would
come after the drive ended; the prompt driver answers without that delay."""

from __future__ import annotations

import numpy as np

from backseat.drive import Drive
from backseat.sim.labeler import Annotator
from bench.rounds import PROMPT, align_to_reaction


def _drive(n: int, fps: float = 20.0) -> Drive:
    t = np.arange(n) / fps
    return Drive(
        theta=np.linspace(-0.2, 0.2, n),
        t=t,
        speed=np.full(n, 8.0),
        pose=np.zeros((n, 3)),
        theta_max_deg=50.0,
    )


def test_each_frame_gets_the_correction_given_one_delay_later() -> None:
    d = _drive(100)
    c = np.arange(100, dtype=np.float32)  # frame i's correction is i
    head, answered = align_to_reaction(d, c, 0.8)
    assert len(head) == len(answered) == 100 - 16  # the last 0.8 s (16 frames) have no answer
    assert np.allclose(answered, np.arange(16, 100))
    assert np.array_equal(head.theta, d.theta[:84]) and np.array_equal(head.t, d.t[:84])


def test_a_drive_shorter_than_the_delay_keeps_nothing() -> None:
    head, answered = align_to_reaction(_drive(10), np.zeros(10, np.float32), 0.8)
    assert len(head) == len(answered) == 0


def test_the_prompt_driver_is_the_calibrated_one_without_delay_or_smoothing() -> None:
    base = Annotator()
    assert (PROMPT.delay_s, PROMPT.smoothing_s) == (0.0, 0.0)
    assert (PROMPT.gain, PROMPT.noise_deg, PROMPT.saturation_deg) == (
        base.gain,
        base.noise_deg,
        base.saturation_deg,
    )
