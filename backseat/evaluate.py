"""Evaluate a steering policy in a simulator: time lasted and what AV papers also report.

A policy is any callable ``policy(obs) -> float`` taking an (H, W, 3) uint8 RGB frame and
returning steering in [-1, 1] (outputs outside are clipped, and counted as saturated). A
policy object with a ``bind(env)`` method (the scripted demonstrators) is bound to the
environment before each trial; one with ``reset()`` is reset before each trial.

Each trial resets the environment with its own seed, spawned from ``seed`` by
``numpy.random.SeedSequence``, so trials are independent: different start positions,
disturbance streams and — with the default environment — evaluation-split tracks that no
training drive was recorded on.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

Policy = Callable[[np.ndarray], float]

METRICS = (
    "time_lasted_s",
    "distance_m",
    "mean_abs_lateral_m",
    "interventions_per_km",
    "smoothness",
    "saturated_share",
)
FAILURES = ("off_road", "no_progress")


@dataclass
class TrialResult:
    trial: int
    seed: int
    time_lasted_s: float
    """Simulated seconds until the first failure (or the whole trial without one)."""
    distance_m: float
    """Progress along the track over the whole trial."""
    mean_abs_lateral_m: float
    """Mean |offset from the middle of the road| over the steps driven."""
    interventions: int
    """Failures: with ``interventions=True`` each one put the car back and the trial went on."""
    interventions_per_km: float
    smoothness: float
    """Mean |Δθ̂| between consecutive steps (normalized steering)."""
    saturated_share: float
    """Share of steps with |θ̂| > 0.95."""
    reason: str
    """Why the trial ended: off_road, no_progress or time_limit."""
    end_s: float
    """Where on the lap (metres along the centreline) the first failure or the end happened."""
    end_xy: tuple[float, float]
    track: str | None = None
    track_seed: int | None = None
    steps: int = 0
    video: str | None = None


@dataclass
class EvaluationResult:
    trials: list[TrialResult] = field(default_factory=list)

    def summary(self) -> dict[str, dict[str, float]]:
        """Per metric: mean, std (population), min and max over trials."""
        out: dict[str, dict[str, float]] = {}
        for m in METRICS:
            v = np.array([getattr(t, m) for t in self.trials], dtype=np.float64)
            if len(v) == 0:
                continue
            out[m] = {
                "mean": float(v.mean()),
                "std": float(v.std()),
                "min": float(v.min()),
                "max": float(v.max()),
            }
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"trials": [asdict(t) for t in self.trials], "summary": self.summary()}

    def __str__(self) -> str:
        s = self.summary().get("time_lasted_s")
        if not s:
            return "no trials"
        return (
            f"time lasted {s['mean']:.1f} ± {s['std']:.1f} s (min {s['min']:.1f}, "
            f"max {s['max']:.1f}) over {len(self.trials)} trials"
        )


def trial_seeds(seed: int, trials: int) -> list[int]:
    """Independent per-trial seeds spawned from one evaluation seed."""
    return [int(c.generate_state(1)[0]) for c in np.random.SeedSequence(seed).spawn(trials)]


def _default_env(**kwargs: Any):
    from backseat.sim.env import LaneFollowEnv

    kwargs.setdefault("split", "eval")
    return LaneFollowEnv(**kwargs)


SIMULATORS = ("lanefollow", "carracing")


def env_factory(
    simulator: str = "lanefollow", track: str = "paper-like", track_seed: int | None = None
) -> Callable[[], Any]:
    """The environment to evaluate on, by name: the built-in simulator on a track preset
    (a new evaluation-split track per trial unless ``track_seed`` is given) or the fixed
    ``reneg-unity`` track, or gymnasium's CarRacing-v3 with the four-wheel rule."""
    if simulator == "carracing":
        from backseat.sim.carracing import make_carracing

        return lambda: make_carracing()  # raises ImportError naming Box2D when it is missing
    if simulator != "lanefollow":
        raise ValueError(f"simulator {simulator!r} is not one of {', '.join(SIMULATORS)}")
    from backseat.sim.env import LaneFollowEnv

    return lambda: LaneFollowEnv(track=track, track_seed=track_seed, split="eval")


