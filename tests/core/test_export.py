"""Exporting a model for a car (:mod:`backseat.export`): the exported graph takes raw camera
frames and gives the policy's steering in degrees; the Donkeycar part runs it."""

from __future__ import annotations

import fcntl
import importlib.util
import json
import os
import subprocess
import venv
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from backseat.datasets import FeedbackDataset, Preprocess
from backseat.drive import Drive
from backseat.export import METADATA_KEY, FramePipeline, check_frames, check_pipeline, export
from backseat.policy import load_policy
from backseat.sim.camera import CameraParams
from backseat.sim.env import LaneFollowEnv
from backseat.train import TrainConfig, Trainer

ort = pytest.importorskip("onnxruntime")
pytest.importorskip("onnx")

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parents[2]
PART = ROOT / "deploy" / "donkeycar" / "backseat_pilot.py"
TOL_DEG = 1e-4
# a Donkeycar's camera: 160x120, wide angle, low and pitched down (the simulator renders it)
DONKEY_CAMERA = CameraParams(width=160, height=120, hfov_deg=120.0, height_m=0.25, pitch_deg=20.0)
# Udacity's simulator logs 320x160: both sides shrink, OpenCV's other (float area) path
UDACITY_CAMERA = CameraParams(width=320, height=160)


def sim_frames(n: int = 100, camera: CameraParams | None = None, seed: int = 0) -> np.ndarray:
    """``n`` frames of the built-in simulator, driven by a wavering steering."""
    env = LaneFollowEnv(track="easy", camera=camera)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    frames = []
    while len(frames) < n:
        frames.append(obs)
        obs, _r, term, trunc, _i = env.step(np.array([rng.uniform(-0.3, 0.3)], np.float32))
        if term or trunc:
            obs, _ = env.reset(seed=seed + len(frames))
    return np.stack(frames)


@pytest.fixture(scope="module", params=["scalar", "fnet"])
def model_dir(request, tmp_path_factory) -> Path:
    """A model trained one epoch on simulator frames (the weights need not be good, only fixed)."""
    rng = np.random.default_rng(0)
    frames = sim_frames(16)
    n = len(frames)
    d = Drive(
        theta=rng.uniform(-1, 1, n),
        t=np.arange(n) / 2.0,
        speed=np.ones(n),
        pose=np.zeros((n, 3)),
        frames=frames,
    )
    ds = FeedbackDataset.from_drives(
        [d], [rng.uniform(-1, 1, n)], preprocess=Preprocess(66, 200, crop_top=0.25), fps=None
    )
    trainer = Trainer(TrainConfig(loss=request.param, batch_size=8, epochs=1, threads=1), ds)
    trainer.fit()
    return trainer.export(tmp_path_factory.mktemp(f"model-{request.param}"))


def policy_deg(policy, frames: np.ndarray) -> np.ndarray:
    return policy.steer_batch(frames) * np.float32(policy.config.theta_max_deg)


@pytest.mark.parametrize(
    "camera",
    [None, DONKEY_CAMERA, UDACITY_CAMERA],
    ids=["simulator-120x160", "donkeycar-160x120-wide", "udacity-320x160"],
)
def test_onnx_gives_the_policys_steering_in_degrees_on_raw_frames(model_dir, tmp_path, camera):
    policy = load_policy(model_dir)
    frames = sim_frames(100, camera=camera, seed=3)
    info = export(policy, tmp_path / "model", fmt="onnx", frame_hw=frames.shape[1:3])
    session = ort.InferenceSession(str(info.path), providers=["CPUExecutionProvider"])
    (inp,) = session.get_inputs()
    assert inp.name == "frames" and inp.type == "tensor(uint8)"
    assert inp.shape[1:] == [*frames.shape[1:3], 3]
    got = session.run(None, {"frames": frames})[0]
    want = policy_deg(policy, frames)
    assert got.shape == (100,) and got.dtype == np.float32
    np.testing.assert_allclose(got, want, rtol=0, atol=TOL_DEG)
    assert np.abs(got).max() <= policy.config.theta_max_deg
    # dynamic batch: one frame and an odd batch give the same per-frame answers
    assert session.run(None, {"frames": frames[:1]})[0] == pytest.approx(want[:1], abs=TOL_DEG)
    np.testing.assert_allclose(session.run(None, {"frames": frames[3:10]})[0], want[3:10], atol=TOL_DEG)
    import onnx

    proto = onnx.load(str(info.path))
    assert max(o.version for o in proto.opset_import if o.domain in ("", "ai.onnx")) >= 17


