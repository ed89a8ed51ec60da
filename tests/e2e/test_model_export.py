"""The model page's 'Run it on a car' downloads, in the browser: the ONNX zip and the Donkeycar
part, run on raw frames as a car would, give the policy's steering."""

from __future__ import annotations

import io
import json
import shutil
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from playwright.sync_api import expect
from sqlalchemy import create_engine, text

from tests.core.test_export import DONKEY_CAMERA, load_part, sim_frames
from tests.e2e.test_dashboard import Api
from tests.e2e.test_login import log_in

pytestmark = pytest.mark.browser
ort = pytest.importorskip("onnxruntime")


INSERT_MODEL = """
INSERT INTO models (project_id, name, config, metrics, artifact_key, code_version, created_at)
VALUES (:p, 'car pilot', :c, '{}', 'models/e2e-car', '', CURRENT_TIMESTAMP)
"""


def _register_model(data: Path, project_id: int, model_dir: Path) -> int:
    """A trained model as a training job registers it (the artifact in storage, a models row);
    training itself runs in tests/worker, here it is the core's Trainer in this process."""
    shutil.copytree(model_dir, data / "storage" / "models" / "e2e-car")
    engine = create_engine(f"sqlite:///{data / 'db.sqlite'}")
    with engine.begin() as conn:
        conn.execute(
            text(INSERT_MODEL),
            {"p": project_id, "c": json.dumps({"loss": "scalar"})},
        )
        model_id = int(conn.execute(text("SELECT max(id) FROM models")).scalar_one())
    engine.dispose()
    return model_id


def test_model_page_downloads_an_onnx_and_a_donkeycar_part_that_steer(
    page: Any, live_server: Any, tmp_path: Path
) -> None:
    from backseat.datasets import FeedbackDataset, Preprocess
    from backseat.drive import Drive
    from backseat.policy import load_policy
    from backseat.train import TrainConfig, Trainer

    frames = sim_frames(24, camera=DONKEY_CAMERA)
    rng = np.random.default_rng(0)
    n = 16
    drive = Drive(
        theta=rng.uniform(-1, 1, n),
        t=np.arange(n) / 2.0,
        speed=np.ones(n),
        pose=np.zeros((n, 3)),
        frames=frames[:n],
    )
    ds = FeedbackDataset.from_drives(
        [drive], [rng.uniform(-1, 1, n)], preprocess=Preprocess(66, 200, crop_top=0.25), fps=None
    )
    trainer = Trainer(TrainConfig(loss="scalar", batch_size=8, epochs=1, threads=1), ds)
    trainer.fit()
    model_dir = trainer.export(tmp_path / "model")

    page.goto(live_server.url + "/login")
    log_in(page, live_server.username, live_server.password)
    expect(page.get_by_role("group", name="Account")).to_contain_text(live_server.username)
    project = Api(page, live_server.url).post("/api/projects", data={"name": "Car export"})
    model_id = _register_model(live_server.data_dir, project["id"], model_dir)

    page.goto(f"{live_server.url}/models?model={model_id}&project={project['id']}")
    downloads = page.get_by_role("group", name="Download for a car")
    for name in ("ONNX", "Donkeycar part", "TorchScript"):
        expect(downloads.get_by_role("link", name=name)).to_be_visible()
    with page.expect_download() as got:
        downloads.get_by_role("link", name="ONNX").click()
    assert got.value.suggested_filename == f"model-{model_id}-onnx.zip"
    with zipfile.ZipFile(io.BytesIO(Path(got.value.path()).read_bytes())) as zf:
        zf.extractall(tmp_path / "car")
    with page.expect_download() as got:
        downloads.get_by_role("link", name="Donkeycar part").click()
    assert got.value.suggested_filename == "backseat_pilot.py"
    shutil.copyfile(got.value.path(), tmp_path / "car" / "backseat_pilot.py")

    onnx_file = tmp_path / "car" / f"model-{model_id}.onnx"
    policy = load_policy(model_dir)
    session = ort.InferenceSession(str(onnx_file), providers=["CPUExecutionProvider"])
    np.testing.assert_allclose(
        session.run(None, {"frames": frames})[0], policy.steer_batch(frames) * 50.0, rtol=0, atol=1e-4
    )
    part = load_part(tmp_path / "car" / "backseat_pilot.py").BackseatPilot(str(onnx_file), throttle=0.2)
    angles = [part.run(f) for f in frames]
    np.testing.assert_allclose([a for a, _t in angles], policy.steer_batch(frames), rtol=0, atol=1e-5)
