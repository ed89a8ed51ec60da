"""``backseat sim ...``: record demonstrations, label them synthetically, evaluate scripted
drivers and render previews in the built-in simulator."""

from __future__ import annotations

import json
from pathlib import Path

import typer

app = typer.Typer(help="The built-in lane-following simulator.", no_args_is_help=True)


def _bar(total: int, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="step", leave=False)


@app.command()
def record(
    out: Path = typer.Argument(..., help="Directory to write the drive to."),
    driver: str = typer.Option("optimal", help="optimal, swerve or lane_change."),
    side: str | None = typer.Option(None, help="left or right (swerve, lane_change)."),
    minutes: float = typer.Option(1.0, help="Simulated minutes to drive."),
    track: str = typer.Option("paper-like", help="easy, paper-like or hard."),
    track_seed: int = typer.Option(0, help="Track seed (training tracks)."),
    seed: int = typer.Option(0, help="Seed of start position and disturbances."),
    annotators: int = typer.Option(0, help="Also label with this many synthetic annotators."),
    frames: bool = typer.Option(True, help="Store camera frames."),
) -> None:
    """Record a scripted demonstrator's drive in the core's drive format."""
    from backseat.sim.demonstrators import make_driver
    from backseat.sim.record import record as record_drive

    try:
        drv = make_driver(driver, side if driver != "optimal" else None)
    except ValueError as e:
        raise typer.BadParameter(str(e)) from e
    seconds = minutes * 60.0
    with _bar(int(round(seconds * 20)), f"{driver} {side or ''}".strip()) as bar:
        drive = record_drive(
            drv,
            seconds=seconds,
            seed=seed,
            frames=frames,
            track=track,
            track_seed=track_seed,
            progress=lambda k, total: bar.update(1),
        )
    drive.save(out)
    if annotators:
        _label(out, annotators, seed)
    typer.echo(f"{out}: {len(drive)} frames, {drive.duration_s:.1f} s ({drive.meta.get('reason')})")


def _label(drive_dir: Path, n: int, seed: int) -> None:
    from backseat.drive import Drive
    from backseat.sim.labeler import annotators as make_annotators
    from backseat.sim.labeler import track_for_drive
    from backseat.sim.record import save_labels

    drive = Drive.load(drive_dir, frames=False)
    track = track_for_drive(drive)
    for a in make_annotators(n, seed):
        path = save_labels(drive_dir, a.name, drive, a.label(drive, track))
        typer.echo(f"{path}")


@app.command()
def label(
    drive_dir: Path = typer.Argument(..., help="A drive recorded by `backseat sim record`."),
    annotators: int = typer.Option(3, help="Number of synthetic annotators."),
    seed: int = typer.Option(0, help="Seed for the annotators' parameters and noise."),
) -> None:
    """Label a simulated drive with synthetic backseat drivers (labels/<annotator>.csv)."""
    _label(drive_dir, annotators, seed)


@app.command()
def evaluate(
    driver: str = typer.Option("optimal", help="Scripted driver, or 'zero' (steer 0)."),
    side: str | None = typer.Option(None, help="left or right (swerve, lane_change)."),
    track: str = typer.Option("paper-like", help="easy, paper-like or hard."),
    trials: int = typer.Option(8),
    seed: int = typer.Option(0),
    seconds: float = typer.Option(300.0, help="Time cap per trial."),
    video_dir: Path | None = typer.Option(None, help="Write one WebM per trial here."),
    json_out: Path | None = typer.Option(None, "--json", help="Write per-trial results here."),
) -> None:
    """Evaluate a scripted controller on evaluation tracks: time lasted over trials."""
    from backseat.evaluate import evaluate as run_eval
    from backseat.sim.demonstrators import make_driver

    policy = (
        (lambda obs: 0.0) if driver == "zero" else make_driver(driver, side if driver != "optimal" else None)
    )
    with _bar(trials, "trials") as bar:
        res = run_eval(
            policy,
            trials=trials,
            seed=seed,
            track=track,
            time_limit_s=seconds,
            video_dir=video_dir,
            progress=lambda k, n: bar.update(1),
        )
    for t in res.trials:
        typer.echo(
            f"trial {t.trial}: {t.time_lasted_s:6.1f} s  {t.distance_m:7.1f} m  "
            f"|lat| {t.mean_abs_lateral_m:.2f} m  {t.reason}"
        )
    typer.echo(str(res))
    if json_out:
        json_out.write_text(json.dumps(res.to_dict(), indent=2))


@app.command()
def render(
    out: Path = typer.Argument(Path("preview.png"), help="PNG to write."),
    track: str = typer.Option("paper-like"),
    track_seed: int = typer.Option(0),
    s: float = typer.Option(0.0, help="Metres along the track."),
    lateral: float = typer.Option(0.0, help="Metres right of the middle of the road."),
    width: int = typer.Option(160),
    height: int = typer.Option(120),
    supersample: int = typer.Option(1),
    topdown: bool = typer.Option(False, help="Also write <out>-topdown.png."),
) -> None:
    """Render the front camera at a point of a track to a PNG."""
    import cv2

    from backseat.sim.camera import topdown as draw_topdown
    from backseat.sim.env import LaneFollowEnv

    env = LaneFollowEnv(
        track=track, track_seed=track_seed, width=width, height=height, supersample=supersample
    )
    obs, info = env.reset(seed=0, options={"start_s": s, "lateral": lateral, "heading": 0.0})
    cv2.imwrite(str(out), cv2.cvtColor(obs, cv2.COLOR_RGB2BGR))
    if topdown:
        assert env.camera is not None
        img = draw_topdown(env.camera.roadmap, info["x"], info["y"], info["yaw"])
        cv2.imwrite(str(out.with_name(out.stem + "-topdown.png")), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    typer.echo(str(out))