@pytest.mark.parametrize(
    ("pre", "hw", "mode"),
    [
        (Preprocess(66, 200, crop_top=0.25), (120, 160), "linear"),  # the simulator, a Donkeycar
        (Preprocess(299, 299), (120, 160), "linear"),  # the paper's Inception input
        (Preprocess(66, 200, 0.3, 0.1), (90, 160), "linear"),
        (Preprocess(66, 200, crop_top=0.25), (160, 320), "area"),  # Udacity
        (Preprocess(66, 200, crop_top=0.25), (480, 640), "area"),
        (Preprocess(60, 80), (120, 160), "area-int"),  # OpenCV's 2x2 fast path
        (Preprocess(40, 80), (120, 240), "area-int"),
        (Preprocess(66, 200, crop_top=0.25), (88, 200), "crop"),
    ],
)
def test_the_graphs_crop_and_resize_are_trainings_bit_for_bit(pre, hw, mode):
    """The pipeline inside the graph equals Preprocess.__call__ (cv2.INTER_AREA) exactly, on
    each of the paths OpenCV takes."""
    pipe = FramePipeline(pre, hw)
    assert pipe.mode == mode
    frames = np.concatenate([check_frames(hw, n=3), sim_frames(4, CameraParams(width=hw[1], height=hw[0]))])
    check = check_pipeline(pipe, pre, frames)
    assert check == {"frames": 8, "pixels_differing": 0, "max_abs_diff": 0.0}


def test_sidecar_names_input_theta_max_sign_preprocessing_and_snapshot(model_dir, tmp_path):
    policy = load_policy(model_dir)
    snap = {"id": 3, "name": "round-1"}
    info = export(policy, tmp_path / "m", fmt="onnx", frame_hw=(120, 160), snapshot=snap)
    doc = json.loads(info.sidecar_path.read_text())
    assert info.sidecar_path.name == "m.onnx.json" and doc["file"] == "m.onnx"
    assert doc["input"]["shape"] == ["N", 120, 160, 3] and doc["input"]["dtype"] == "uint8"
    assert doc["output"] == {"name": "theta_deg", "dtype": "float32", "shape": ["N"], "unit": "degrees"}
    assert doc["theta_max_deg"] == policy.config.theta_max_deg
    assert "positive theta = steer right" in doc["sign_convention"]
    pre = doc["preprocessing"]
    assert Preprocess(pre["height"], pre["width"], pre["crop_top"], pre["crop_bottom"]) == policy.preprocess
    assert pre["rows"] == [30, 120] and pre["check_against_training"]["pixels_differing"] == 0
    assert doc["training_snapshot"] == snap
    assert doc["policy"]["fnet"] == policy.is_fnet
    # the same document travels inside the file
    session = ort.InferenceSession(str(info.path), providers=["CPUExecutionProvider"])
    assert json.loads(session.get_modelmeta().custom_metadata_map[METADATA_KEY]) == doc


def test_torchscript_loads_with_torch_jit_and_agrees(model_dir, tmp_path):
    policy = load_policy(model_dir)
    frames = sim_frames(100, seed=5)
    info = export(policy, tmp_path / "model", fmt="torchscript")
    assert info.path.suffix == ".ts"
    extra = {METADATA_KEY + ".json": ""}
    loaded = torch.jit.load(str(info.path), _extra_files=extra)
    assert json.loads(extra[METADATA_KEY + ".json"])["theta_max_deg"] == policy.config.theta_max_deg
    with torch.no_grad():
        got = loaded(torch.from_numpy(frames)).numpy()
    np.testing.assert_allclose(got, policy_deg(policy, frames), rtol=0, atol=TOL_DEG)


