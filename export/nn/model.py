"""BiSlim-6D and its ablation variants: backbone + neck + keypoint heads -> ``raw``.

Every variant ends in the same head and emits the runtime contract's ``raw`` tensor
(B, N, 19 + C), or (B, N, 19 + C + 7) with the direct pose channels
(``bislim6d.runtime.direct``): predictors ordered by scale, grid row, grid column, anchor
(``bislim6d.runtime.contract``).

Variants (``NETWORKS``):
    bislim     CSPDarknet + BiSlim-neck (BiFPN from GSConv / VoVGSCSP), strides 8/16/32
    csp-bifpn  CSPDarknet + BiFPN with dense convs and C3
    csp-pan    CSPDarknet + YOLOv5 PAN
    mfpn       CSPDarknet + BiFPN with vertical residuals (MFPN-6D)
    yolo6d     Darknet-19 with passthrough, one stride-32 head (YOLO6D)
    magiccube  backbone + BiFPN with dense convs + task subnetworks with direct pose
               channels, and MagicCubeNet's training loss (MagicCubePose; ``subnets.py``)
    smo        DenseNet with MHSA (``densenet.py``) + BiFPN with dense convs + SMO-6DPose's
               subnetworks (MHSA and iterative refinement; ``subnets.py``)

The CSPDarknet-neck networks may take a pretrained EfficientNet-Lite backbone instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from bislim6d.runtime.contract import NUM_BOX_CHANNELS
from bislim6d.runtime.direct import NUM_DIRECT_CHANNELS

from .backbones import CSPDarknet, Darknet19, scaled_depth
from .blocks import ACTIVATIONS, Conv, replace_silu
from .densenet import DenseNetBackbone
from .efficientnet import BACKBONE_VARIANTS, EfficientNetLite, neck_channels
from .necks import BiFPNNeck, PANNeck
from .subnets import DIRECT_BIAS, PRIOR_LOGIT, MagicCubeNet, SmoHead, SubnetHead

#: size name -> (width multiplier, depth multiplier), YOLOv5 conventions.
SIZES: dict[str, tuple[float, float]] = {"n": (0.25, 0.33), "s": (0.5, 0.33), "m": (0.75, 0.67)}
NETWORKS = ("bislim", "csp-bifpn", "csp-pan", "mfpn", "yolo6d", "magiccube", "smo")
#: Networks whose heads always carry the direct pose channels (one predictor per cell).
DIRECT_NETWORKS = ("magiccube", "smo")
#: Backbones of the CSPDarknet-neck networks: CSPDarknet (from scratch) or a pretrained one.
BACKBONES = ("cspdarknet", "densenet", *BACKBONE_VARIANTS)
#: The backbone of a network when none is asked for (the others: cspdarknet).
DEFAULT_BACKBONES = {"smo": "densenet"}


@dataclass(frozen=True)
class NetworkConfig:
    """What to build.

    Attributes:
        network: one of NETWORKS.
        size: one of SIZES (for yolo6d the width multiplier only; ``m`` is the original).
        num_classes: C.
        num_anchors: A predictors per cell (1 = anchor-free).
        backbone: one of BACKBONES; None for the network's default (``DEFAULT_BACKBONES``).
        direct: add the direct pose channels (rotation and depth) to every predictor
            (always there for the DIRECT_NETWORKS).
        activation: one of ``blocks.ACTIVATIONS``, used wherever the network has SiLU
            (a pretrained backbone keeps its own ReLU6). relu is the one onnxruntime
            folds into a quantised conv (benchmarks/results/backends.md).
    """

    network: str = "bislim"
    size: str = "n"
    num_classes: int = 1
    num_anchors: int = 1
    backbone: str | None = None
    direct: bool = False
    activation: str = "silu"

    @property
    def num_direct(self) -> int:
        """D, the direct pose channels per predictor (0 or 7)."""
        return NUM_DIRECT_CHANNELS if self.direct or self.network in DIRECT_NETWORKS else 0

    def __post_init__(self) -> None:
        if self.network not in NETWORKS:
            raise ValueError(f"unknown network {self.network!r}; choose from {NETWORKS}")
        if self.backbone is None:
            object.__setattr__(self, "backbone", DEFAULT_BACKBONES.get(self.network, "cspdarknet"))
        if self.size not in SIZES:
            raise ValueError(f"unknown size {self.size!r}; choose from {tuple(SIZES)}")
        if self.backbone not in BACKBONES:
            raise ValueError(f"unknown backbone {self.backbone!r}; choose from {BACKBONES}")
        if self.network == "yolo6d" and self.backbone != "cspdarknet":
            raise ValueError("yolo6d has its own backbone (Darknet-19): leave backbone unset")
        if self.activation not in ACTIVATIONS:
            raise ValueError(
                f"unknown activation {self.activation!r}; choose from {tuple(ACTIVATIONS)}"
            )
        if self.network == "yolo6d" and self.activation != "silu":
            raise ValueError("yolo6d keeps Darknet-19's LeakyReLU: leave activation unset")
        if self.network in DIRECT_NETWORKS and self.num_anchors != 1:
            raise ValueError(f"{self.network} is anchor-free: leave anchors unset")


class PoseHead(nn.Module):
    """One 1x1 conv per level to A * (19 + C + D) channels, flattened and concatenated."""

    def __init__(
        self, channels: tuple[int, ...], num_classes: int, num_anchors: int, num_direct: int = 0
    ) -> None:
        super().__init__()
        self.num_outputs = NUM_BOX_CHANNELS + num_classes + num_direct
        self.num_direct = num_direct
        self.num_anchors = num_anchors
        self.convs = nn.ModuleList(
            nn.Conv2d(c, num_anchors * self.num_outputs, 1) for c in channels
        )
        self._init_biases()

    def _init_biases(self) -> None:
        for conv in self.convs:
            bias = conv.bias.detach().view(self.num_anchors, self.num_outputs)
            bias.zero_()
            classes_end = self.num_outputs - self.num_direct
            bias[:, NUM_BOX_CHANNELS - 1 : classes_end] = PRIOR_LOGIT  # confidence, classes
            if self.num_direct:
                bias[:, classes_end:] = torch.tensor(DIRECT_BIAS)

    def widened(self, value: torch.Tensor, own: torch.Tensor) -> torch.Tensor:
        """A head conv tensor of a network without direct channels, made to fit this head.

        ``value`` has A * (19 + C) output rows (weight or bias of one level's conv);
        each anchor's rows are followed by the D direct rows of ``own``, this head's tensor.
        Any other tensor (one that fits already, or does not fit at all) is returned as
        it is.
        """
        A, outputs, kept = self.num_anchors, self.num_outputs, self.num_outputs - self.num_direct
        if value.shape[1:] != own.shape[1:] or value.shape[0] != A * kept or kept == outputs:
            return value
        out = own.detach().clone().reshape(A, outputs, *own.shape[1:])
        out[:, :kept] = value.reshape(A, kept, *value.shape[1:])
        return out.reshape(own.shape)

    def forward(self, feats: list[torch.Tensor]) -> torch.Tensor:
        outputs = []
        for conv, x in zip(self.convs, feats, strict=True):
            y = conv(x)
            b, _, h, w = y.shape
            y = y.reshape(b, self.num_anchors, self.num_outputs, h, w).permute(0, 3, 4, 1, 2)
            outputs.append(y.reshape(b, h * w * self.num_anchors, self.num_outputs))
        return torch.cat(outputs, dim=1)


class PoseNet(nn.Module):
    """Backbone -> neck -> head: images (B, 3, H, W) in [0, 1] -> raw (B, N, 19 + C + D)."""

    def __init__(self, config: NetworkConfig) -> None:
        super().__init__()
        self.config = config
        width, depth = SIZES[config.size]
        if config.network == "yolo6d":
            self.backbone: nn.Module = Darknet19(width=width / SIZES["m"][0])
            self.neck: nn.Module = nn.Identity()
        elif config.backbone == "densenet":
            self.backbone = DenseNetBackbone(width, depth, neck_channels(width))
            self.neck = _make_neck(config.network, self.backbone.channels, scaled_depth(3, depth))
        elif config.backbone == "cspdarknet":
            self.backbone = CSPDarknet(width, depth)
            self.neck = _make_neck(config.network, self.backbone.channels, scaled_depth(3, depth))
        else:
            self.backbone = ProjectedBackbone(
                EfficientNetLite(config.backbone), neck_channels(width)
            )
            self.neck = _make_neck(config.network, self.backbone.channels, scaled_depth(3, depth))
        self.strides: tuple[int, ...] = self.backbone.strides
        channels = self.backbone.channels
        self.magic_cube: MagicCubeNet | None = None
        if config.network == "magiccube":
            self.head: nn.Module = SubnetHead(channels, config.num_classes, width=channels[0])
            self.magic_cube = MagicCubeNet(channels[1])
        elif config.network == "smo":
            self.head = SmoHead(channels, config.num_classes, width=channels[0])
        else:
            self.head = PoseHead(
                channels, config.num_classes, config.num_anchors, config.num_direct
            )
        if config.activation != "silu":
            replace_silu(self, config.activation)

    def forward(
        self, images: torch.Tensor, auxiliary: bool = False
    ) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        """raw; with ``auxiliary`` (training), (raw, MagicCubeNet's L_M: 0 without it)."""
        feats = self.backbone(images)
        if not auxiliary:
            return self.head(self.neck(feats))
        if self.magic_cube is None:
            raw = self.head(self.neck(feats))
            return raw, raw.new_zeros(())
        outputs, cube = self.neck(feats, sub_top=True)
        return self.head(outputs), self.magic_cube(*cube)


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
    """csp-pan: PAN; the others: BiFPN (slim for bislim, with vertical residuals for mfpn,
    dense convs for csp-bifpn and magiccube)."""
    if network == "csp-pan":
        return PANNeck(channels, depth)
    return BiFPNNeck(channels, depth, slim=network == "bislim", vertical=network == "mfpn")


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
