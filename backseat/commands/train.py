"""``backseat train`` and ``backseat feedback``."""

from __future__ import annotations

import inspect
import json
from pathlib import Path
from typing import Any, Optional

import typer

from backseat.feedback import DEFAULT_FEEDBACK, FeedbackParams
from backseat.fields import cli_help, settings

_FEEDBACK_HELP = {f.name: cli_help(f) for f in settings(FeedbackParams)}


def register(app: typer.Typer) -> None:
    # `train` hands its arguments to the real command, made on first use: its options come
    # from TrainConfig, whose module imports torch, which `backseat --help` should not wait for
    app.command(
        "train",
        context_settings={"allow_extra_args": True, "ignore_unknown_options": True},
        add_help_option=False,
        help=_TRAIN_HELP + " Options: backseat train --help.",
    )(_train_entry)
    app.command("feedback")(feedback)


def _train_entry(ctx: typer.Context) -> None:
    train_command().main(list(ctx.args), prog_name=ctx.command_path)


def train_command() -> Any:
    """The click command of ``backseat train``, its options generated from TrainConfig."""
    train.__signature__ = inspect.Signature(_parameters())  # type: ignore[attr-defined]
    train.__annotations__ = {p.name: p.annotation for p in _parameters()} | {"return": None}
    single = typer.Typer(add_completion=False)
    single.command(help=_TRAIN_HELP)(train)
    return typer.main.get_command(single)


_KW = inspect.Parameter.KEYWORD_ONLY
FEEDBACK_OPTIONS = ("eps_deg", "normalize")
"""The feedback settings ``backseat train`` and ``backseat feedback`` take (one group: the
drives; the scope and the annotators' aggregate are the server's)."""


def _parameters() -> list[inspect.Parameter]:
    """``backseat train``'s options: its own (the data, the output, the process), then every
    TrainConfig setting and the feedback settings, generated (backseat.fields.cli_parameters)."""
    from backseat.feedback import FeedbackParams
    from backseat.fields import cli_parameters
    from backseat.presets import DEFAULT_PRESET, PRESETS
    from backseat.train import TrainConfig

    def own(name: str, annotation: Any, default: Any, *decls: str, help: str) -> inspect.Parameter:
        return inspect.Parameter(
            name, _KW, default=typer.Option(default, *decls, help=help), annotation=annotation
        )

    return [
        inspect.Parameter("ctx", inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=typer.Context),
        own("drives", list[Path], ..., "--drives", help="Drive directories (with frames and labels.csv)."),
        own("out", Path, Path("runs/model"), "--out", help="Export directory (model.pt + config.json)."),
        own(
            "preset",
            Optional[str],  # noqa: UP045 (typer reads Optional)
            DEFAULT_PRESET,
            "--preset",
            help=f"fills the settings not given: {' | '.join(PRESETS)} (backseat.presets; the job "
            "form's choices). Its data and evaluation parts are the server's.",
        ),
        *cli_parameters(TrainConfig),
        *cli_parameters(FeedbackParams, FEEDBACK_OPTIONS),
        own("threads", int, 0, "--threads", help="torch CPU threads (0: torch's default)."),
        own("fps", float, 2.0, "--fps", help="Subsample drives to about this many frames/s (0: all)."),
        own("split", str, "blocks", "--split", help="blocks (contiguous time blocks) or random."),
        own("resume", Optional[Path], None, "--resume", help="Checkpoint to resume from."),  # noqa: UP045
    ]


def _train_config(ctx: typer.Context, given: dict[str, Any]) -> Any:
    """The TrainConfig of the command line: the preset fills what was not typed, then the core
    resolves the rest (the network's learning rate) and checks every bound."""
    from backseat.fields import SettingError
    from backseat.presets import train_settings
    from backseat.train import JOB_FIELDS, TrainConfig

    # by name: typer carries its own copy of click, whose enum is not click's
    typed = {n for n in JOB_FIELDS if getattr(ctx.get_parameter_source(n), "name", "") == "COMMANDLINE"}
    try:
        values = train_settings(given.get("preset"), {k: given[k] for k in JOB_FIELDS}, typed)
        cfg = TrainConfig.from_dict({**values, "threads": given["threads"] or None})
        cfg.check()
    except SettingError as e:
        raise typer.BadParameter(e.message, param_hint="--" + e.field.replace("_", "-")) from None
    except (KeyError, ValueError) as e:
        raise typer.BadParameter(str(e)) from None
    return cfg


_TRAIN_HELP = (
    "Train a policy (or FNet) on labeled drives with a ReNeg loss. The options are TrainConfig's "
    "settings, with the defaults and bounds of the web's job form."
)


