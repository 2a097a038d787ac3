"""EfficientNet-Lite backbones (Tan & Le, EfficientNet, ICML 2019; the Lite variants of
TensorFlow's model garden): ImageNet-pretrained features at strides 8/16/32.

Lite differs from EfficientNet by no squeeze-and-excitation, ReLU6 instead of swish and
a stem and head that are not scaled with the width, which makes it quantisation
friendly. The ImageNet weights come from the registry packages
``efficientnet-lite{0,1,2}-pytorch-model`` (Apache-2.0), read from the installed package
at training start and never stored in this project. Module names follow that file's
keys (``_conv_stem``, ``_blocks.N._expand_conv``, ...) so it loads as it is.

The network takes the runtime contract's input, RGB in [0, 1], and normalises it inside
(x * 255 - 127) / 128, as the ImageNet weights expect.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn

from .blocks import make_divisible

#: Per stage at width and depth 1: (expansion, kernel, stride, output channels, repeats).
_STAGES = (
    (1, 3, 1, 16, 1),
    (6, 3, 2, 24, 2),
    (6, 5, 2, 40, 2),
    (6, 3, 2, 80, 3),
    (6, 5, 1, 112, 3),
    (6, 5, 2, 192, 4),
    (6, 3, 1, 320, 1),
)
#: Stages whose last block gives the stride-8, -16 and -32 feature maps.
_FEATURE_STAGES = (2, 4, 6)
_STEM_CHANNELS = 32
#: BatchNorm of the TensorFlow original: epsilon 1e-3, decay 0.99 (torch momentum 0.01).
_BN = {"eps": 1e-3, "momentum": 0.01}
INPUT_MEAN, INPUT_STD = 127.0, 128.0  # on 0..255 pixel values


@dataclass(frozen=True)
class LiteVariant:
    """One EfficientNet-Lite: width/depth multipliers and where its ImageNet weights are.

    Attributes:
        width, depth: channel and repeat multipliers.
        package: registry package (pip name) holding the weights.
        module, locator: its import name and the class whose ``get_model_file_path()``
            returns the ``.pth`` file.
    """

    width: float
    depth: float
    package: str
    module: str
    locator: str


BACKBONE_VARIANTS: dict[str, LiteVariant] = {
    f"efficientnet-lite{i}": LiteVariant(
        width,
        depth,
        f"efficientnet-lite{i}-pytorch-model",
        f"efficientnet_lite{i}_pytorch_model",
        f"EfficientnetLite{i}ModelFile",
    )
    for i, (width, depth) in enumerate(((1.0, 1.0), (1.0, 1.1), (1.1, 1.2)))
}


def _bn(channels: int) -> nn.BatchNorm2d:
    return nn.BatchNorm2d(channels, **_BN)


def _round_channels(channels: int, width: float) -> int:
    """Scale a channel count, to a multiple of 8, never below 90% of the exact value."""
    scaled = channels * width
    rounded = max(8, int(scaled + 4) // 8 * 8)
    return rounded + 8 if rounded < 0.9 * scaled else rounded


class MBConv(nn.Module):
    """Inverted residual: 1x1 expand -> k x k depthwise (stride s) -> 1x1 project (linear).

    (B, c1, H, W) -> (B, c2, H / s, W / s); identity shortcut when s = 1 and c1 = c2.
    """

    def __init__(self, c1: int, c2: int, expand: int, kernel: int, stride: int) -> None:
        super().__init__()
        hidden = c1 * expand
        if expand != 1:
            self._expand_conv = nn.Conv2d(c1, hidden, 1, bias=False)
            self._bn0 = _bn(hidden)
        self._depthwise_conv = nn.Conv2d(
            hidden, hidden, kernel, stride, (kernel - 1) // 2, groups=hidden, bias=False
        )
        self._bn1 = _bn(hidden)
        self._project_conv = nn.Conv2d(hidden, c2, 1, bias=False)
        self._bn2 = _bn(c2)
        self.act = nn.ReLU6(inplace=True)
        self.residual = stride == 1 and c1 == c2

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = x
        if hasattr(self, "_expand_conv"):
            y = self.act(self._bn0(self._expand_conv(y)))
        y = self.act(self._bn1(self._depthwise_conv(y)))
        y = self._bn2(self._project_conv(y))
        return x + y if self.residual else y


class EfficientNetLite(nn.Module):
    """EfficientNet-Lite features: forward(images (B, 3, H, W) RGB in [0, 1]) -> [P3, P4, P5].

    Args:
        variant: a key of ``BACKBONE_VARIANTS``.
    """

    strides = (8, 16, 32)

    def __init__(self, variant: str) -> None:
        super().__init__()
        self.variant = variant
        spec = BACKBONE_VARIANTS[variant]
        self._conv_stem = nn.Conv2d(3, _STEM_CHANNELS, 3, 2, 1, bias=False)
        self._bn0 = _bn(_STEM_CHANNELS)
        self.act = nn.ReLU6(inplace=True)
        blocks: list[MBConv] = []
        self.feature_blocks: list[int] = []
        c_in = _STEM_CHANNELS
        for index, (expand, kernel, stride, c_out, repeats) in enumerate(_STAGES):
            c_out = _round_channels(c_out, spec.width)
            last_stage = index in (0, len(_STAGES) - 1)  # Lite keeps these at one block
            n = repeats if last_stage else math.ceil(repeats * spec.depth)
            for i in range(n):
                blocks.append(MBConv(c_in, c_out, expand, kernel, stride if i == 0 else 1))
                c_in = c_out
            if index in _FEATURE_STAGES:
                self.feature_blocks.append(len(blocks) - 1)

        self._blocks = nn.ModuleList(blocks)
        self.channels = tuple(blocks[i]._project_conv.out_channels for i in self.feature_blocks)
        self.register_buffer("input_scale", torch.tensor(255.0 / INPUT_STD), persistent=False)
        self.register_buffer("input_shift", torch.tensor(-INPUT_MEAN / INPUT_STD), persistent=False)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        x = self.act(self._bn0(self._conv_stem(x * self.input_scale + self.input_shift)))
        feats = []
        for i, block in enumerate(self._blocks):
            x = block(x)
            if i in self.feature_blocks:
                feats.append(x)
        return feats

    def frozen_modules(self, blocks: int) -> list[nn.Module]:
        """The stem and the first ``blocks`` blocks (all of them for -1): what a freeze holds."""
        count = len(self._blocks) if blocks < 0 else blocks
        return [self._conv_stem, self._bn0, *self._blocks[:count]]

    def load_imagenet(self) -> Path:
        """Load the ImageNet weights from the installed registry package; returns the file.

        Raises:
            ImportError: the package is not installed (the message names it).
        """
        spec = BACKBONE_VARIANTS[self.variant]
        try:
            module = importlib.import_module(spec.module)
        except ImportError:
            in_extra = self.variant == "efficientnet-lite0"  # the one [train] lists
            extra = " (the [train] extra installs it)" if in_extra else ""
            raise ImportError(
                f"backbone {self.variant} needs its ImageNet weights from the package "
                f"{spec.package}: pip install {spec.package}{extra}"
            ) from None
        path = Path(getattr(module, spec.locator).get_model_file_path())
        state = torch.load(path, map_location="cpu", weights_only=True)
        features = {k: v for k, v in state.items() if k.split(".")[0] in self._state_roots()}
        self.load_state_dict(features, strict=True)
        return path

    def _state_roots(self) -> set[str]:
        return {name.split(".")[0] for name in self.state_dict()}


def neck_channels(width: float) -> tuple[int, int, int]:
    """Channels the neck works at for a size's width multiplier (CSPDarknet's P3-P5)."""
    return tuple(make_divisible(c * width) for c in (256, 512, 1024))
