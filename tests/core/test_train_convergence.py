"""Training to convergence: early stopping on the validation loss, the best weights kept,
a floor on optimizer steps, and all of it surviving a resume."""

from __future__ import annotations

import numpy as np
import torch

from backseat.nets import NET_DEFAULTS
from backseat.train import TrainConfig, Trainer
from tests.core.test_train import bar_dataset, params

torch.set_num_threads(1)


def _data(n: int = 32, seed: int = 0):
    ds = bar_dataset(n, seed=seed)
    tr = ds.subset(np.arange(0, n, 2))
    va = ds.subset(np.arange(1, n, 2), flip=False)
    return tr, va


def test_the_model_ends_with_its_best_validation_weights():
    tr, va = _data()
    # a rate this high makes the validation loss jump around: the last epoch is rarely the best
    trainer = Trainer(TrainConfig(lr=3e-2, batch_size=8, epochs=8, patience=None, threads=1), tr, va)
    res = trainer.fit()
    vals = [row["val_loss"] for row in res.history]
    best = int(np.argmin(vals))
    assert res.best_step == res.history[best]["step"]
    assert abs(trainer.evaluate()["val_loss"] - vals[best]) < 1e-5


def test_patience_stops_the_run_after_that_many_validations_without_improvement():
    tr, va = _data()
    cfg = TrainConfig(lr=3e-2, batch_size=8, epochs=40, patience=2, threads=1)
    trainer = Trainer(cfg, tr, va)
    res = trainer.fit()
    vals = [row["val_loss"] for row in res.history]
    best = int(np.argmin(vals))
    assert res.stopped_early and res.step < trainer.total_steps
    assert len(vals) - 1 - best == 2  # exactly `patience` validations after the best one


def test_min_steps_adds_epochs_on_small_data_and_the_lr_defaults_per_network():
    tr, va = _data(16)
    trainer = Trainer(TrainConfig(batch_size=8, epochs=1, min_steps=20, threads=1), tr, va)
    assert trainer.steps_per_epoch == 2 and trainer.total_steps == 20
    assert trainer.config.lr == NET_DEFAULTS["pilotnet"].lr
    assert TrainConfig(net="inception").lr == NET_DEFAULTS["inception"].lr
    assert TrainConfig(lr=1e-4).lr == 1e-4


def test_resume_keeps_the_early_stopping_state(tmp_path):
    tr, va = _data(24, seed=3)
    cfg = TrainConfig(lr=3e-2, batch_size=8, epochs=12, patience=3, seed=5, threads=1)
    full = Trainer(cfg, tr, va)
    full_res = full.fit()

    first = Trainer(cfg, tr, va)
    stop_at = first.steps_per_epoch * 3  # after three validations
    part = first.fit(should_cancel=lambda: first.step >= stop_at, checkpoint_dir=tmp_path)
    assert part.cancelled
    resumed = Trainer(cfg, tr, va)
    resumed.load_checkpoint(part.checkpoint)
    res = resumed.fit()
    assert (res.step, res.best_step, res.stopped_early) == (
        full_res.step,
        full_res.best_step,
        full_res.stopped_early,
    )
    assert torch.allclose(params(resumed.net), params(full.net), atol=1e-6)
