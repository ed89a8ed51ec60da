"""Policy networks (state -> steering) and FNets (state, angle -> feedback).

Every network takes images as (B, 3, H, W) uint8 (or float in 0..255) at its
``input_hw`` and normalizes them itself with (x - 128) / 128, the paper's
input; this keeps the data pipeline in cheap uint8. Outputs are (B,) in (-1, 1)
(tanh). An FNet's ``forward(x, angle)`` also takes (B,) candidate angles in
normalized theta units, concatenated onto the first fully connected layer.

- :class:`PilotNet` (Bojarski et al. 2016), the default on CPU: 66x200 input.
- :class:`InceptionNet`, the paper's: Inception v3 cut after ``Mixed_5d``
  (TF-slim "mixed_2"; 288x35x35 at 299x299), then FC 100, 300, 20, 1 and tanh.
  The trunk's parameter names match torchvision's ``inception_v3`` state_dict,
  so :func:`load_inception_weights` loads a local ImageNet weights file strictly.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn
from torch.nn import functional as F


def _normalize(x: torch.Tensor) -> torch.Tensor:
    """uint8 [0, 255] -> float [-1, 1) in one new tensor (in place after the copy: this runs on
    every frame of training and evaluation; exact, since 128 is a power of two)."""
    return x.to(torch.float32, copy=True).sub_(128.0).div_(128.0)


class _Head(nn.Module):
    """FC layers after the convolutional trunk; an FNet concatenates the angle
    onto the input of the first one."""

    def __init__(
        self, in_features: int, sizes: tuple[int, ...], *, fnet: bool, activation: type[nn.Module]
    ) -> None:
        super().__init__()
        self.fnet = fnet
        dims = [in_features + (1 if fnet else 0), *sizes]
        self.fcs = nn.ModuleList(nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:], strict=True))
        self.act = activation()
        self.out = nn.Linear(dims[-1], 1)

    def forward(self, feats: torch.Tensor, angle: torch.Tensor | None = None) -> torch.Tensor:
        h = feats.flatten(1)
        if self.fnet:
            if angle is None:
                raise ValueError("an FNet needs the candidate angle: forward(x, angle)")
            h = torch.cat([h, angle.reshape(-1, 1).to(h.dtype)], dim=1)
        elif angle is not None:
            raise ValueError("a policy network takes no angle; build it with fnet=True for an FNet")
        for fc in self.fcs:
            h = self.act(fc(h))
        return torch.tanh(self.out(h)).squeeze(1)


class PilotNet(nn.Module):
    """Bojarski et al. 2016: conv 24-36-48 (5x5, stride 2), conv 64-64 (3x3),
    FC 100-50-10-1, tanh output. ~250k parameters at 66x200."""

    default_input_hw = (66, 200)

    def __init__(self, *, fnet: bool = False, input_hw: tuple[int, int] = (66, 200)) -> None:
        super().__init__()
        self.is_fnet = fnet
        self.input_hw = tuple(input_hw)
        chans = [(3, 24, 5, 2), (24, 36, 5, 2), (36, 48, 5, 2), (48, 64, 3, 1), (64, 64, 3, 1)]
        self.convs = nn.ModuleList(nn.Conv2d(i, o, k, stride=s) for i, o, k, s in chans)
        with torch.no_grad():
            n = self._features(torch.zeros(1, 3, *self.input_hw)).numel()
        self.head = _Head(n, (100, 50, 10), fnet=fnet, activation=nn.ELU)

    def _features(self, x: torch.Tensor) -> torch.Tensor:
        for conv in self.convs:
            x = F.elu(conv(x))
        return x

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """uint8 frames -> the trunk's features, the head's input (an FNet scores every
        candidate angle from one pass of the trunk)."""
        return self._features(_normalize(x))

    def forward(self, x: torch.Tensor, angle: torch.Tensor | None = None) -> torch.Tensor:
        return self.head(self.features(x), angle)


class BasicConv2d(nn.Module):
    """torchvision's Inception building block: conv (no bias) + BN(eps=1e-3) + ReLU."""

    def __init__(self, in_channels: int, out_channels: int, **kwargs: Any) -> None:
        super().__init__()
        self.conv = nn.Conv2d(in_channels, out_channels, bias=False, **kwargs)
        self.bn = nn.BatchNorm2d(out_channels, eps=0.001)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(self.bn(self.conv(x)), inplace=True)


