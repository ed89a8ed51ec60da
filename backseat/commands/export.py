"""``backseat export MODEL --format onnx|torchscript``: a file a car's computer runs."""

from __future__ import annotations

from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    app.command("export")(export_model)


def _frame_size(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise typer.BadParameter(f"{text!r}: expected HEIGHTxWIDTH, e.g. 120x160") from None
    if h < 1 or w < 1:
        raise typer.BadParameter(f"{text!r}: height and width must be at least 1")
    return h, w


def export_model(
    model: Path = typer.Argument(
        ..., help="an exported model directory (model.pt + config.json) or checkpoint"
    ),
    fmt: str = typer.Option("onnx", "--format", help="onnx or torchscript"),
    out: Path = typer.Option(
        None, "--out", "-o", help="the file to write (default: model.onnx / model.ts beside MODEL)"
    ),
    frame_size: str = typer.Option(
        None,
        help="the camera frame HEIGHTxWIDTH the model was trained on (default: the simulator's, 120x160)",
    ),
) -> None:
    """Export a trained model with its crop, resize and normalization inside the graph: it takes
    raw uint8 (N, H, W, 3) RGB frames and returns steering in degrees (positive = right). A
    sidecar <file>.json names the input size, theta_max, the sign and the preprocessing."""
    from backseat.export import FORMATS, SUFFIX, ExportError, export
    from backseat.policy import load_policy

    if fmt not in FORMATS:
        raise typer.BadParameter(f"{fmt!r}: expected one of {', '.join(FORMATS)}", param_hint="--format")
    hw = _frame_size(frame_size)
    target = out if out is not None else (model if model.is_dir() else model.parent) / f"model{SUFFIX[fmt]}"
    try:
        policy = load_policy(model)
        info = export(policy, target, fmt=fmt, frame_hw=hw)
    except (ExportError, FileNotFoundError, ValueError) as e:
        typer.echo(f"error: {e}", err=True)
        raise typer.Exit(1) from e
    check = info.sidecar["preprocessing"]["check_against_training"]
    typer.echo(f"wrote {info.path} and {info.sidecar_path}")
    inp = info.sidecar["input"]
    typer.echo(
        f"input {inp['name']}: uint8 (N, {inp['frame_height']}, {inp['frame_width']}, 3) RGB; "
        f"output theta_deg (N,), |theta| <= {info.sidecar['theta_max_deg']:g} deg, positive = right"
    )
    if check["pixels_differing"]:
        typer.echo(
            f"note: the graph's resize differs from training's by {check['max_abs_diff']:g} grey level "
            f"on {check['pixels_differing']} pixels of {check['frames']} check frames",
            err=True,
        )
