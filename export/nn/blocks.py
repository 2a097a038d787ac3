"""Building blocks: YOLOv5-style dense convs, C3, SPPF, and the Slim-neck GSConv family.

All blocks map (B, c1, H, W) -> (B, c2, H', W'); H' = H / s for a stride s.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn


def make_divisible(channels: float, divisor: int = 8) -> int:
    """Round a scaled channel count up to a multiple of ``divisor`` (at least ``divisor``)."""
    return max(divisor, int(-(-channels // divisor) * divisor))


#: BatchNorm epsilon of every ``Conv`` block (YOLOv5's).
BN_EPS = 1e-3


#: Activations a network may use instead of SiLU: name -> module factory.
ACTIVATIONS: dict[str, Callable[[], nn.Module]] = {
    "silu": lambda: nn.SiLU(inplace=True),
    "relu": lambda: nn.ReLU(inplace=True),
    "hardswish": lambda: nn.Hardswish(inplace=True),
}


def replace_silu(module: nn.Module, activation: str) -> None:
    """Swap every nn.SiLU inside ``module`` for ``activation`` (a key of ACTIVATIONS), in place.

    Other activations (the ReLU6 of a pretrained EfficientNet-Lite, YOLO6D's LeakyReLU)
    stay as they are.
    """
    for name, child in module.named_children():
        if isinstance(child, nn.SiLU):
            setattr(module, name, ACTIVATIONS[activation]())
        else:
            replace_silu(child, activation)


class Conv(nn.Module):
    """Conv2d (no bias) -> BatchNorm -> activation (SiLU by default, None for linear)."""

    def __init__(
        self,
        c1: int,
        c2: int,
        k: int = 1,
        s: int = 1,
        p: int | None = None,
        g: int = 1,
        act: nn.Module | None | bool = True,
    ) -> None:
        super().__init__()
        self.conv = nn.Conv2d(c1, c2, k, s, k // 2 if p is None else p, groups=g, bias=False)
        self.bn = nn.BatchNorm2d(c2, eps=BN_EPS, momentum=0.03)
        if act is True:
            act = nn.SiLU(inplace=True)
        self.act = act if isinstance(act, nn.Module) else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(self.bn(self.conv(x)))


class Bottleneck(nn.Module):
    """1x1 conv -> 3x3 conv, with a residual when shapes allow."""

    def __init__(self, c1: int, c2: int, shortcut: bool = True, e: float = 1.0) -> None:
        super().__init__()
        hidden = int(c2 * e)
        self.cv1 = Conv(c1, hidden, 1)
        self.cv2 = Conv(hidden, c2, 3)
        self.add = shortcut and c1 == c2

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.cv2(self.cv1(x))
        return x + y if self.add else y


class C3(nn.Module):
    """CSP block with 3 convs: two 1x1 branches, n bottlenecks on one, concat, 1x1 fuse."""

    def __init__(self, c1: int, c2: int, n: int = 1, shortcut: bool = True) -> None:
        super().__init__()
        hidden = c2 // 2
        self.cv1 = Conv(c1, hidden, 1)
        self.cv2 = Conv(c1, hidden, 1)
        self.m = nn.Sequential(*(Bottleneck(hidden, hidden, shortcut) for _ in range(n)))
        self.cv3 = Conv(2 * hidden, c2, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.cv3(torch.cat([self.m(self.cv1(x)), self.cv2(x)], dim=1))


class SPPF(nn.Module):
    """Spatial pyramid pooling (fast): three chained k x k max-pools, concat, 1x1 fuse."""

    def __init__(self, c1: int, c2: int, k: int = 5) -> None:
        super().__init__()
        hidden = c1 // 2
        self.cv1 = Conv(c1, hidden, 1)
        self.cv2 = Conv(hidden * 4, c2, 1)
        self.pool = nn.MaxPool2d(k, 1, k // 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.cv1(x)
        p1 = self.pool(x)
        p2 = self.pool(p1)
        return self.cv2(torch.cat([x, p1, p2, self.pool(p2)], dim=1))


def channel_shuffle(x: torch.Tensor) -> torch.Tensor:
    """(B, C, H, W) -> (B, C, H, W) with channels interleaved: 0, C/2, 1, C/2 + 1, ...

    Written as reshape / transpose / reshape (ONNX Reshape-Transpose-Reshape), not as a
    constant-index Gather: OpenVINO 2026.5's CPU plugin computes a channel-permuting Gather
    between convolutions with the inverse permutation (docs/openvino.md), while this form
    computes the same in onnxruntime and OpenVINO (within 5% of the Gather's speed in
    onnxruntime, benchmarks/results/shuffle_encoding_speed.md).
    """
    _, channels, height, width = x.shape
    grouped = x.view(-1, 2, channels // 2, height, width).transpose(1, 2)
    return grouped.reshape(-1, channels, height, width)


class GSConv(nn.Module):
    """GSConv: dense k x k conv to c2/2, depthwise 5x5 on that, concat, channel shuffle."""

    def __init__(self, c1: int, c2: int, k: int = 1, s: int = 1, act: bool = True) -> None:
        super().__init__()
        half = c2 // 2
        self.cv1 = Conv(c1, half, k, s, act=act)
        self.cv2 = Conv(half, half, 5, 1, g=half, act=act)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x1 = self.cv1(x)
        return channel_shuffle(torch.cat([x1, self.cv2(x1)], dim=1))


class GSBottleneck(nn.Module):
    """GSConv(k=1) -> GSConv(k=3, linear), plus a 1x1 conv+BN shortcut."""

    def __init__(self, c1: int, c2: int, e: float = 0.5) -> None:
        super().__init__()
        hidden = make_divisible(c2 * e, 2)
        self.conv = nn.Sequential(GSConv(c1, hidden, 1), GSConv(hidden, c2, 3, act=False))
        self.shortcut = Conv(c1, c2, 1, act=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(x) + self.shortcut(x)


class VoVGSCSP(nn.Module):
    """One-shot-aggregation CSP of GSBottlenecks: x->1x1->n GSBottlenecks; x->1x1; concat; 1x1."""

    def __init__(self, c1: int, c2: int, n: int = 1) -> None:
        super().__init__()
        hidden = c2 // 2
        self.cv1 = Conv(c1, hidden, 1)
        self.cv2 = Conv(c1, hidden, 1)
        self.m = nn.Sequential(*(GSBottleneck(hidden, hidden, e=1.0) for _ in range(n)))
        self.cv3 = Conv(2 * hidden, c2, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.cv3(torch.cat([self.m(self.cv1(x)), self.cv2(x)], dim=1))


class WeightedFusion(nn.Module):
    """BiFPN fast normalised fusion: sum_i relu(w_i) x_i / (eps + sum_j relu(w_j))."""

    def __init__(self, n_inputs: int, eps: float = 1e-4) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.ones(n_inputs))
        self.eps = eps

    def forward(self, inputs: list[torch.Tensor]) -> torch.Tensor:
        w = torch.relu(self.weight)
        w = w / (w.sum() + self.eps)
        out = inputs[0] * w[0]
        for i in range(1, len(inputs)):
            out = out + inputs[i] * w[i]
        return out


class SpaceToDepth(nn.Module):
    """YOLOv2 passthrough 'reorg': (B, C, H, W) -> (B, 4C, H/2, W/2)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, c, h, w = x.shape
        x = x.reshape(b, c, h // 2, 2, w // 2, 2).permute(0, 3, 5, 1, 2, 4)
        return x.reshape(b, 4 * c, h // 2, w // 2)