def train(ctx: typer.Context, **given: Any) -> None:
    """See ``_TRAIN_HELP``."""
    from tqdm import tqdm

    from backseat.datasets import FeedbackDataset, preprocess_for, read_labels
    from backseat.drive import Drive
    from backseat.feedback import FeedbackError, FeedbackParams, compute_feedback
    from backseat.interventions import approved_mask
    from backseat.train import Progress, Trainer

    cfg = _train_config(ctx, given)
    drives: list[Path] = given["drives"]
    out: Path = given["out"]
    try:
        norm = FeedbackParams.parse_normalize(given["normalize"])
    except FeedbackError as e:
        raise typer.BadParameter(str(e), param_hint="--normalize") from None
    eps_deg = given["eps_deg"]
    loaded, fbs, corrs, masks = [], [], [], []
    for d in drives:
        drive = Drive.load(d, frames="lazy")  # decode only the frames the 2 fps sampling keeps
        drive.meta.setdefault("name", d.name)
        c, mask = read_labels(d, len(drive))
        loaded.append(drive)
        corrs.append(c)
        masks.append(mask)
    groups = [i for i, m in enumerate(masks) for _ in range(int(m.sum()))]
    theta_all = [dr.theta[m] for dr, m in zip(loaded, masks, strict=True)]
    c_all = [c[m] for c, m in zip(corrs, masks, strict=True)]
    import numpy as np

    fb = (
        compute_feedback(np.concatenate(theta_all), np.concatenate(c_all), eps_deg=eps_deg, normalize=norm)
        if groups
        else None
    )
    off = 0
    for dr, m in zip(loaded, masks, strict=True):
        full = np.zeros(len(dr), np.float32)
        k = int(m.sum())
        if fb is not None:
            full[m] = np.asarray(fb)[off : off + k]
        off += k
        fbs.append(full)
    ds = FeedbackDataset.from_drives(
        loaded,
        fbs,
        corrections_deg=corrs,
        masks=masks,
        approved=[approved_mask(dr.meta, c) for dr, c in zip(loaded, corrs, strict=True)],
        preprocess=preprocess_for(cfg.net),
        fps=given["fps"] or None,
    )
    if ds.n_frames == 0:
        raise typer.BadParameter("no labeled frames in these drives", param_hint="--drives")
    train_ds, val_ds = ds.split(how=given["split"], seed=cfg.seed)
    trainer = Trainer(cfg, train_ds, val_ds)
    if given["resume"] is not None:
        trainer.load_checkpoint(given["resume"])
    typer.echo(
        f"{train_ds.n_frames} train / {val_ds.n_frames} validation frames "
        f"(x2 with flips); feedback {fb.describe() if fb is not None else {}}"
    )
    bar = tqdm(total=trainer.total_steps, initial=trainer.step, unit="step")

    def on_progress(p: Progress) -> None:
        if p.kind == "epoch":
            tqdm.write(json.dumps({k: round(v, 5) for k, v in p.metrics.items()}))
            return
        bar.update(p.step - bar.n)
        bar.set_postfix(loss=f"{p.metrics['train_loss']:.4f}", epoch=p.epoch, sps=f"{p.samples_per_s:.0f}")

    result = trainer.fit(progress=on_progress, checkpoint_dir=out / "checkpoints")
    bar.close()
    trainer.export(out)
    typer.echo(f"exported {out} after {result.step} steps")


def feedback(
    files: list[Path] = typer.Argument(..., help="Authors' CSV files (15 columns)."),
    eps_deg: float = typer.Option(DEFAULT_FEEDBACK.eps_deg, help=_FEEDBACK_HELP["eps_deg"]),
    normalize: str = typer.Option(str(DEFAULT_FEEDBACK.normalize), help=_FEEDBACK_HELP["normalize"]),
    second_pass: list[Path] = typer.Option(
        [], "--second-pass", help="A second labeling pass per file, for agreement."
    ),
) -> None:
    """Compute Backseat Driver feedback for the authors' CSV files and report
    the share of positive / negative frames (and agreement with a second pass)."""
    import numpy as np

    from backseat.authors_csv import pair_passes, read_authors_csv
    from backseat.feedback import FeedbackParams, compute_feedback, disagreement, feedback_summary

    norm = FeedbackParams.parse_normalize(normalize)
    if second_pass and len(second_pass) != len(files):
        raise typer.BadParameter(
            f"{len(files)} files but {len(second_pass)} second passes", param_hint="--second-pass"
        )
    for i, path in enumerate(files):
        d = read_authors_csv(path)
        fb = compute_feedback(d.theta, d.correction_deg, eps_deg=eps_deg, normalize=norm)
        row: dict[str, Any] = {
            "file": str(path),
            **feedback_summary(fb),
            "normalizer_deg": fb.normalizer_deg["*"],
            "dropped": [f"line {ln}: {why}" for ln, why in d.dropped],
        }
        if second_pass:
            e = read_authors_csv(second_pass[i])
            ia, ib = pair_passes(d, e)
            rep = disagreement(
                np.stack([d.correction_deg[ia], e.correction_deg[ib]]),
                theta=d.theta[ia],
                eps_deg=eps_deg,
                normalize=norm,
            )
            rep.pop("per_frame_std_deg")
            row["agreement"] = rep
        typer.echo(json.dumps(row))
