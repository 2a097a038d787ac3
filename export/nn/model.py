"""BiSlim-6D and its ablation variants: backbone + neck + keypoint heads -> ``raw``.

Every variant ends in the same head and emits the runtime contract's ``raw`` tensor
(B, N, 19 + C): predictors ordered by scale, grid row, grid column, anchor
(``bislim6d.runtime.contract``).

Variants (``NETWORKS``):
    bislim     CSPDarknet + BiSlim-neck (BiFPN from GSConv / VoVGSCSP), strides 8/16/32
    csp-bifpn  CSPDarknet + BiFPN with dense convs and C3
    csp-pan    CSPDarknet + YOLOv5 PAN
    mfpn       CSPDarknet + BiFPN with vertical residuals (MFPN-6D)
    yolo6d     Darknet-19 with passthrough, one stride-32 head (YOLO6D)
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from bislim6d.runtime.contract import NUM_BOX_CHANNELS

from .backbones import CSPDarknet, Darknet19, scaled_depth
from .blocks import Conv
from .efficientnet import BACKBONE_VARIANTS, EfficientNetLite, neck_channels
from .necks import BiFPNNeck, PANNeck

#: size name -> (width multiplier, depth multiplier), YOLOv5 conventions.
SIZES: dict[str, tuple[float, float]] = {"n": (0.25, 0.33), "s": (0.5, 0.33), "m": (0.75, 0.67)}
NETWORKS = ("bislim", "csp-bifpn", "csp-pan", "mfpn", "yolo6d")
#: Backbones of the CSPDarknet-neck networks: CSPDarknet (from scratch) or a pretrained one.
BACKBONES = ("cspdarknet", *BACKBONE_VARIANTS)

#: Prior probability of an object in a predictor, for the confidence/class bias init.
_PRIOR = 0.01


@dataclass(frozen=True)
class NetworkConfig:
    """What to build.

    Attributes:
        network: one of NETWORKS.
        size: one of SIZES (for yolo6d the width multiplier only; ``m`` is the original).
        num_classes: C.
        num_anchors: A predictors per cell (1 = anchor-free).
    """

    network: str = "bislim"
    size: str = "n"
    num_classes: int = 1
    num_anchors: int = 1
    backbone: str = "cspdarknet"

    def __post_init__(self) -> None:
        if self.network not in NETWORKS:
            raise ValueError(f"unknown network {self.network!r}; choose from {NETWORKS}")
        if self.size not in SIZES:
            raise ValueError(f"unknown size {self.size!r}; choose from {tuple(SIZES)}")
        if self.backbone not in BACKBONES:
            raise ValueError(f"unknown backbone {self.backbone!r}; choose from {BACKBONES}")
        if self.network == "yolo6d" and self.backbone != "cspdarknet":
            raise ValueError("yolo6d has its own backbone (Darknet-19): leave backbone unset")


class PoseHead(nn.Module):
    """One 1x1 conv per level to A * (19 + C) channels, flattened and concatenated."""

    def __init__(self, channels: tuple[int, ...], num_classes: int, num_anchors: int) -> None:
        super().__init__()
        self.num_outputs = NUM_BOX_CHANNELS + num_classes
        self.num_anchors = num_anchors
        self.convs = nn.ModuleList(
            nn.Conv2d(c, num_anchors * self.num_outputs, 1) for c in channels
        )
        self._init_biases()

    def _init_biases(self) -> None:
        prior_logit = float(torch.log(torch.tensor(_PRIOR / (1 - _PRIOR))))
        for conv in self.convs:
            bias = conv.bias.detach().view(self.num_anchors, self.num_outputs)
            bias.zero_()
            bias[:, NUM_BOX_CHANNELS - 1 :] = prior_logit  # confidence and classes

    def forward(self, feats: list[torch.Tensor]) -> torch.Tensor:
        outputs = []
        for conv, x in zip(self.convs, feats, strict=True):
            y = conv(x)
            b, _, h, w = y.shape
            y = y.reshape(b, self.num_anchors, self.num_outputs, h, w).permute(0, 3, 4, 1, 2)
            outputs.append(y.reshape(b, h * w * self.num_anchors, self.num_outputs))
        return torch.cat(outputs, dim=1)


class PoseNet(nn.Module):
    """Backbone -> neck -> head. forward(images (B, 3, H, W) in [0, 1]) -> raw (B, N, 19 + C)."""

    def __init__(self, config: NetworkConfig) -> None:
        super().__init__()
        self.config = config
        width, depth = SIZES[config.size]
        if config.network == "yolo6d":
            self.backbone: nn.Module = Darknet19(width=width / SIZES["m"][0])
            self.neck: nn.Module = nn.Identity()
        elif config.backbone == "cspdarknet":
            self.backbone = CSPDarknet(width, depth)
            self.neck = _make_neck(config.network, self.backbone.channels, scaled_depth(3, depth))
        else:
            self.backbone = ProjectedBackbone(
                EfficientNetLite(config.backbone), neck_channels(width)
            )
            self.neck = _make_neck(config.network, self.backbone.channels, scaled_depth(3, depth))
        self.strides: tuple[int, ...] = self.backbone.strides
        self.head = PoseHead(self.backbone.channels, config.num_classes, config.num_anchors)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.head(self.neck(self.backbone(images)))


class ProjectedBackbone(nn.Module):
    """A pretrained backbone whose maps pass 1x1 Conv-BN-SiLU to the neck's channels.

    The neck and heads then have the same widths as with CSPDarknet of the same size.
    """

    def __init__(self, body: EfficientNetLite, channels: tuple[int, int, int]) -> None:
        super().__init__()
        self.body = body
        self.project = nn.ModuleList(
            Conv(c1, c2, 1) for c1, c2 in zip(body.channels, channels, strict=True)
        )
        self.channels, self.strides = channels, body.strides

    def forward(self, images: torch.Tensor) -> list[torch.Tensor]:
        return [p(x) for p, x in zip(self.project, self.body(images), strict=True)]


def _make_neck(network: str, channels: tuple[int, int, int], depth: int) -> nn.Module:
    if network == "csp-pan":
        return PANNeck(channels, depth)
    return BiFPNNeck(channels, depth, slim=network == "bislim", vertical=network == "mfpn")


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
