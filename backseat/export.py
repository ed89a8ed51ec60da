"""Export a trained model for a car: one file a Raspberry Pi or a Jetson runs without Backseat.

The exported graph takes what a camera gives, a batch of raw frames ``(N, H, W, 3)`` uint8 RGB
at the frame size the model was trained on, and returns ``(N,)`` float32 steering θ in
degrees (positive = steer right). Everything between is inside the graph: the policy's crop
and resize (its :class:`backseat.datasets.Preprocess`, read from the model, never copied), the
network's normalization, the clamp to ±θ_max and, for an FNet, the argmax over its candidate
angles. A sidecar JSON (:func:`sidecar`) names the input size, θ_max, the sign convention,
the preprocessing and the training snapshot.

The resize is ``cv2.resize(..., INTER_AREA)`` as training runs it, rebuilt from fixed
indices and weights for the one input size, bit for bit on each of OpenCV's paths:

- a side is enlarged (the simulator's and a Donkeycar's 120x160 to PilotNet's 66x200):
  OpenCV's fixed-point bilinear pass with area-mode coefficients, in integers;
- both sides shrink by integers: block sums, rounded as OpenCV rounds them;
- both sides shrink otherwise (Udacity's 320x160): OpenCV's float32 area sums, in its order;
- the same size: the crop only.

:func:`build` checks the graph's preprocessing against ``Preprocess.__call__`` on frames and
records how many pixels differ (0 wherever the tests look) in the sidecar.

Formats: ``onnx`` (opset :data:`OPSET`, dynamic batch; needs ``backseat[export]``) and
``torchscript`` (``torch.jit.load``).
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from backseat.datasets import Preprocess
from backseat.policy import Policy

EXPORT_FORMAT = "backseat-export/1"
FORMATS = ("onnx", "torchscript")
"""The export formats, as ``backseat export --format`` and the API name them."""
SUFFIX = {"onnx": ".onnx", "torchscript": ".ts"}
OPSET = 17
INPUT_NAME = "frames"
OUTPUT_NAME = "theta_deg"
METADATA_KEY = "backseat"
"""The sidecar is also inside the file: ONNX metadata ``backseat``, TorchScript extra file
``backseat.json``."""
SIGN_CONVENTION = (
    "positive theta = steer right (the car turns clockwise seen from above), as backseat's "
    "simulator and drive format; Donkeycar's pilot/angle has the same sign: "
    "angle = theta_deg / theta_max_deg"
)

_COEF_BITS = 11  # OpenCV's INTER_RESIZE_COEF_BITS
_COEF_SCALE = 1 << _COEF_BITS


class ExportError(ValueError):
    """The model cannot be exported as asked; the message says why and what would work."""


def default_frame_hw() -> tuple[int, int]:
    """The built-in simulator's camera frame (height, width)."""
    from backseat.sim.camera import CameraParams

    cam = CameraParams()
    return cam.height, cam.width


def crop_rows(pre: Preprocess, height: int) -> tuple[int, int]:
    """The rows [top, bottom) that ``pre`` keeps of a frame ``height`` rows tall (its rule)."""
    top = int(round(pre.crop_top * height))
    bottom = height - int(round(pre.crop_bottom * height))
    if bottom - top < 1:
        raise ExportError(
            f"crop_top={pre.crop_top}, crop_bottom={pre.crop_bottom} leave no rows of a {height}-row frame"
        )
    return top, bottom


# --- OpenCV's INTER_AREA, rebuilt --------------------------------------------------------------


