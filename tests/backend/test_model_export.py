"""``GET /api/models/{id}/export``: the model for a car (ONNX / TorchScript with the sidecar, and
the Donkeycar part), at the frame size of the drives it was trained on."""

from __future__ import annotations

import io
import json
import shutil
import zipfile
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from backend.models import DatasetSnapshot, Drive, TrainedModel
from backseat.datasets import FeedbackDataset, Preprocess
from backseat.drive import Drive as CoreDrive
from backseat.policy import load_policy
from backseat.train import TrainConfig, Trainer

ort = pytest.importorskip("onnxruntime")
torch.set_num_threads(1)

PART = Path(__file__).resolve().parents[2] / "deploy" / "donkeycar" / "backseat_pilot.py"
FRAME_HW = (96, 128)  # the project's camera: not the simulator's 120x160


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    rng = np.random.default_rng(0)
    n = 8
    d = CoreDrive(
        theta=rng.uniform(-1, 1, n),
        t=np.arange(n) / 2.0,
        speed=np.ones(n),
        pose=np.zeros((n, 3)),
        frames=rng.integers(0, 256, (n, *FRAME_HW, 3), dtype=np.uint8),
    )
    ds = FeedbackDataset.from_drives(
        [d], [rng.uniform(-1, 1, n)], preprocess=Preprocess(66, 200, crop_top=0.25), fps=None
    )
    trainer = Trainer(TrainConfig(loss="scalar", batch_size=4, epochs=1, threads=1), ds)
    trainer.fit()
    return trainer.export(tmp_path_factory.mktemp("model"))


def _model(
    db, storage: Path, project_id: int, key: str, artifact: Path | None, camera: dict | None = None
) -> TrainedModel:
    """A model row whose snapshot holds one drive with FRAME_HW frames; ``artifact`` copied to
    storage under ``key`` (None: nothing there); ``camera``: the drive's recorded camera."""
    drive = Drive(
        project_id=project_id,
        name="tub-1",
        theta_max_deg=50.0,
        n_frames=1,
        has_images=True,
        storage_prefix=f"drives/{key}",
        meta={"camera": camera} if camera else {},
    )
    db.add(drive)
    db.flush()
    frame = np.random.default_rng(1).integers(0, 256, (*FRAME_HW, 3), dtype=np.uint8)
    (storage / "drives" / key / "frames").mkdir(parents=True)
    cv2.imwrite(str(storage / "drives" / key / "frames" / "000000.jpg"), frame)
    snap = DatasetSnapshot(
        project_id=project_id,
        name=f"snap-{key}",
        status="ready",
        n_frames=8,
        params={"drive_ids": [drive.id]},
    )
    db.add(snap)
    db.flush()
    model = TrainedModel(
        project_id=project_id, name=f"pilot-{key}", snapshot_id=snap.id, artifact_key=f"models/{key}"
    )
    db.add(model)
    db.commit()
    if artifact is not None:
        (storage / "models" / key).mkdir(parents=True)
        for f in artifact.iterdir():
            (storage / "models" / key / f.name).write_bytes(f.read_bytes())
    return model


def _zip(r) -> dict[str, bytes]:
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "application/zip"
    with zipfile.ZipFile(io.BytesIO(r.content)) as zf:
        return {n: zf.read(n) for n in zf.namelist()}


def test_onnx_download_runs_raw_frames_of_the_projects_camera(admin, db, settings, trained, tmp_path):
    model = _model(db, Path(settings.storage_url), admin.project_id, "m1", trained)
    r = admin.get(f"/api/models/{model.id}/export", params={"format": "onnx"})
    assert f'filename="model-{model.id}-onnx.zip"' in r.headers["content-disposition"]
    files = _zip(r)
    assert sorted(files) == [f"model-{model.id}.onnx", f"model-{model.id}.onnx.json"]
    side = json.loads(files[f"model-{model.id}.onnx.json"])
    # the frame size comes from the snapshot's drives, not the simulator's default
    assert side["input"]["shape"] == ["N", *FRAME_HW, 3]
    assert side["training_snapshot"]["name"] == "snap-m1"
    assert side["model"]["id"] == model.id and side["theta_max_deg"] == 50.0
    assert "positive theta = steer right" in side["sign_convention"]
    (tmp_path / "m.onnx").write_bytes(files[f"model-{model.id}.onnx"])
    session = ort.InferenceSession(str(tmp_path / "m.onnx"), providers=["CPUExecutionProvider"])
    frames = np.random.default_rng(2).integers(0, 256, (20, *FRAME_HW, 3), dtype=np.uint8)
    policy = load_policy(trained)
    np.testing.assert_allclose(
        session.run(None, {"frames": frames})[0], policy.steer_batch(frames) * 50.0, rtol=0, atol=1e-4
    )


