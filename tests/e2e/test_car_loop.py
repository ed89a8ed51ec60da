"""The whole loop for a real car, in real Chromium against a fresh Backseat with a real Celery
worker (issue #24's "Done when"): two Donkeycar tubs, rendered by the built-in simulator with
Donkeycar's default camera (backseat.cameras.FORMAT_DEFAULTS["donkey"]), are imported through
the Drives page after the project's camera is set to that geometry; both drives are labeled
with the keyboard on the labeling page; a snapshot is made and a smoke-preset job trained,
whose default evaluation (``auto``) runs offline and replay on the model's validation frames;
the Models page shows both tracks' columns and the model's per-drive table and plot; and the
ONNX and the Donkeycar part downloaded from the model page steer the tub's own JPEG frames as
the policy does."""

from __future__ import annotations

import io
import json
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from playwright.sync_api import expect

from tests.core.test_export import load_part
from tests.e2e.test_labeling import Api, current_frame, log_in, saved

pytestmark = pytest.mark.browser
ort = pytest.importorskip("onnxruntime")

SECONDS = 12.0  # per drive, at the simulator's 20 Hz: 240 records a tub
TOL_DEG = 1e-4


def donkey_tub_zip(folder: str, seed: int, driver: Any) -> tuple[bytes, list[np.ndarray]]:
    """A Donkeycar tub v2 (manifest.json, one catalog, images/*.jpg, as donkeycar's Tub
    writes it) of one simulated drive seen by Donkeycar's default camera; returns the zip and
    the frames as a car's computer decodes them from the tub's JPEGs (RGB uint8)."""
    import cv2

    from backseat.cameras import FORMAT_DEFAULTS
    from backseat.sim.record import record

    d = record(driver, seconds=SECONDS, seed=seed, camera=FORMAT_DEFAULTS["donkey"])
    assert d.frames is not None and d.frames.shape[1:] == (120, 160, 3), d.frames.shape
    buf, decoded, recs = io.BytesIO(), [], []
    with zipfile.ZipFile(buf, "w") as zf:
        for i, frame in enumerate(d.frames):
            ok, jpg = cv2.imencode(".jpg", cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
            assert ok
            name = f"{i}_cam_image_array_.jpg"
            zf.writestr(f"{folder}/images/{name}", jpg.tobytes())
            decoded.append(cv2.cvtColor(cv2.imdecode(jpg, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB))
            recs.append(
                json.dumps(
                    {
                        "_index": i,
                        "_session_id": f"e2e_{seed}",
                        "_timestamp_ms": 1_700_000_000_000 + int(round(float(d.t[i]) * 1000)),
                        "cam/image_array": name,
                        "user/angle": float(d.theta[i]),  # Donkeycar's [-1, 1], + = right
                        "user/throttle": 0.3,
                        "user/mode": "user",
                        "car/speed": float(d.speed[i]),
                    }
                )
            )
        zf.writestr(f"{folder}/catalog_0.catalog", "\n".join(recs) + "\n")
        manifest = [
            ["cam/image_array", "user/angle", "user/throttle", "user/mode", "car/speed"],
            ["image_array", "float", "float", "str", "float"],
            {},
            {},
            {
                "paths": ["catalog_0.catalog"],
                "current_index": len(recs),
                "max_len": 1000,
                "deleted_indexes": [],
            },
        ]
        zf.writestr(f"{folder}/manifest.json", "\n".join(json.dumps(x) for x in manifest))
    return buf.getvalue(), decoded


def label_whole_drive(page: Any, base: str, drive: dict[str, Any]) -> None:
    """Plays the drive from its start at 2x, holding ← then → for parts of it (the keyboard's
    correction ramps while held and returns to 0 on release), until the last frame."""
    page.goto(f"{base}/label/{drive['id']}")
    expect(page.get_by_role("heading", level=1, name=drive["name"])).to_be_visible()
    expect(page.get_by_role("button", name="Play")).to_be_enabled()
    for _ in range(3):
        page.keyboard.press("]")
    expect(page.get_by_label("Speed", exact=True)).to_have_value("2")
    page.keyboard.press("Home")
    last = drive["n_frames"] - 1
    page.keyboard.press("Space")
    expect(page.get_by_role("button", name="Pause")).to_be_visible()
    for key, until in (("ArrowLeft", last // 4), ("ArrowRight", last // 2)):
        page.keyboard.down(key)
        page.wait_for_function(
            "n => Number(document.querySelector('[aria-label=\"Current frame\"]').textContent) >= n",
            arg=until,
        )
        page.keyboard.up(key)
    # Playback stops by itself on the last frame.
    expect(page.get_by_role("button", name="Play")).to_be_visible(timeout=30_000)
    assert current_frame(page) == last
    saved(page)


def test_car_loop_import_label_train_evaluate_export(
    page: Any, live_server: Any, tmp_path: Path, screenshot: Any
) -> None:
    from backseat.policy import load_policy
    from backseat.sim.demonstrators import make_driver

    base = live_server.url
    tubs = {
        "garage-optimal": donkey_tub_zip("tub_optimal", 11, make_driver("optimal")),
        "garage-swerve": donkey_tub_zip("tub_swerve", 12, make_driver("swerve", "left")),
    }
    log_in(page, live_server)
    api = Api(page, base)
    project = api.call("POST", "/api/projects", {"name": "Garage car"})
    pid = project["id"]

    # The project's camera: Donkeycar's default, saved from the Camera card.
    page.goto(f"{base}/drives?project={pid}")
    page.get_by_text("not set: each format's default").click()
    camera = page.get_by_role("form", name="Project camera")
    camera.get_by_role("button", name="donkey").click()
    expect(camera.get_by_label("Horizontal field of view (°)")).to_have_value("120")
    camera.get_by_role("button", name="Save camera").click()
    expect(camera.get_by_role("status")).to_have_text("Camera saved")
    expect(page.get_by_text("160×120, 120° wide")).to_be_visible()

    # Both tubs through the upload form.
    form = page.get_by_role("form", name="Upload a drive")
    form.get_by_label("Format", exact=True).select_option("donkey")
    n_records = int(round(SECONDS * 20))
    for name, (data, _frames) in tubs.items():
        form.get_by_label("Drive name").fill(name)
        form.get_by_label(re.compile(r"^Drive files?")).set_input_files(
            {"name": f"{name}.zip", "mimeType": "application/zip", "buffer": data}
        )
        form.get_by_role("button", name="Upload").click()
        expect(form.get_by_role("status", name="Import status")).to_have_text(
            re.compile(rf"Imported .*{name}.*: {n_records} frames"), timeout=60_000
        )
    drives = {d["name"]: d for d in api.call("GET", f"/api/projects/{pid}/drives")["items"]}
    assert sorted(drives) == sorted(tubs)
    for d in drives.values():
        assert d["meta"]["camera"]["hfov_deg"] == 120.0 and d["meta"]["camera"]["width"] == 160, d["meta"]

    # Labeling: the keyboard, every frame of both drives.
    for d in drives.values():
        label_whole_drive(page, base, d)
        labels = api.call("GET", f"/api/drives/{d['id']}/labels")["annotators"][live_server.username]
        assert all(c is not None for c in labels), f"{d['name']}: {labels.count(None)} frames unlabeled"

    # A snapshot of both drives at every labeled frame, then a smoke-preset job.
    page.goto(f"{base}/datasets?project={pid}")
    snap = page.get_by_role("form", name="New snapshot")
    for name in tubs:
        expect(snap.get_by_label(name)).to_be_checked()
    snap.get_by_label("Name").fill("garage tubs")
    snap.get_by_label("Sampling (frames/s)").fill("")
    snap.get_by_role("button", name="Create snapshot").click()
    expect(page.get_by_role("table", name="Snapshots")).to_contain_text("garage tubs")
    page.get_by_role("link", name="Train", exact=True).click()
    expect(page).to_have_url(re.compile(r"/jobs\?project=\d+&snapshot=\d+"))
    job_form = page.get_by_role("form", name="Queue training")
    job_form.get_by_role("button", name=re.compile("Smoke test")).click()
    expect(job_form.get_by_role("button", name=re.compile("Smoke test"))).to_have_attribute(
        "aria-pressed", "true"
    )
    job_form.get_by_label("Job name", exact=True).fill("garage smoke")
    job_form.get_by_role("button", name="Queue job").click()
    detail = page.get_by_role("heading", name=re.compile(r"Job \d+: garage smoke"))
    expect(detail).to_be_visible()
    card = page.locator("section.card", has=detail)
    expect(card.get_by_text("succeeded", exact=True).first).to_be_visible(timeout=120_000)
    # auto on drives from a car: an offline and a replay evaluation, no simulator one.
    jobs = page.get_by_role("table", name="Jobs")
    expect(jobs.get_by_role("row", name=re.compile(r"eval.*succeeded"))).to_have_count(2, timeout=120_000)

    # The Models page: the offline track's columns, then the replay track's.
    page.goto(f"{base}/models?project={pid}")
    track = page.get_by_label("Track")
    expect(track.locator("option")).to_have_count(2)
    values = track.locator("option").all_inner_texts()
    assert sorted(v.split("/")[0] for v in values) == ["offline", "replay"], values
    models = api.call("GET", f"/api/models?project_id={pid}")["items"]
    assert len(models) == 1, models
    model_id = models[0]["id"]
    board = page.get_by_role("table", name="Leaderboard")
    for kind, columns in (
        ("offline", ["MAE vs θ + c", "RMSE vs θ + c", "MAE vs θ (f > 0)", "Toward c", "Smoothness"]),
        ("replay", ["Autonomy", "Interventions / km"]),
    ):
        track.select_option(next(v for v in values if v.startswith(kind + "/")))
        expect(page.get_by_role("heading", name=f"Leaderboard: {kind}")).to_be_visible()
        for col in columns:
            expect(board.get_by_role("columnheader", name=col)).to_be_visible()
        row = board.get_by_role("row", name=re.compile(rf"#{model_id} "))
        expect(row).to_be_visible()
        if kind == "offline":
            expect(row).to_contain_text("°")
        else:
            expect(row).to_contain_text("%")
    screenshot(page, "car-loop-replay-leaderboard", full_page=True)

    # The model page: the per-drive tables and the offline plot.
    row.get_by_role("button", name=re.compile(rf"#{model_id} ")).click()
    expect(page.get_by_role("heading", name=re.compile(rf"Model {model_id}:"))).to_be_visible()
    offline = page.get_by_role("table", name="offline evaluation per drive")
    expect(offline.get_by_role("row")).not_to_have_count(1)  # a header and a row per drive
    expect(offline).to_contain_text("garage-")
    expect(page.get_by_role("table", name="replay evaluation per drive")).to_contain_text("garage-")
    expect(page.get_by_role("img", name=re.compile(r"^Steering on garage-"))).to_be_visible()
    screenshot(page, "car-loop-model", full_page=True)

    # "Run it on a car": the ONNX zip and the Donkeycar part, and the model itself.
    car = tmp_path / "car"
    downloads = page.get_by_role("group", name="Download for a car")
    with page.expect_download() as got:
        downloads.get_by_role("link", name="ONNX").click()
    with zipfile.ZipFile(io.BytesIO(Path(got.value.path()).read_bytes())) as zf:
        zf.extractall(car)
    with page.expect_download() as got:
        downloads.get_by_role("link", name="Donkeycar part").click()
    assert got.value.suggested_filename == "backseat_pilot.py"
    got.value.save_as(car / "backseat_pilot.py")
    with page.expect_download() as got:
        page.get_by_role("link", name="Download", exact=True).click()
    with zipfile.ZipFile(io.BytesIO(Path(got.value.path()).read_bytes())) as zf:
        zf.extractall(tmp_path / "model")

    policy = load_policy(tmp_path / "model" / f"model-{model_id}")
    theta_max = float(policy.config.theta_max_deg)
    onnx_file = car / f"model-{model_id}.onnx"
    part = load_part(car / "backseat_pilot.py").BackseatPilot(str(onnx_file), throttle=0.2)
    for name, (_data, frames) in tubs.items():
        arr = np.stack(frames)
        want_deg = policy.steer_batch(arr).astype(np.float64) * theta_max
        out = [part.run(f) for f in frames]
        got_deg = np.array([a for a, _t in out], np.float64) * theta_max
        np.testing.assert_allclose(got_deg, want_deg, rtol=0, atol=TOL_DEG, err_msg=name)
        assert {t for _a, t in out} == {0.2}
