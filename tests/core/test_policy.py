"""Loading a trained model as ``policy(obs) -> steering`` for the simulator."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from backseat.datasets import FeedbackDataset, Preprocess
from backseat.drive import Drive
from backseat.policy import load_policy, ort_available
from backseat.train import TrainConfig, Trainer

torch.set_num_threads(1)


def tiny_dataset(seed=0):
    rng = np.random.default_rng(seed)
    n = 12
    d = Drive(
        theta=rng.uniform(-1, 1, n),
        t=np.arange(n) / 2.0,
        speed=np.ones(n),
        pose=np.zeros((n, 3)),
        frames=rng.integers(0, 256, (n, 120, 160, 3), dtype=np.uint8),
    )
    return FeedbackDataset.from_drives(
        [d], [rng.uniform(-1, 1, n)], preprocess=Preprocess(66, 200, crop_top=0.25), fps=None
    )


@pytest.mark.parametrize("loss", ["scalar", "fnet"])
def test_export_and_checkpoint_load_as_a_policy(tmp_path, loss):
    ds = tiny_dataset()
    trainer = Trainer(TrainConfig(loss=loss, batch_size=6, epochs=1, threads=1), ds)
    trainer.fit(checkpoint_dir=tmp_path / "ckpt")
    trainer.export(tmp_path / "model")
    obs = np.random.default_rng(1).integers(0, 256, (120, 160, 3), dtype=np.uint8)
    from_export = load_policy(tmp_path / "model")
    from_ckpt = load_policy(tmp_path / "ckpt" / "last.pt")
    a, b = from_export(obs), from_ckpt(obs)
    assert isinstance(a, float) and -1.0 <= a <= 1.0
    assert a == pytest.approx(b)
    assert from_export.preprocess == Preprocess(66, 200, crop_top=0.25)
    if loss == "fnet":
        candidates = np.array(trainer.config.fnet_angles_deg) / 50.0
        assert np.isclose(candidates, a).any()  # the argmax is one of the 21 angles
        scores = from_export.feedback(obs)
        assert scores.shape == (21,) and candidates[scores.argmax()] == pytest.approx(a)
        with torch.no_grad():  # the trunk once per frame scores as a full pass per angle would
            x = torch.from_numpy(from_export.preprocess(obs))
            full = from_export.net(x.repeat(21, 1, 1, 1), from_export.angles).numpy()
        assert scores == pytest.approx(full, abs=1e-6)
    else:
        with torch.no_grad():
            x = torch.from_numpy(from_export.preprocess(obs))
            assert float(trainer.net.eval()(x)[0]) == pytest.approx(a, abs=1e-6)
    batch = from_export.steer_batch(np.stack([obs, obs[:, ::-1].copy()]))
    assert batch.shape == (2,) and batch[0] == pytest.approx(a)


def test_load_policy_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="config.json: missing"):
        load_policy(tmp_path)
    torch.save({"weights": torch.zeros(1)}, tmp_path / "w.pt")
    with pytest.raises(ValueError, match="not a backseat checkpoint"):
        load_policy(tmp_path / "w.pt")


def test_policy_refuses_a_batch_in_call(tmp_path):
    ds = tiny_dataset()
    trainer = Trainer(TrainConfig(batch_size=6, epochs=0, threads=1), ds)
    trainer.export(tmp_path / "m")
    policy = load_policy(tmp_path / "m")
    with pytest.raises(ValueError, match=r"one \(H, W, 3\) uint8 RGB frame"):
        policy(np.zeros((2, 120, 160, 3), np.uint8))


def test_backseat_evaluate_cli_drives_an_exported_model(tmp_path):
    import json

    from typer.testing import CliRunner

    from backseat.cli import app

    trainer = Trainer(TrainConfig(batch_size=6, epochs=1, threads=1), tiny_dataset())
    trainer.fit()
    trainer.export(tmp_path / "model")
    r = CliRunner().invoke(
        app,
        [
            "evaluate",
            str(tmp_path / "model"),
            "--track",
            "easy",
            "--trials",
            "2",
            "--max-seconds",
            "2",
            "--json",
        ],
    )
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output[r.output.index("{") :])
    assert len(doc["trials"]) == 2 and 0 < doc["summary"]["time_lasted_s"]["max"] <= 2.0 + 1e-6
    r = CliRunner().invoke(app, ["evaluate", str(tmp_path / "model"), "--simulator", "gta"])
    assert r.exit_code != 0 and "gta" in str(r.exception or r.output)


@pytest.mark.skipif(not ort_available(), reason="onnx and onnxruntime are not installed")
def test_onnxruntime_inference_drives_the_same_trials_as_eager_torch(tmp_path):
    from backseat.evaluate import evaluate

    trainer = Trainer(TrainConfig(batch_size=6, epochs=1, threads=1), tiny_dataset())
    trainer.fit()
    trainer.export(tmp_path / "model")
    fast = load_policy(tmp_path / "model", inference="auto")  # onnxruntime where it is installed
    eager = load_policy(tmp_path / "model")
    assert (fast.inference, eager.inference) == ("onnxruntime", "torch")
    common = dict(trials=3, seed=0, max_seconds=3.0, interventions=True, track="easy")
    a, b = evaluate(fast, **common), evaluate(eager, **common)
    for ta, tb in zip(a.trials, b.trials, strict=True):
        assert ta.steps == tb.steps and ta.interventions == tb.interventions
        for m in ("time_lasted_s", "distance_m", "mean_abs_lateral_m", "smoothness"):
            assert getattr(ta, m) == pytest.approx(getattr(tb, m), abs=1e-4)


def test_onnxruntime_inference_needs_a_scalar_network_on_the_cpu(tmp_path):
    trainer = Trainer(TrainConfig(loss="fnet", batch_size=6, epochs=0, threads=1), tiny_dataset())
    trainer.export(tmp_path / "fnet")
    assert load_policy(tmp_path / "fnet", inference="auto").inference == "torch"  # an FNet stays
    with pytest.raises(ValueError, match="scalar"):
        load_policy(tmp_path / "fnet", inference="onnxruntime")
    with pytest.raises(ValueError, match="inference='tensorrt'"):
        load_policy(tmp_path / "fnet", inference="tensorrt")
