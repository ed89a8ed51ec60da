"""``backseat train`` and ``backseat feedback``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import typer


def register(app: typer.Typer) -> None:
    app.command("train")(train)
    app.command("feedback")(feedback)


def train(
    drives: list[Path] = typer.Option(
        ..., "--drives", help="Drive directories (with frames and labels.csv)."
    ),
    out: Path = typer.Option(Path("runs/model"), "--out", help="Export directory (model.pt + config.json)."),
    loss: str = typer.Option(
        "scalar", help="scalar, exponential, inverse, absolute, weighted, corrected, fnet."
    ),
    alpha: float = typer.Option(1.0, help="Negative-feedback scale (after thresholding)."),
    threshold: bool = typer.Option(False, help="Replace f by sign(f)."),
    bc: bool = typer.Option(False, "--bc", help="Behavioral cloning preset: scalar, threshold, alpha 0."),
    lr: float = typer.Option(1e-5),
    batch_size: int = typer.Option(100),
    epochs: int = typer.Option(5),
    net: str = typer.Option("pilotnet", help="pilotnet or inception."),
    seed: int = typer.Option(0),
    device: str = typer.Option("auto"),
    threads: int = typer.Option(0, help="torch CPU threads (0: torch's default)."),
    fps: float = typer.Option(2.0, help="Subsample drives to about this many frames/s (0: all)."),
    eps_deg: float = typer.Option(5.0, help="Feedback tolerance in degrees."),
    normalize: str = typer.Option("max", help="'max', 'authors' or a number of degrees."),
    split: str = typer.Option("blocks", help="blocks (contiguous time blocks) or random."),
    max_steps: int = typer.Option(0, help="Stop after this many steps (0: all epochs)."),
    resume: Path | None = typer.Option(None, help="Checkpoint to resume from."),
) -> None:
    """Train a policy (or FNet) on labeled drives with a ReNeg loss."""
    from tqdm import tqdm

    from backseat.datasets import FeedbackDataset, preprocess_for, read_labels
    from backseat.drive import Drive
    from backseat.feedback import compute_feedback
    from backseat.interventions import approved_mask
    from backseat.train import Progress, TrainConfig, Trainer

    norm: Any = normalize if normalize in ("max", "authors") else float(normalize)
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
        preprocess=preprocess_for(net),
        fps=fps or None,
    )
    if ds.n_frames == 0:
        raise typer.BadParameter("no labeled frames in these drives", param_hint="--drives")
    train_ds, val_ds = ds.split(how=split, seed=seed)  # type: ignore[arg-type]
    if bc:
        loss, threshold, alpha = "scalar", True, 0.0
    cfg = TrainConfig(
        loss=loss,
        alpha=alpha,
        threshold=threshold,
        lr=lr,
        batch_size=batch_size,
        epochs=epochs,
        net=net,
        seed=seed,
        device=device,
        threads=threads or None,
        max_steps=max_steps or None,
    )
    trainer = Trainer(cfg, train_ds, val_ds)
    if resume is not None:
        trainer.load_checkpoint(resume)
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
    eps_deg: float = typer.Option(5.0),
    normalize: str = typer.Option("max", help="'max', 'authors' or a number of degrees."),
    second_pass: list[Path] = typer.Option(
        [], "--second-pass", help="A second labeling pass per file, for agreement."
    ),
) -> None:
    """Compute Backseat Driver feedback for the authors' CSV files and report
    the share of positive / negative frames (and agreement with a second pass)."""
    import numpy as np

    from backseat.authors_csv import pair_passes, read_authors_csv
    from backseat.feedback import compute_feedback, disagreement, feedback_summary

    norm: Any = normalize if normalize in ("max", "authors") else float(normalize)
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