def load_part(path: Path = PART):
    """The Donkeycar part, imported from its file as manage.py does (not as a package)."""
    spec = importlib.util.spec_from_file_location("backseat_pilot", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_donkeycar_part_steers_as_the_policy_with_donkeycars_sign(model_dir, tmp_path):
    policy = load_policy(model_dir)
    frames = sim_frames(100, camera=DONKEY_CAMERA, seed=7)
    info = export(policy, tmp_path / "pilot", fmt="onnx", frame_hw=(120, 160))
    pilot = load_part().BackseatPilot(str(info.path), throttle=0.25)
    outs = [pilot.run(f) for f in frames]
    angles = np.array([a for a, _t in outs])
    # Donkeycar's angle: [-1, 1], positive = steer right, as Backseat's normalized steering
    np.testing.assert_allclose(angles, policy.steer_batch(frames), rtol=0, atol=1e-5)
    assert {t for _a, t in outs} == {0.25}
    assert pilot.run(None) == (0.0, 0.0)  # Donkeycar calls parts before the camera's first frame
    with pytest.raises(ValueError, match=r"expected \(N, 120, 160, 3\).*got shape \(1, 60, 80, 3\)"):
        pilot.run(frames[0, ::2, ::2])
    # without the sidecar the part reads the copy inside the ONNX; a car with a wider lock
    # (theta_max 2x the model's) steers half as far
    info.sidecar_path.unlink()
    wide = load_part().BackseatPilot(str(info.path), theta_max_deg=2 * policy.config.theta_max_deg)
    assert wide.run(frames[0])[0] == pytest.approx(angles[0] / 2, abs=1e-5)


def test_cli_exports_both_formats_and_refuses_an_unknown_one(model_dir, tmp_path):
    from backseat.cli import app

    runner = CliRunner()
    out = tmp_path / "car.onnx"
    r = runner.invoke(app, ["export", str(model_dir), "--format", "onnx", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert out.is_file() and (tmp_path / "car.onnx.json").is_file()
    assert "uint8 (N, 120, 160, 3)" in r.output
    r = runner.invoke(app, ["export", str(model_dir), "--format", "torchscript", "--frame-size", "90x160"])
    assert r.exit_code == 0, r.output
    assert json.loads((model_dir / "model.ts.json").read_text())["input"]["shape"] == ["N", 90, 160, 3]
    r = runner.invoke(app, ["export", str(model_dir), "--format", "tflite"])
    assert r.exit_code != 0 and "'tflite': expected one of onnx, torchscript" in r.output
    r = runner.invoke(app, ["export", str(model_dir), "--frame-size", "big"])
    assert r.exit_code != 0 and "expected HEIGHTxWIDTH" in r.output


def _bare_venv(root: Path) -> Path:
    """A venv with only onnxruntime and numpy (pip, the configured index), built once and
    kept under var/ so later runs reuse it. Built under a file lock: both pytest workers may
    reach it at once (the test is parametrized), and two builds of one folder break each other."""
    env_dir = root / "var" / "test-cache" / "ort-only-venv"
    py = env_dir / "bin" / "python"
    done = env_dir / ".complete"
    env_dir.parent.mkdir(parents=True, exist_ok=True)
    with open(env_dir.parent / "ort-only-venv.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            venv.create(env_dir, with_pip=True, clear=True)
            subprocess.run(
                [str(py), "-m", "pip", "install", "--quiet", "onnxruntime", "numpy"], check=True, timeout=600
            )
            done.touch()
    return py


@pytest.mark.slow
def test_exported_file_and_part_run_with_onnxruntime_alone(model_dir, tmp_path):
    """On a car: a Python with onnxruntime and numpy, no torch, no Backseat."""
    py = _bare_venv(ROOT)
    policy = load_policy(model_dir)
    frames = sim_frames(100, camera=DONKEY_CAMERA, seed=11)
    info = export(policy, tmp_path / "model", fmt="onnx")
    np.save(tmp_path / "frames.npy", frames)
    (tmp_path / "backseat_pilot.py").write_bytes(PART.read_bytes())
    script = (
        "import sys, numpy as np, onnxruntime as ort\n"
        "for banned in ('torch', 'backseat', 'cv2'):\n"
        "    try:\n"
        "        __import__(banned)\n"
        "    except ImportError:\n"
        "        pass\n"
        "    else:\n"
        "        sys.exit(banned + ' is importable')\n"
        "s = ort.InferenceSession('model.onnx', providers=['CPUExecutionProvider'])\n"
        "np.save('theta.npy', s.run(None, {'frames': np.load('frames.npy')})[0])\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    subprocess.run([str(py), "-I", "-c", script], cwd=tmp_path, check=True, env=env, timeout=120)
    want = policy_deg(policy, frames)
    np.testing.assert_allclose(np.load(tmp_path / "theta.npy"), want, rtol=0, atol=TOL_DEG)
    # the part's own command line, as a person checks it on the car
    r = subprocess.run(
        [str(py), "backseat_pilot.py", info.path.name, "frames.npy"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    angles = np.array([float(v) for v in r.stdout.split()])
    np.testing.assert_allclose(angles, policy.steer_batch(frames), rtol=0, atol=1e-5)
