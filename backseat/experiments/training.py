"""One model of an experiment, trained as the workers train it (the core ``Trainer`` until the
validation loss stops improving or the step cap, ending with its best weights), and what the
results keep of the run."""

from __future__ import annotations

import sys
import time
from typing import Any

from tqdm import tqdm

from backseat.datasets import PREPROCESS, FeedbackDataset
from backseat.policy import Policy
from backseat.train import Trainer


def fit_recorded(trainer: Trainer, full_train: FeedbackDataset, label: str) -> dict[str, Any]:
    """Fit ``trainer`` (a progress bar on stderr named ``label``) and return the run's record:
    its lr and seed, steps, wall time, examples, validation loss and cloning error at the best
    step, and the history. ``full_train``: the training set before the trainer left out the
    approved frames its ``approved_weight`` 0 drops."""
    cfg = trainer.config
    tr, va = trainer.train_ds, trainer.val_ds
    assert va is not None
    bar = tqdm(total=trainer.total_steps, desc=label, leave=False, mininterval=10, file=sys.stderr)

    def progress(p: Any) -> None:
        if p.kind == "step":
            bar.update(1)

    t0 = time.perf_counter()
    res = trainer.fit(progress=progress)
    bar.close()
    wall = time.perf_counter() - t0
    best = next(
        (r for r in res.history if r.get("step") == res.best_step), res.history[-1] if res.history else {}
    )
    return {
        "lr": cfg.lr,
        "seed": cfg.seed,
        "steps": res.step,
        "best_step": res.best_step,
        "stopped_early": res.stopped_early,
        "restarts": res.restarts,
        "train_s": round(wall, 1),
        "samples_per_s": round(res.step * cfg.batch_size / max(wall, 1e-9), 1),
        "train_examples": len(tr),
        # approved drive-along frames the config weighs 0 (TrainConfig.approved_weight)
        "approved_examples_left_out": len(full_train) - len(tr),
        "val_frames": va.n_frames,
        "val_loss": best.get("val_loss"),
        "cloning_error_deg": best.get("cloning_error_deg"),
        "history": res.history,
    }


def policy_of(trainer: Trainer) -> Policy:
    """The trained network as a driving policy (its network's preprocessing)."""
    return Policy(trainer.net, trainer.config, PREPROCESS[trainer.config.net], device=trainer.device)