def _open_video(path: Path, fps: float, size: tuple[int, int]):
    import cv2

    path.parent.mkdir(parents=True, exist_ok=True)
    # VP8 in WebM plays in Chromium; OpenCV's wheel cannot write H.264 and mp4v does not play
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"VP80"), fps, size)
    if not writer.isOpened():
        raise RuntimeError(f"{path}: OpenCV cannot write VP8 WebM here")
    return writer


class _Trial:
    """One trial's running state: its environment, the last observation and what it measured."""

    def __init__(
        self,
        k: int,
        seed: int,
        env: Any,
        *,
        max_seconds: float | None,
        interventions: bool,
        video_dir: str | Path | None,
    ) -> None:
        self.k, self.seed, self.env, self.base = k, seed, env, env.unwrapped
        self.interventions = interventions
        self.obs, self.info = env.reset(seed=seed)
        self.fps = float(getattr(self.base, "fps", env.metadata.get("render_fps", 20)))
        self.limit = float(getattr(self.base, "time_limit_s", math.inf))
        if max_seconds is not None:
            self.limit = min(self.limit, max_seconds)
        self.writer = None
        self.video: str | None = None
        if video_dir is not None:
            self.video = str(Path(video_dir) / f"trial-{k:02d}.webm")
            self.writer = _open_video(Path(self.video), self.fps, (self.obs.shape[1], self.obs.shape[0]))
        self.lats: list[float] = []
        self.outs: list[float] = []
        self.n_fail = 0
        self.first_fail: tuple[float, float, tuple[float, float], str] | None = None
        self.reason = "time_limit"
        self.t = 0.0
        self.done = False
        self._write_frame()

    def _write_frame(self) -> None:
        if self.writer is not None:
            import cv2

            self.writer.write(cv2.cvtColor(self.obs, cv2.COLOR_RGB2BGR))

    def step(self, raw: float) -> None:
        """Apply the policy's output for the current observation; sets ``done`` at the end."""
        if not math.isfinite(raw):
            raise ValueError(f"trial {self.k}: the policy returned {raw!r}")
        self.outs.append(raw)
        self.obs, _, terminated, truncated, info = self.env.step(
            np.array([min(max(raw, -1.0), 1.0)], np.float32)
        )
        self.info = info
        self.t = float(info.get("t", self.t + 1.0 / self.fps))
        self.lats.append(abs(float(info.get("lateral", 0.0))))
        if terminated:
            self.n_fail += 1
            if self.first_fail is None:
                self.first_fail = (
                    self.t,
                    float(info.get("s", 0.0)),
                    (float(info.get("x", 0.0)), float(info.get("y", 0.0))),
                    str(info.get("reason") or "off_road"),
                )
            if self.interventions and hasattr(self.base, "intervene") and self.t < self.limit - 1e-9:
                self.obs = self.base.intervene()
                self._write_frame()
                return
            self.reason = self.first_fail[3]
            self._finish()
            return
        if truncated or self.t >= self.limit - 1e-9:
            self._finish()
            return
        self._write_frame()

    def fraction(self) -> float:
        """How far this trial is: simulated time out of its limit (0 without a limit)."""
        if self.done:
            return 1.0
        return min(self.t / self.limit, 1.0) if math.isfinite(self.limit) and self.limit > 0 else 0.0

    def _finish(self) -> None:
        self.done = True
        if self.writer is not None:
            self.writer.release()
            self.writer = None

    def result(self) -> TrialResult:
        info = self.info
        distance = float(info.get("distance", 0.0))
        outs = np.asarray(self.outs)
        if self.first_fail is not None:
            lasted, end_s, end_xy, reason = self.first_fail
        else:
            lasted, end_s, reason = self.t, float(info.get("s", 0.0)), self.reason
            end_xy = (float(info.get("x", 0.0)), float(info.get("y", 0.0)))
        return TrialResult(
            trial=self.k,
            seed=self.seed,
            time_lasted_s=lasted,
            distance_m=distance,
            mean_abs_lateral_m=float(np.mean(self.lats)) if self.lats else 0.0,
            interventions=self.n_fail,
            interventions_per_km=self.n_fail / max(distance / 1000.0, 1e-3),
            smoothness=float(np.mean(np.abs(np.diff(outs)))) if len(outs) > 1 else 0.0,
            saturated_share=float(np.mean(np.abs(outs) > 0.95)) if len(outs) else 0.0,
            reason=reason,
            end_s=end_s,
            end_xy=end_xy,
            track=info.get("track"),
            track_seed=info.get("track_seed"),
            steps=len(outs),
            video=self.video,
        )


