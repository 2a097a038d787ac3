"""DenseNet with multi-head self-attention: SMO-6DPose's backbone (paper 003), from scratch.

Stem (two 3x3 stride-2 convs) -> dense block 1 (stride 4) -> transition -> block 2
(stride 8, P3) -> transition -> block 3 (stride 16, P4) -> transition -> MHSA -> block 4
(stride 32, P5). Every dense layer is BN-SiLU conv 1x1 (4 g) -> 3x3 (g) whose output is
concatenated to its input (growth g); transitions halve the channels (to a multiple of
8, so that attention heads divide them) and average-pool.
The paper embeds MHSA between blocks 3 and 4; here it runs after the last transition, on
the stride-32 map, where the number of positions (300 at 640 x 480) keeps attention cheap
on a CPU. Each output passes a 1x1 conv to the neck's channels of the size.
"""

from __future__ import annotations

import torch
from torch import nn

from .blocks import Conv, make_divisible

#: Dense layers per block of DenseNet-121, scaled by the size's depth multiplier.
BLOCK_LAYERS = (6, 12, 24, 16)


class SelfAttention2d(nn.Module):
    """Multi-head self-attention over the positions of a map, added to it: (B, C, H, W).

    Queries, keys and values are 1x1 convs of the group-normalised map; each of ``heads``
    heads attends with C / heads channels (scaled dot product, softmax over positions).
    Written with matmuls so that it exports to plain ONNX operators.
    """

    def __init__(self, channels: int, heads: int) -> None:
        super().__init__()
        if channels % heads:
            raise ValueError(f"{heads} attention heads do not divide {channels} channels")
        self.heads = heads
        self.norm = nn.GroupNorm(1, channels)
        self.qkv = nn.Conv2d(channels, 3 * channels, 1)
        self.out = nn.Conv2d(channels, channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, c, h, w = x.shape
        d = c // self.heads
        qkv = self.qkv(self.norm(x)).reshape(b, 3, self.heads, d, h * w)
        q, k, v = qkv[:, 0], qkv[:, 1], qkv[:, 2]  # (B, heads, d, HW)
        weights = torch.softmax(q.transpose(2, 3) @ k * d**-0.5, dim=-1)  # (B, heads, HW, HW)
        attended = (v @ weights.transpose(2, 3)).reshape(b, c, h, w)
        return x + self.out(attended)


class DenseBlock(nn.Module):
    """``layers`` dense layers of growth ``growth``: C -> C + layers * growth channels."""

    def __init__(self, channels: int, layers: int, growth: int) -> None:
        super().__init__()
        self.layers = nn.ModuleList(
            nn.Sequential(Conv(channels + i * growth, 4 * growth, 1), Conv(4 * growth, growth, 3))
            for i in range(layers)
        )
        self.channels = channels + layers * growth

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for layer in self.layers:
            x = torch.cat([x, layer(x)], dim=1)
        return x


class Transition(nn.Module):
    """1x1 conv to about half the channels (a multiple of 8), then 2x2 average pooling."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.channels = make_divisible(channels / 2)
        self.conv = Conv(channels, self.channels, 1)
        self.pool = nn.AvgPool2d(2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.pool(self.conv(x))


class DenseNetBackbone(nn.Module):
    """DenseNet-121-like backbone at a width / depth multiplier; outputs P3, P4, P5.

    Args:
        width: multiplies the growth rate (32 in DenseNet-121).
        depth: multiplies the layers per block.
        channels: output channels of P3, P4, P5 (the neck's).
        heads: attention heads of the MHSA before block 4.
    """

    strides = (8, 16, 32)

    def __init__(
        self, width: float, depth: float, channels: tuple[int, int, int], heads: int = 4
    ) -> None:
        super().__init__()
        growth = make_divisible(32 * width, 4)
        layers = [max(1, round(n * depth)) for n in BLOCK_LAYERS]
        c = 2 * growth
        self.stem = nn.Sequential(Conv(3, c, 3, 2), Conv(c, c, 3, 2))
        stages, widths = [], []
        for i, n in enumerate(layers):
            parts: list[nn.Module] = []
            if i > 0:
                parts.append(Transition(c))
                c = parts[-1].channels
            if i == len(layers) - 1:
                parts.append(SelfAttention2d(c, heads))
            block = DenseBlock(c, n, growth)
            stages.append(nn.Sequential(*parts, block))
            c = block.channels
            widths.append(c)
        self.stages = nn.ModuleList(stages)
        self.project = nn.ModuleList(
            Conv(c1, c2, 1) for c1, c2 in zip(widths[1:], channels, strict=True)
        )
        self.channels = channels

    def forward(self, images: torch.Tensor) -> list[torch.Tensor]:
        x, maps = self.stem(images), []
        for stage in self.stages:
            x = stage(x)
            maps.append(x)
        return [p(m) for p, m in zip(self.project, maps[1:], strict=True)]
