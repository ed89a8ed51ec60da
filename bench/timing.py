"""Timing pieces the evaluation benches share: a policy's batched forward passes timed (and
kept, to replay), a replay of them (the simulator and loop alone, on the same trajectories),
and a fixed reference loop whose time says how fast the machine is running right now."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np


class Timed:
    """A ``steer_batch``, timed: the rest of a step is the simulator and the loop around it.
    ``keep_inputs`` batches given to it are kept (for a forward-alone timing on real frames),
    and every answer (for :class:`Replay`)."""

    def __init__(self, steer_batch: Callable[[np.ndarray], Any], keep_inputs: int = 0) -> None:
        self.steer, self.seconds, self.frames = steer_batch, 0.0, 0
        self.keep_inputs = keep_inputs
        self.inputs: list[np.ndarray] = []
        self.outputs: list[np.ndarray] = []

    def steer_batch(self, obs: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        out = np.asarray(self.steer(obs))
        self.seconds += time.perf_counter() - t0
        self.frames += len(obs)
        if len(self.inputs) < self.keep_inputs:
            self.inputs.append(obs.copy())
        self.outputs.append(out)
        return out


class Replay:
    """A batched policy answering with a :class:`Timed` run's outputs in order: the same
    trials driven again with no network, so their time is the simulator and loop alone."""

    def __init__(self, outputs: list[np.ndarray]) -> None:
        self.outputs, self.i = outputs, 0

    def steer_batch(self, obs: np.ndarray) -> np.ndarray:
        out = self.outputs[self.i]
        self.i += 1
        return out


def forward_alone_s_per_frame(steer_batch: Callable[[np.ndarray], Any], batches: list[np.ndarray]) -> float:
    """The median over ``batches`` (twice through) of one forward pass's time, per frame."""
    steer_batch(batches[0])  # warm
    per_frame = []
    for _ in range(2):
        for x in batches:
            t0 = time.perf_counter()
            steer_batch(x)
            per_frame.append((time.perf_counter() - t0) / len(x))
    return float(np.median(per_frame))


def reference_loop_ms(repeats: int = 3) -> float:
    """Best of ``repeats`` of a fixed single-threaded pure-Python loop, in ms: the machine's
    state (lower is faster: runs are comparable only at a like time)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        acc = 0
        for i in range(300_000):
            acc += i * i % 7
        best = min(best, time.perf_counter() - t0)
    return round(best * 1e3, 2)
