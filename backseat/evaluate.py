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


def evaluate(
    policy: Policy,
    env_factory: Callable[[], Any] | None = None,
    *,
    trials: int = 8,
    seed: int = 0,
    max_seconds: float | None = None,
    interventions: bool = False,
    video_dir: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    **env_kwargs: Any,
) -> EvaluationResult:
    """Drive ``policy`` for ``trials`` independent trials and measure it.

    ``env_factory()`` builds the environment (default: ``LaneFollowEnv(split="eval",
    **env_kwargs)``); ``max_seconds`` shortens trials below the environment's time limit;
    ``interventions=True`` puts the car back on the road after each failure and drives on to
    the time limit (for interventions per km) instead of ending the trial; ``video_dir``
    writes ``trial-XX.webm`` (VP8) per trial; ``progress(trial, trials)`` after each trial.
    """
    if trials < 1:
        raise ValueError(f"trials={trials}: need at least 1")
    env = env_factory() if env_factory is not None else _default_env(**env_kwargs)
    base = env.unwrapped
    results = EvaluationResult()
    try:
        for k, trial_seed in enumerate(trial_seeds(seed, trials)):
            obs, info = env.reset(seed=trial_seed)
            if hasattr(policy, "bind"):
                policy.bind(env)
            if hasattr(policy, "reset"):
                policy.reset()
            fps = float(getattr(base, "fps", env.metadata.get("render_fps", 20)))
            limit = float(getattr(base, "time_limit_s", math.inf))
            if max_seconds is not None:
                limit = min(limit, max_seconds)
            writer = None
            video = None
            if video_dir is not None:
                import cv2

                video = str(Path(video_dir) / f"trial-{k:02d}.webm")
                writer = _open_video(Path(video), fps, (obs.shape[1], obs.shape[0]))
            lats: list[float] = []
            outs: list[float] = []
            n_fail = 0
            first_fail: tuple[float, float, tuple[float, float], str] | None = None
            reason = "time_limit"
            t = 0.0
            while True:
                if writer is not None:
                    writer.write(cv2.cvtColor(obs, cv2.COLOR_RGB2BGR))
                raw = float(np.asarray(policy(obs), dtype=np.float64).reshape(-1)[0])
                if not math.isfinite(raw):
                    raise ValueError(f"trial {k}: the policy returned {raw!r}")
                outs.append(raw)
                obs, _, terminated, truncated, info = env.step(
                    np.array([np.clip(raw, -1.0, 1.0)], np.float32)
                )
                t = float(info.get("t", t + 1.0 / fps))
                lats.append(abs(float(info.get("lateral", 0.0))))
                if terminated:
                    n_fail += 1
                    if first_fail is None:
                        first_fail = (
                            t,
                            float(info.get("s", 0.0)),
                            (float(info.get("x", 0.0)), float(info.get("y", 0.0))),
                            str(info.get("reason") or "off_road"),
                        )
                    if interventions and hasattr(base, "intervene") and t < limit - 1e-9:
                        base.intervene()
                        obs = base._obs
                        continue
                    reason = first_fail[3]
                    break
                if truncated or t >= limit - 1e-9:
                    break
            if writer is not None:
                writer.release()
            distance = float(info.get("distance", 0.0))
            outs_a = np.asarray(outs)
            if first_fail is not None:
                lasted, end_s, end_xy, reason = first_fail
            else:
                lasted, end_s = t, float(info.get("s", 0.0))
                end_xy = (float(info.get("x", 0.0)), float(info.get("y", 0.0)))
            results.trials.append(
                TrialResult(
                    trial=k,
                    seed=trial_seed,
                    time_lasted_s=lasted,
                    distance_m=distance,
                    mean_abs_lateral_m=float(np.mean(lats)) if lats else 0.0,
                    interventions=n_fail,
                    interventions_per_km=n_fail / max(distance / 1000.0, 1e-3),
                    smoothness=float(np.mean(np.abs(np.diff(outs_a)))) if len(outs_a) > 1 else 0.0,
                    saturated_share=float(np.mean(np.abs(outs_a) > 0.95)) if len(outs_a) else 0.0,
                    reason=reason,
                    end_s=end_s,
                    end_xy=end_xy,
                    track=info.get("track"),
                    track_seed=info.get("track_seed"),
                    steps=len(outs),
                    video=video,
                )
            )
            if progress is not None:
                progress(k + 1, trials)
    finally:
        env.close()
    return results
