"""Load a trained model for inference: ``policy(obs) -> steering``.

``obs`` is one (H, W, 3) uint8 RGB front-camera frame of any size (the
built-in simulator renders 120x160); the policy crops and resizes it as in
training and returns steering in [-1, 1] (normalized by theta_max).

An FNet's policy is the argmax of its predicted feedback over the candidate
angles in its config (default the authors' 21 angles within +-15 degrees).

A scalar network's batched forward pass can run on onnxruntime (``inference="onnxruntime"``,
or ``"auto"``: where onnx and onnxruntime are installed and the policy is on the CPU): the
network alone is exported, preprocessing stays cv2's. On 2 loaded cores it was 1.3-2.7x
faster than eager torch, with steering equal to ~3e-6 degrees (``bench/eval_speed.py``).
"""

from __future__ import annotations

import io
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch

from backseat.datasets import PREPROCESS, Preprocess
from backseat.nets import build_net
from backseat.train import CHECKPOINT_FORMAT, MODEL_FORMAT, TrainConfig


class Policy:
    """A callable steering policy around a trained network."""

    def __init__(
        self,
        net: torch.nn.Module,
        config: TrainConfig,
        preprocess: Preprocess,
        device: torch.device | str = "cpu",
        inference: str = "torch",
    ) -> None:
        if inference not in INFERENCE:
            raise ValueError(f"inference={inference!r}: expected one of {', '.join(INFERENCE)}")
        self.device = torch.device(device)
        self.net = net.to(self.device).eval()
        self.config = config
        self.preprocess = preprocess
        self.is_fnet = config.is_fnet
        self.angles = torch.tensor(
            [a / config.theta_max_deg for a in config.fnet_angles_deg],
            dtype=torch.float32,
            device=self.device,
        )
        if self.is_fnet and len(self.angles) == 0:
            raise ValueError("an FNet policy needs at least one candidate angle (fnet_angles_deg)")
        if inference == "auto":
            inference = (
                "onnxruntime"
                if self.device.type == "cpu" and not self.is_fnet and ort_available()
                else "torch"
            )
        if inference == "onnxruntime" and (self.is_fnet or self.device.type != "cpu"):
            raise ValueError("inference='onnxruntime' needs a scalar (non-FNet) network on the CPU")
        self.inference = inference
        self._session: Any = None  # built on the first batch: the weights are final by then

    def _input(self, obs: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(self.preprocess(obs)).to(self.device)

    @torch.inference_mode()
    def steer_batch(self, obs: np.ndarray) -> np.ndarray:
        """(B, H, W, 3) uint8 RGB -> (B,) float32 steering in [-1, 1]."""
        if self.inference == "onnxruntime":
            y = self._ort().run(None, {"x": self.preprocess(obs)})[0].reshape(-1)
            return np.clip(y, -1.0, 1.0).astype(np.float32)
        x = self._input(obs)
        if not self.is_fnet:
            return self.net(x).clamp(-1, 1).cpu().numpy().astype(np.float32)
        b, k = x.shape[0], len(self.angles)
        scores = self._scores(x).reshape(b, k)
        return self.angles[scores.argmax(dim=1)].clamp(-1, 1).cpu().numpy().astype(np.float32)

    def _ort(self) -> Any:
        """The network alone as an onnxruntime session, on torch's thread count; the weights
        are read once, so a policy on onnxruntime must not be trained further."""
        if self._session is None:
            import onnxruntime as ort

            example = torch.from_numpy(self.preprocess(np.zeros((1, 120, 160, 3), np.uint8)))
            buf = io.BytesIO()
            with warnings.catch_warnings():  # the TorchScript-based exporter; no onnxscript needed
                warnings.simplefilter("ignore")
                torch.onnx.export(
                    self.net,
                    (example,),
                    buf,  # type: ignore[arg-type]  # the TorchScript exporter writes a BytesIO too
                    dynamo=False,
                    opset_version=17,
                    input_names=["x"],
                    output_names=["y"],
                    dynamic_axes={"x": {0: "batch"}, "y": {0: "batch"}},
                )
            opts = ort.SessionOptions()
            opts.intra_op_num_threads, opts.inter_op_num_threads = torch.get_num_threads(), 1
            # no busy-waiting between batches: the simulator needs that core
            opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
            self._session = ort.InferenceSession(buf.getvalue(), opts, providers=["CPUExecutionProvider"])
        return self._session

    def _scores(self, x: torch.Tensor) -> torch.Tensor:
        """An FNet's feedback for every (frame, candidate angle), frame-major. The trunk runs
        once per frame and only the head once per angle: K times cheaper than K full passes."""
        net: Any = self.net  # a backseat.nets network: features() and head
        k = len(self.angles)
        return net.head(net.features(x).repeat_interleave(k, dim=0), self.angles.repeat(x.shape[0]))

    def feedback(self, obs: np.ndarray) -> np.ndarray:
        """FNet only: (K,) predicted feedback of each candidate angle for one frame."""
        if not self.is_fnet:
            raise ValueError("feedback() needs an FNet (a model trained with loss='fnet')")
        with torch.inference_mode():
            return self._scores(self._input(obs)).cpu().numpy()

    def __call__(self, obs: np.ndarray) -> float:
        arr = np.asarray(obs)
        if arr.ndim != 3 or arr.shape[-1] != 3:
            raise ValueError(f"obs: expected one (H, W, 3) uint8 RGB frame, got shape {arr.shape}")
        return float(self.steer_batch(arr[None])[0])


INFERENCE = ("torch", "onnxruntime", "auto")
"""How a policy runs its network's batched forward pass (``Policy(inference=...)``)."""


def ort_available() -> bool:
    """Whether onnxruntime and onnx (torch's exporter writes through it) are installed."""
    import importlib.util

    return all(importlib.util.find_spec(m) is not None for m in ("onnx", "onnxruntime"))


def _preprocess_from(doc: Any, net: str, input_hw: Any) -> Preprocess:
    if isinstance(doc, dict):
        return Preprocess(**doc)
    pre = PREPROCESS.get(net, PREPROCESS["pilotnet"])
    if input_hw is not None:
        pre = Preprocess(int(input_hw[0]), int(input_hw[1]), pre.crop_top, pre.crop_bottom)
    return pre


def load_policy(path: str | Path, *, device: str = "cpu", inference: str = "torch") -> Policy:
    """Load an exported model directory (model.pt + config.json, from
    ``Trainer.export``) or a training checkpoint file (``.pt``) as a Policy.
    Weights are read with ``torch.load(weights_only=True)``. ``inference``: see
    :class:`Policy`; evaluations ask for ``"auto"`` (onnxruntime where it is installed, for a
    scalar network on the CPU). Torch stays the default where a first step must not wait for
    the ONNX export (driving along) or where the network itself is checked (a car export)."""
    p = Path(path)
    if p.is_dir():
        cfg_path = p / "config.json"
        try:
            doc = json.loads(cfg_path.read_text())
        except FileNotFoundError as e:
            raise FileNotFoundError(f"{cfg_path}: missing; expected an export from Trainer.export") from e
        if doc.get("format") != MODEL_FORMAT:
            raise ValueError(
                f"{cfg_path}: field 'format' is {doc.get('format')!r}, expected {MODEL_FORMAT!r}"
            )
        config = TrainConfig.from_dict(doc["config"])
        weights = p / "model.pt"
        state = _read_weights(weights)
        pre = _preprocess_from(doc.get("preprocess"), config.net, doc.get("input_hw"))
    else:
        weights = p
        ckpt = _read_weights(p)
        if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(
                f"{p}: not a backseat checkpoint (field 'format' should be "
                f"{CHECKPOINT_FORMAT!r}) nor an export directory"
            )
        config = TrainConfig.from_dict(json.loads(ckpt["config"]))
        state = ckpt["model"]
        pre_doc = json.loads(ckpt["preprocess"]) if "preprocess" in ckpt else None
        pre = _preprocess_from(pre_doc, config.net, ckpt.get("input_hw"))
    net = build_net(config.net, fnet=config.is_fnet, input_hw=(pre.height, pre.width), **config.net_kwargs)
    try:
        net.load_state_dict(state)
    except RuntimeError as e:  # torch's message spans lines: one line, capped
        detail = " ".join(str(e).split())[:300]
        raise ValueError(
            f"{weights}: the weights do not fit the {config.net} network its config names ({detail})"
        ) from e
    return Policy(net, config, pre, device=device, inference=inference)


def _read_weights(path: Path) -> Any:
    """``torch.load(weights_only=True)``; a file that is gone or not PyTorch weights (corrupt,
    truncated, another kind of file) is named in a FileNotFoundError or ValueError, not
    torch's page-long unpickling error."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing; expected the weights of an export from Trainer.export")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises unpickling, zip, EOF and decode errors alike here
        raise ValueError(f"{path}: not a PyTorch weights file torch can read (corrupt or truncated?)") from e