def batchable(policy: Any) -> bool:
    """A policy that can steer many trials at once: it has ``steer_batch`` and keeps no
    per-trial state (nothing to ``bind`` or ``reset``)."""
    return hasattr(policy, "steer_batch") and not hasattr(policy, "bind") and not hasattr(policy, "reset")


def evaluate(
    policy: Policy,
    env_factory: Callable[[], Any] | None = None,
    *,
    trials: int = 8,
    seed: int = 0,
    max_seconds: float | None = None,
    interventions: bool = False,
    video_dir: str | Path | None = None,
    video_trials: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    on_step: Callable[[float], None] | None = None,
    parallel: int | None = None,
    **env_kwargs: Any,
) -> EvaluationResult:
    """Drive ``policy`` for ``trials`` independent trials and measure it.

    ``env_factory()`` builds the environment (default: ``LaneFollowEnv(split="eval",
    **env_kwargs)``); ``max_seconds`` shortens trials below the environment's time limit;
    ``interventions=True`` puts the car back on the road after each failure and drives on to
    the time limit (for interventions per km) instead of ending the trial; ``video_dir``
    writes ``trial-XX.webm`` (VP8) for the first ``video_trials`` trials (default: every
    trial). Encoding is most of a trial's cost: measured on 2 cores, 8 trials with a video each
    drove 71-171 steps/s against 446-664 without (the encoder's threads also slow the network's
    forward pass), so the service records one. ``progress(done, trials)`` after each trial;
    ``on_step(fraction)`` after every step of the trials driven side by side, with the share of
    the evaluation done (finished trials, and each running trial's simulated time out of its
    limit), since side-by-side trials all finish near the end.

    ``parallel`` trials are driven side by side, each in its own environment, with one
    batched forward pass of the policy per step (default: all trials at once for a
    :func:`batchable` policy, else one at a time). Each trial's result depends only on its
    seed, so the results equal the one-at-a-time loop's for the same seed (up to the last
    bits a network's batched arithmetic may differ by).
    """
    if trials < 1:
        raise ValueError(f"trials={trials}: need at least 1")
    batched = batchable(policy)
    width = 1 if not batched else (trials if parallel is None else max(1, min(parallel, trials)))
    if parallel is not None and parallel > 1 and not batched:
        raise ValueError("parallel > 1 needs a policy with steer_batch and no per-trial bind/reset")

    def make_env() -> Any:
        return env_factory() if env_factory is not None else _default_env(**env_kwargs)

    envs = [make_env() for _ in range(width)]
    pending = list(enumerate(trial_seeds(seed, trials)))[::-1]
    done: list[TrialResult] = []
    slots: list[_Trial | None] = [None] * width

    def start(slot: int) -> None:
        if not pending:
            slots[slot] = None
            return
        k, trial_seed = pending.pop()
        env = envs[slot]
        record = video_dir is not None and (video_trials is None or k < video_trials)
        trial = _Trial(
            k,
            trial_seed,
            env,
            max_seconds=max_seconds,
            interventions=interventions,
            video_dir=video_dir if record else None,
        )
        if hasattr(policy, "bind"):
            policy.bind(env)
        if hasattr(policy, "reset"):
            policy.reset()
        slots[slot] = trial

    try:
        for i in range(width):
            start(i)
        while any(tr is not None for tr in slots):
            active = [(i, tr) for i, tr in enumerate(slots) if tr is not None]
            if batched:
                raws = np.asarray(
                    policy.steer_batch(np.stack([tr.obs for _, tr in active])),  # type: ignore[attr-defined]
                    dtype=np.float64,
                ).reshape(-1)
            else:
                raws = np.array(
                    [float(np.asarray(policy(tr.obs), dtype=np.float64).reshape(-1)[0]) for _, tr in active]
                )
            for (i, tr), raw in zip(active, raws, strict=True):
                tr.step(float(raw))
                if tr.done:
                    done.append(tr.result())
                    if progress is not None:
                        progress(len(done), trials)
                    start(i)
            if on_step is not None:
                running = sum(tr.fraction() for tr in slots if tr is not None and not tr.done)
                on_step(min(1.0, (len(done) + running) / trials))
    finally:
        for left in slots:
            if left is not None and left.writer is not None:
                left.writer.release()
        for env in envs:
            env.close()
    return EvaluationResult(trials=sorted(done, key=lambda r: r.trial))