def test_torchscript_and_donkeycar_part_downloads(admin, db, settings, trained, tmp_path):
    model = _model(db, Path(settings.storage_url), admin.project_id, "m2", trained)
    files = _zip(admin.get(f"/api/models/{model.id}/export?format=torchscript"))
    assert sorted(files) == [f"model-{model.id}.ts", f"model-{model.id}.ts.json"]
    (tmp_path / "m.ts").write_bytes(files[f"model-{model.id}.ts"])
    frames = np.random.default_rng(3).integers(0, 256, (5, *FRAME_HW, 3), dtype=np.uint8)
    with torch.no_grad():
        got = torch.jit.load(str(tmp_path / "m.ts"))(torch.from_numpy(frames)).numpy()
    np.testing.assert_allclose(got, load_policy(trained).steer_batch(frames) * 50.0, atol=1e-4)
    r = admin.get(f"/api/models/{model.id}/export?format=donkeycar-part")
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("text/x-python")
    assert 'filename="backseat_pilot.py"' in r.headers["content-disposition"]
    assert r.content == PART.read_bytes()


def test_export_errors_name_what_is_wrong(admin, db, settings, tmp_path):
    storage = Path(settings.storage_url)
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "config.json").write_text("{}")
    bad = _model(db, storage, admin.project_id, "bad", broken)
    gone = _model(db, storage, admin.project_id, "gone", None)

    r = admin.get("/api/models/999999/export?format=onnx")
    assert r.status_code == 404 and "model 999999 not found" in r.json()["error"]["message"]

    r = admin.get(f"/api/models/{bad.id}/export?format=tflite")
    assert r.status_code == 422
    assert [d["field"] for d in r.json()["error"]["details"]] == ["query.format"]

    r = admin.get(f"/api/models/{bad.id}/export?format=onnx")
    assert r.status_code == 409
    err = r.json()["error"]
    assert err["code"] == "cannot_export"
    assert err["message"].startswith(f"model {bad.id} cannot be exported: ")
    assert "config.json: field 'format'" in err["message"]

    r = admin.get(f"/api/models/{gone.id}/export?format=torchscript")
    assert r.status_code == 409
    assert r.json()["error"]["message"] == (
        f"model {gone.id} cannot be exported: its artifact 'models/gone' is not in storage"
    )


@pytest.mark.parametrize(
    ("weights", "names"),
    [
        (b"not a torch file", "model.pt"),
        (None, "model.pt"),
        (b"other network", "size mismatch"),
    ],
    ids=["corrupt", "missing", "another-network"],
)
def test_a_model_whose_weights_cannot_be_read_is_a_409_naming_why(
    admin, db, settings, trained, tmp_path, weights, names
):
    """A trained model's artifact with its weights corrupt, gone or of another network: 409
    cannot_export saying why, and no file left behind (the export works in a temporary dir)."""
    art = tmp_path / "art"
    shutil.copytree(trained, art)
    if weights is None:
        (art / "model.pt").unlink()
    elif weights == b"other network":
        state = torch.load(art / "model.pt", weights_only=True)
        torch.save(
            {k: torch.zeros(3, *v.shape[1:]) if v.ndim else v for k, v in state.items()}, art / "model.pt"
        )
    else:
        (art / "model.pt").write_bytes(weights)
    model = _model(db, Path(settings.storage_url), admin.project_id, "broken-weights", art)
    for fmt in ("onnx", "torchscript"):
        r = admin.get(f"/api/models/{model.id}/export?format={fmt}")
        assert r.status_code == 409, r.text
        err = r.json()["error"]
        assert err["code"] == "cannot_export" and names in err["message"], err
        assert err["message"].startswith(f"model {model.id} cannot be exported: model.pt: ")


def test_the_camera_recorded_at_import_sets_the_input_size(admin, db, settings, trained):
    """A drive imported with a camera (``meta["camera"]``) gives the frame size without
    reading a frame."""
    cam = {"width": 160, "height": 120, "hfov_deg": 120.0}
    model = _model(db, Path(settings.storage_url), admin.project_id, "cam", trained, camera=cam)
    (Path(settings.storage_url) / "drives" / "cam" / "frames" / "000000.jpg").unlink()
    files = _zip(admin.get(f"/api/models/{model.id}/export?format=onnx"))
    side = json.loads(files[f"model-{model.id}.onnx.json"])
    assert side["input"]["shape"] == ["N", 120, 160, 3]
