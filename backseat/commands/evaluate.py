"""``backseat evaluate MODEL``: drive a trained policy in a simulator for N trials."""

from __future__ import annotations

import json
from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    app.command("evaluate")(evaluate_model)


def evaluate_model(
    model: Path = typer.Argument(
        ..., help="an exported model directory (model.pt + config.json) or checkpoint"
    ),
    simulator: str = typer.Option("lanefollow", help="lanefollow or carracing"),
    track: str = typer.Option("paper-like", help="easy, paper-like, hard or reneg-unity"),
    track_seed: int = typer.Option(None, help="a fixed track; default: a new evaluation track per trial"),
    trials: int = typer.Option(8, min=1, help="independent trials (the paper: 8)"),
    seed: int = typer.Option(0, help="spawns the per-trial seeds"),
    max_seconds: float = typer.Option(None, help="cap each trial (default: the simulator's 300 s)"),
    video_dir: Path = typer.Option(None, help="write a .webm per trial here"),
    device: str = typer.Option("cpu", help="cpu, cuda or mps"),
    as_json: bool = typer.Option(False, "--json", help="print per-trial results and the summary as JSON"),
) -> None:
    """Evaluate a trained model: time lasted, distance, lateral offset, smoothness, saturation."""
    from tqdm import tqdm

    from backseat.evaluate import env_factory, evaluate
    from backseat.policy import load_policy

    policy = load_policy(model, device=device, inference="auto")
    with tqdm(total=trials, unit="trial", desc=f"{simulator}/{track}") as bar:
        result = evaluate(
            policy,
            env_factory(simulator, track, track_seed),
            trials=trials,
            seed=seed,
            max_seconds=max_seconds,
            video_dir=video_dir,
            progress=lambda done, total: bar.update(done - bar.n),
        )
    if as_json:
        typer.echo(json.dumps(result.to_dict(), indent=2))
        return
    for name, s in result.summary().items():
        typer.echo(f"{name:>24}: {s['mean']:9.3f} ± {s['std']:.3f}  (min {s['min']:.3f}, max {s['max']:.3f})")
