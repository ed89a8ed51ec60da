"""A Backseat model as a Donkeycar pilot part. One self-contained file: numpy and onnxruntime
only (no torch, no Backseat), for the car's computer.

Copy it and the model's ``.onnx`` (with its ``.onnx.json`` sidecar, from Backseat's model page,
``GET /api/models/{id}/export?format=onnx`` or ``backseat export MODEL --format onnx``) next to
your car's ``manage.py``, then add::

    from backseat_pilot import BackseatPilot

    V.add(
        BackseatPilot("model.onnx", throttle=cfg.AI_THROTTLE_MULT * 0.3),
        inputs=["cam/image_array"],
        outputs=["pilot/angle", "pilot/throttle"],
        run_condition="run_pilot",
    )

The ONNX takes raw camera frames, uint8 (N, H, W, 3) RGB at the size the model was trained on
(crop, resize and normalization are inside it) and returns steering θ in degrees, positive =
steer right. Donkeycar's ``pilot/angle`` has the same sign (positive = right) in [-1, 1]:
``angle = θ / theta_max_deg``, clipped, where ``theta_max_deg`` (default the model's, from the
sidecar) is the steering in degrees at angle ±1 on your car. Backseat's models steer only:
``throttle`` is a constant you choose (0 leaves the car standing).

Check it on your own frames: ``python backseat_pilot.py model.onnx frames.npy`` prints one
angle per frame of an (N, H, W, 3) uint8 array.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import onnxruntime as ort

METADATA_KEY = "backseat"


class BackseatPilot:
    """Donkeycar part: ``run(img_arr) -> (angle, throttle)``, angle in [-1, 1], + = right."""

    def __init__(
        self,
        model_path: str,
        throttle: float = 0.0,
        theta_max_deg: float | None = None,
        sidecar_path: str | None = None,
        providers: list[str] | None = None,
    ) -> None:
        self.session = ort.InferenceSession(str(model_path), providers=providers or ["CPUExecutionProvider"])
        self.sidecar = self._read_sidecar(Path(model_path), sidecar_path)
        inp = self.session.get_inputs()[0]
        self.input_name = inp.name
        self.frame_hw = (int(inp.shape[1]), int(inp.shape[2]))
        self.theta_max_deg = float(
            theta_max_deg if theta_max_deg is not None else self.sidecar["theta_max_deg"]
        )
        if not self.theta_max_deg > 0:
            raise ValueError(f"theta_max_deg={self.theta_max_deg}: must be > 0 (degrees at angle 1)")
        self.throttle = float(throttle)
        self.last_theta_deg = 0.0

    def _read_sidecar(self, model: Path, sidecar_path: str | None) -> dict:
        side = Path(sidecar_path) if sidecar_path else model.with_name(model.name + ".json")
        if side.is_file():
            return json.loads(side.read_text())
        meta = self.session.get_modelmeta().custom_metadata_map
        if METADATA_KEY in meta:
            return json.loads(meta[METADATA_KEY])
        raise FileNotFoundError(f"{side}: missing, and {model} carries no '{METADATA_KEY}' metadata")

    def steer_deg(self, frames: np.ndarray) -> np.ndarray:
        """(N, H, W, 3) uint8 RGB -> (N,) steering θ in degrees, + = right."""
        arr = np.ascontiguousarray(frames, dtype=np.uint8)
        if arr.ndim != 4 or arr.shape[1:] != (*self.frame_hw, 3):
            h, w = self.frame_hw
            raise ValueError(
                f"frames: expected (N, {h}, {w}, 3) uint8 RGB (the camera the model was trained on), "
                f"got shape {arr.shape}"
            )
        return self.session.run(None, {self.input_name: arr})[0]

    def run(self, img_arr: np.ndarray | None) -> tuple[float, float]:
        if img_arr is None:  # the camera has not delivered a frame yet
            return 0.0, 0.0
        self.last_theta_deg = float(self.steer_deg(np.asarray(img_arr)[None])[0])
        angle = min(1.0, max(-1.0, self.last_theta_deg / self.theta_max_deg))
        return angle, self.throttle

    def shutdown(self) -> None:
        pass


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python backseat_pilot.py MODEL.onnx FRAMES.npy")
    pilot = BackseatPilot(sys.argv[1])
    for frame in np.load(sys.argv[2]):
        print(f"{pilot.run(frame)[0]:.6f}")