def _linear_taps(src: int, dst: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """OpenCV's area-mode bilinear taps (``resize``'s coefficient loop with ``area_mode``):
    per output index the two source indices and their 11-bit fixed-point weights."""
    inv_scale = dst / src
    scale = 1.0 / inv_scale  # as OpenCV: the double reciprocal, not src / dst
    i0 = np.empty(dst, np.int64)
    w = np.empty((dst, 2), np.int64)
    for d in range(dst):
        s = math.floor(d * scale)
        f = np.float32((d + 1) - (s + 1) * inv_scale)
        f = np.float32(0.0) if f <= 0 else np.float32(f - np.float32(math.floor(f)))
        if s >= src - 1:
            s, f = src - 1, np.float32(0.0)
        i0[d] = s
        w[d, 0] = int(np.clip(np.rint((np.float32(1.0) - f) * _COEF_SCALE), -32768, 32767))
        w[d, 1] = int(np.clip(np.rint(f * _COEF_SCALE), -32768, 32767))
    return i0, np.minimum(i0 + 1, src - 1), w


def _area_taps(src: int, dst: int) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV's area decimation table (``computeResizeAreaTab``) as (K, dst) source indices
    and float32 weights, tap k of every output in OpenCV's order (unused taps: weight 0)."""
    scale = 1.0 / (dst / src)
    taps: list[list[tuple[int, np.float32]]] = []
    for d in range(dst):
        f1 = d * scale
        f2 = f1 + scale
        cell = min(scale, src - f1)
        s2 = min(math.floor(f2), src - 1)
        s1 = min(math.ceil(f1), s2)
        t = []
        if s1 - f1 > 1e-3:
            t.append((s1 - 1, np.float32((s1 - f1) / cell)))
        t.extend((s, np.float32(1.0 / cell)) for s in range(s1, s2))
        if f2 - s2 > 1e-3:
            t.append((s2, np.float32(min(min(f2 - s2, 1.0), cell) / cell)))
        taps.append(t)
    k = max(len(t) for t in taps)
    idx = np.zeros((k, dst), np.int64)
    w = np.zeros((k, dst), np.float32)
    for d, t in enumerate(taps):
        for j, (si, a) in enumerate(t):
            idx[j, d], w[j, d] = si, a
    return idx, w


def _integer_scale(src: int, dst: int) -> int | None:
    """The integer shrink factor when OpenCV takes its fast area path (``is_area_fast``)."""
    scale = 1.0 / (dst / src)
    i = int(round(scale))
    return i if abs(scale - i) < np.finfo(np.float64).eps else None


class FramePipeline(nn.Module):
    """Raw frames (N, H, W, 3) uint8 RGB -> (N, 3, height, width) float32 holding the uint8
    values ``Preprocess`` gives (the networks normalize them themselves), for one H x W.

    Modes, as ``cv2.resize(INTER_AREA)`` chooses: ``crop`` (same size), ``linear`` (a side is
    enlarged: fixed-point bilinear with area coefficients), ``area-int`` (both sides shrink by
    integers: block sums, rounded as OpenCV), ``area`` (both shrink: float32 weighted sums in
    OpenCV's order, rounded half to even)."""

    def __init__(self, pre: Preprocess, frame_hw: tuple[int, int]) -> None:
        super().__init__()
        h, w = int(frame_hw[0]), int(frame_hw[1])
        if h < 1 or w < 1:
            raise ExportError(f"frame size {h}x{w}: both sides must be at least 1 pixel")
        self.frame_hw = (h, w)
        self.top, self.bottom = crop_rows(pre, h)
        src_h, out_h, out_w = self.bottom - self.top, pre.height, pre.width
        self.out_hw = (out_h, out_w)
        iy, ix = _integer_scale(src_h, out_h), _integer_scale(w, out_w)
        if (src_h, w) == (out_h, out_w):
            self.mode = "crop"
        elif out_w / w >= 1 or out_h / src_h >= 1:
            self.mode = "linear"  # OpenCV takes the area path only when both sides shrink
        elif iy is not None and ix is not None:
            self.mode = "area-int"
        else:
            self.mode = "area"
        self.block = (iy or 1, ix or 1)
        self.taps: list[tuple[str, int]] = []
        """(axis, tensor dim) per tap; its index and weight are the buffers <axis><n>_idx/_w."""
        if self.mode == "linear":
            x0, x1, xw = _linear_taps(w, out_w)
            y0, y1, yw = _linear_taps(src_h, out_h)
            for k, (xi, yi) in enumerate(((x0, y0), (x1, y1))):
                self._add_tap("x", 3, xi, xw[:, k].astype(np.int32), (1, 1, 1, out_w))
                self._add_tap("y", 2, yi, yw[:, k].astype(np.int32), (1, 1, out_h, 1))
        elif self.mode == "area":
            for axis, dim, (idx, wt), shape in (
                ("x", 3, _area_taps(w, out_w), (1, 1, 1, out_w)),
                ("y", 2, _area_taps(src_h, out_h), (1, 1, out_h, 1)),
            ):
                for k in range(len(idx)):
                    self._add_tap(axis, dim, idx[k], wt[k], shape)

    def _add_tap(
        self, axis: str, dim: int, idx: np.ndarray, weight: np.ndarray, shape: tuple[int, ...]
    ) -> None:
        n = sum(1 for a, _d in self.taps if a == axis)
        i_name, w_name = f"{axis}{n}_idx", f"{axis}{n}_w"
        self.register_buffer(i_name, torch.from_numpy(np.ascontiguousarray(idx, np.int64)))
        self.register_buffer(w_name, torch.from_numpy(np.ascontiguousarray(weight)).reshape(shape))
        self.taps.append((axis, dim))

    def _tap_list(self, axis: str) -> list[tuple[int, torch.Tensor, torch.Tensor]]:
        # the buffers by name, so .to() and tracing see the module's own tensors
        dims = [d for a, d in self.taps if a == axis]
        return [
            (d, getattr(self, f"{axis}{n}_idx"), getattr(self, f"{axis}{n}_w")) for n, d in enumerate(dims)
        ]

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        x = frames[:, self.top : self.bottom].permute(0, 3, 1, 2)
        if self.mode == "crop":
            return x.to(torch.float32)
        if self.mode == "area-int":
            (by, bx), (oh, ow) = self.block, self.out_hw
            s = x[:, :, : oh * by, : ow * bx].to(torch.int32).reshape(-1, 3, oh, by, ow, bx).sum(dim=(3, 5))
            if self.block == (2, 2):
                return ((s + 2) // 4).to(torch.float32)  # OpenCV's vectorized 2x2 average
            area = np.float32(1.0 / (by * bx))
            return torch.round(s.to(torch.float32) * float(area)).clamp(0, 255)
        if self.mode == "area":
            f = x.to(torch.float32)
            buf = torch.zeros(())
            for k, (dim, idx, wt) in enumerate(self._tap_list("x")):
                term = f.index_select(dim, idx) * wt
                buf = term if k == 0 else buf + term
            acc = torch.zeros(())
            for k, (dim, idx, wt) in enumerate(self._tap_list("y")):
                term = wt * buf.index_select(dim, idx)
                acc = term if k == 0 else acc + term
            return torch.round(acc).clamp(0, 255)
        s = x.to(torch.int32)
        (_d, x0, xw0), (_d, x1, xw1) = self._tap_list("x")
        (_d, y0, yw0), (_d, y1, yw1) = self._tap_list("y")
        # horizontal pass: exact integers (pixel * 11-bit weight, two taps)
        hr = s.index_select(3, x0) * xw0 + s.index_select(3, x1) * xw1
        # vertical pass as OpenCV's vectorized 32s->8u step: (r >> 4) * w >> 16 per tap, then
        # a rounding shift by 2; every value is >= 0, so // is the shift
        r0 = hr.index_select(2, y0) // 16 * yw0 // 65536
        r1 = hr.index_select(2, y1) // 16 * yw1 // 65536
        return ((r0 + r1 + 2) // 4).clamp(0, 255).to(torch.float32)


class ExportedPolicy(nn.Module):
    """Raw frames -> θ in degrees: the pipeline, the network and the policy's output rule."""

    angles: torch.Tensor
    net: nn.Module

    def __init__(self, policy: Policy, frame_hw: tuple[int, int]) -> None:
        super().__init__()
        self.pipeline = FramePipeline(policy.preprocess, frame_hw)
        self.net = copy.deepcopy(policy.net).cpu().eval()  # the policy keeps its own, on its device
        self.is_fnet = policy.is_fnet
        self.theta_max_deg = float(policy.config.theta_max_deg)
        self.register_buffer("angles", policy.angles.detach().cpu().clone())

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        x = self.pipeline(frames)
        steer: torch.Tensor
        if not self.is_fnet:
            steer = self.net(x).clamp(-1, 1)
        else:
            # Policy._scores: the trunk once per frame, the head once per candidate angle,
            # frame-major; expand/reshape instead of repeat_interleave keeps the batch dynamic
            net: Any = self.net
            feats = net.features(x).flatten(1)
            k = self.angles.shape[0]
            rows = feats.unsqueeze(1).expand(-1, k, -1).reshape(-1, feats.shape[1])
            angles = self.angles.unsqueeze(0).expand(feats.shape[0], -1).reshape(-1)
            scores = net.head(rows, angles).reshape(-1, k)
            steer = self.angles[scores.argmax(dim=1)].clamp(-1, 1)
        return steer * self.theta_max_deg


# --- building, checking, writing ---------------------------------------------------------------


@dataclass
class ExportInfo:
    """What :func:`export` wrote, and the sidecar's content."""

    path: Path
    sidecar_path: Path
    sidecar: dict[str, Any] = field(default_factory=dict)


def check_pipeline(pipeline: FramePipeline, pre: Preprocess, frames: np.ndarray) -> dict[str, Any]:
    """Compare the graph's preprocessing with ``Preprocess.__call__`` on ``frames``."""
    with torch.no_grad():
        ours = pipeline(torch.from_numpy(np.ascontiguousarray(frames))).numpy()
    ref = pre(frames).astype(np.float32)
    diff = np.abs(ours - ref)
    return {
        "frames": int(len(frames)),
        "pixels_differing": int((diff > 0).sum()),
        "max_abs_diff": float(diff.max()) if diff.size else 0.0,
    }


def check_frames(frame_hw: tuple[int, int], n: int = 4, seed: int = 0) -> np.ndarray:
    """Random frames plus smooth ones (a gradient), for :func:`check_pipeline`."""
    h, w = frame_hw
    rng = np.random.default_rng(seed)
    noise = rng.integers(0, 256, (n, h, w, 3), dtype=np.uint8)
    ramp = np.linspace(0, 255, w, dtype=np.float32)[None, :, None] * np.ones((h, 1, 3), np.float32)
    return np.concatenate([noise, ramp.astype(np.uint8)[None]])


def build(policy: Policy, frame_hw: tuple[int, int]) -> tuple[ExportedPolicy, dict[str, Any]]:
    """The exportable module for frames of ``frame_hw`` and its preprocessing check."""
    module = ExportedPolicy(policy, frame_hw).eval()
    module.requires_grad_(False)
    check = check_pipeline(module.pipeline, policy.preprocess, check_frames(module.pipeline.frame_hw))
    return module, check


def sidecar(
    module: ExportedPolicy,
    policy: Policy,
    *,
    fmt: str,
    filename: str,
    check: dict[str, Any],
    snapshot: dict[str, Any] | None = None,
    model: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The sidecar JSON: how to feed the file and read its output."""
    h, w = module.pipeline.frame_hw
    pre = policy.preprocess
    cfg = policy.config
    return {
        "format": EXPORT_FORMAT,
        "file": filename,
        "file_format": fmt,
        "opset": OPSET if fmt == "onnx" else None,
        "model": model or {},
        "input": {
            "name": INPUT_NAME,
            "dtype": "uint8",
            "shape": ["N", h, w, 3],
            "layout": "NHWC, RGB, the raw camera frame",
            "frame_height": h,
            "frame_width": w,
        },
        "output": {"name": OUTPUT_NAME, "dtype": "float32", "shape": ["N"], "unit": "degrees"},
        "theta_max_deg": module.theta_max_deg,
        "sign_convention": SIGN_CONVENTION,
        "preprocessing": {
            **asdict(pre),
            "rows": [module.pipeline.top, module.pipeline.bottom],
            "resize": f"cv2.INTER_AREA to {pre.height}x{pre.width} ({module.pipeline.mode} path)",
            "normalize": "(x - 128) / 128 inside the network",
            "inside_graph": True,
            "check_against_training": check,
        },
        "policy": {
            "net": cfg.net,
            "loss": cfg.loss,
            "fnet": policy.is_fnet,
            "fnet_angles_deg": list(cfg.fnet_angles_deg) if policy.is_fnet else None,
            "output_rule": (
                "argmax of the FNet's feedback over fnet_angles_deg" if policy.is_fnet else "tanh, clamped"
            )
            + ", times theta_max_deg",
        },
        "training_snapshot": snapshot,
    }


def export(
    policy: Policy,
    out: str | Path,
    *,
    fmt: str = "onnx",
    frame_hw: tuple[int, int] | None = None,
    snapshot: dict[str, Any] | None = None,
    model: dict[str, Any] | None = None,
) -> ExportInfo:
    """Write ``policy`` as ``out`` (a file path; its suffix is set by the format) plus the
    sidecar ``<out>.json``. ``frame_hw``: the camera frame (height, width) the model was
    trained on; default the built-in simulator's."""
    if fmt not in FORMATS:
        raise ExportError(f"format {fmt!r}: expected one of {', '.join(FORMATS)}")
    hw = tuple(frame_hw) if frame_hw is not None else default_frame_hw()
    module, check = build(policy, (int(hw[0]), int(hw[1])))
    path = Path(out).with_suffix(SUFFIX[fmt])
    path.parent.mkdir(parents=True, exist_ok=True)
    example = torch.from_numpy(check_frames(module.pipeline.frame_hw, n=1))
    doc = sidecar(module, policy, fmt=fmt, filename=path.name, check=check, snapshot=snapshot, model=model)
    text = json.dumps(doc, indent=2)
    with torch.no_grad():
        if fmt == "onnx":
            _write_onnx(module, example, path, text)
        else:
            traced = torch.jit.trace(module, (example,), check_trace=False)  # type: ignore[no-untyped-call]
            torch.jit.save(traced, str(path), _extra_files={METADATA_KEY + ".json": text})
    side = path.with_name(path.name + ".json")
    side.write_text(text)
    return ExportInfo(path=path, sidecar_path=side, sidecar=doc)


def _write_onnx(module: ExportedPolicy, example: torch.Tensor, path: Path, sidecar_text: str) -> None:
    try:
        import onnx  # torch's exporter serializes through it
    except ModuleNotFoundError as e:
        raise ExportError("ONNX export needs the onnx package: pip install 'backseat[export]'") from e
    import warnings

    with warnings.catch_warnings():
        # the TorchScript-based exporter: no onnxscript needed, and it handles this graph fully
        warnings.simplefilter("ignore")
        torch.onnx.export(
            module,
            (example,),
            str(path),
            dynamo=False,
            opset_version=OPSET,
            input_names=[INPUT_NAME],
            output_names=[OUTPUT_NAME],
            dynamic_axes={INPUT_NAME: {0: "batch"}, OUTPUT_NAME: {0: "batch"}},
        )
    # the sidecar inside the file too, so a file separated from its JSON still says what it is
    proto = onnx.load(str(path))
    entry = proto.metadata_props.add()
    entry.key, entry.value = METADATA_KEY, sidecar_text
    onnx.save(proto, str(path))


def donkeycar_part_path() -> Path:
    """``deploy/donkeycar/backseat_pilot.py``, the Donkeycar part (a checkout, or the server's
    working directory as the Docker image lays it out)."""
    name = Path("deploy") / "donkeycar" / "backseat_pilot.py"
    for root in (Path(__file__).resolve().parents[1], Path.cwd()):
        if (root / name).is_file():
            return root / name
    raise ExportError(f"{name}: not found beside the backseat package nor in {Path.cwd()}")