class InceptionA(nn.Module):
    """torchvision's ``InceptionA`` (Mixed_5b/5c/5d), same attribute names."""

    def __init__(self, in_channels: int, pool_features: int) -> None:
        super().__init__()
        self.branch1x1 = BasicConv2d(in_channels, 64, kernel_size=1)
        self.branch5x5_1 = BasicConv2d(in_channels, 48, kernel_size=1)
        self.branch5x5_2 = BasicConv2d(48, 64, kernel_size=5, padding=2)
        self.branch3x3dbl_1 = BasicConv2d(in_channels, 64, kernel_size=1)
        self.branch3x3dbl_2 = BasicConv2d(64, 96, kernel_size=3, padding=1)
        self.branch3x3dbl_3 = BasicConv2d(96, 96, kernel_size=3, padding=1)
        self.branch_pool = BasicConv2d(in_channels, pool_features, kernel_size=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b1 = self.branch1x1(x)
        b5 = self.branch5x5_2(self.branch5x5_1(x))
        b3 = self.branch3x3dbl_3(self.branch3x3dbl_2(self.branch3x3dbl_1(x)))
        bp = self.branch_pool(F.avg_pool2d(x, kernel_size=3, stride=1, padding=1))
        return torch.cat([b1, b5, b3, bp], 1)


class InceptionTrunk(nn.Module):
    """Inception v3 up to and including ``Mixed_5d``: (B,3,299,299) -> (B,288,35,35).
    Attribute names equal torchvision's, so its state_dict keys are a subset of
    ``torchvision.models.inception_v3().state_dict()``."""

    out_channels = 288

    def __init__(self) -> None:
        super().__init__()
        self.Conv2d_1a_3x3 = BasicConv2d(3, 32, kernel_size=3, stride=2)
        self.Conv2d_2a_3x3 = BasicConv2d(32, 32, kernel_size=3)
        self.Conv2d_2b_3x3 = BasicConv2d(32, 64, kernel_size=3, padding=1)
        self.maxpool1 = nn.MaxPool2d(kernel_size=3, stride=2)
        self.Conv2d_3b_1x1 = BasicConv2d(64, 80, kernel_size=1)
        self.Conv2d_4a_3x3 = BasicConv2d(80, 192, kernel_size=3)
        self.maxpool2 = nn.MaxPool2d(kernel_size=3, stride=2)
        self.Mixed_5b = InceptionA(192, pool_features=32)
        self.Mixed_5c = InceptionA(256, pool_features=64)
        self.Mixed_5d = InceptionA(288, pool_features=64)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.Conv2d_2b_3x3(self.Conv2d_2a_3x3(self.Conv2d_1a_3x3(x)))
        x = self.Conv2d_4a_3x3(self.Conv2d_3b_1x1(self.maxpool1(x)))
        return self.Mixed_5d(self.Mixed_5c(self.Mixed_5b(self.maxpool2(x))))


class InceptionNet(nn.Module):
    """The paper's PNet / FNet: Inception v3 trunk to Mixed_5d, then FC 100, 300,
    20 (ReLU), FC 1 and tanh.

    pool: None flattens the 288x35x35 trunk output into FC 100 as the paper did
    (35M parameters in that layer); an int average-pools to pool x pool first.
    freeze_trunk: keep the (pretrained) trunk fixed, as the authors' code did by
    default (BatchNorm statistics stay frozen too).
    """

    default_input_hw = (299, 299)

    def __init__(
        self,
        *,
        fnet: bool = False,
        input_hw: tuple[int, int] = (299, 299),
        pool: int | None = None,
        freeze_trunk: bool = False,
    ) -> None:
        super().__init__()
        self.is_fnet = fnet
        self.input_hw = tuple(input_hw)
        self.pool = pool
        self.freeze_trunk = freeze_trunk
        self.trunk = InceptionTrunk()
        with torch.no_grad():
            n = self._features(torch.zeros(1, 3, *self.input_hw)).numel()
        self.head = _Head(n, (100, 300, 20), fnet=fnet, activation=nn.ReLU)
        if freeze_trunk:
            for p in self.trunk.parameters():
                p.requires_grad_(False)

    def train(self, mode: bool = True) -> InceptionNet:
        super().train(mode)
        if self.freeze_trunk:
            self.trunk.eval()
        return self

    def _features(self, x: torch.Tensor) -> torch.Tensor:
        feats = self.trunk(x)
        if self.pool is not None:
            feats = F.adaptive_avg_pool2d(feats, self.pool)
        return feats

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """uint8 frames -> the trunk's features, the head's input."""
        if self.freeze_trunk:
            with torch.no_grad():
                return self._features(_normalize(x))
        return self._features(_normalize(x))

    def forward(self, x: torch.Tensor, angle: torch.Tensor | None = None) -> torch.Tensor:
        return self.head(self.features(x), angle)


NETS: dict[str, type[nn.Module]] = {"pilotnet": PilotNet, "inception": InceptionNet}


@dataclass(frozen=True)
class NetDefaults:
    """Training defaults that depend on the network."""

    lr: float
    """Adam learning rate when a run does not set one."""
    why: str


NET_DEFAULTS: dict[str, NetDefaults] = {
    "pilotnet": NetDefaults(
        1e-3,
        "trained from scratch: the benchmark's sweep picks ~1e-3 (1e-5 barely moves it in the "
        "demo's few hundred steps; 3e-3 made runs diverge or collapse to a constant)",
    ),
    "inception": NetDefaults(1e-5, "the paper's tuned rate, for an ImageNet-pretrained trunk"),
}


def build_net(name: str, *, fnet: bool = False, **kwargs: Any) -> nn.Module:
    """A network by name ('pilotnet', 'inception'); kwargs go to its constructor."""
    try:
        cls = NETS[name]
    except KeyError:
        raise ValueError(f"net {name!r} is not one of {sorted(NETS)}") from None
    return cls(fnet=fnet, **kwargs)


def load_inception_weights(
    net: InceptionNet | InceptionTrunk, weights: str | Path | Mapping[str, torch.Tensor]
) -> None:
    """Load torchvision ``inception_v3`` ImageNet weights (a local state_dict
    file, loaded with ``weights_only=True``, or a mapping) into the trunk.

    Keys beyond Mixed_5d (Mixed_6a..., AuxLogits, fc) are ignored; every trunk
    key must be present with its shape (strict), so a wrong file fails loudly.
    """
    if isinstance(weights, (str, Path)):
        sd = torch.load(weights, map_location="cpu", weights_only=True)
    else:
        sd = dict(weights)
    if "state_dict" in sd and isinstance(sd["state_dict"], Mapping):
        sd = dict(sd["state_dict"])
    trunk = net.trunk if isinstance(net, InceptionNet) else net
    wanted = set(trunk.state_dict())
    # accept keys with or without a leading "module." (DataParallel) or "trunk."
    picked: dict[str, torch.Tensor] = {}
    for k, v in sd.items():
        key = k.removeprefix("module.").removeprefix("trunk.")
        if key in wanted:
            picked[key] = v
    missing = sorted(wanted - set(picked))
    if missing:
        raise ValueError(
            f"weights lack {len(missing)} Inception trunk keys, e.g. {missing[:3]}; "
            "expected a torchvision inception_v3 state_dict"
        )
    trunk.load_state_dict(picked, strict=True)
