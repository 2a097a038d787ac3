"""Backbones: CSPDarknet (YOLOv5 v6 style) and Darknet-19 (YOLOv2 / YOLO6D).

Each backbone returns its feature maps finest first and exposes ``channels`` (per map)
and ``strides``.
"""

from __future__ import annotations

import torch
from torch import nn

from .blocks import C3, SPPF, Conv, SpaceToDepth, make_divisible


def scaled_depth(n: int, depth: float) -> int:
    """Number of repeated blocks for a depth multiplier (at least 1)."""
    return max(round(n * depth), 1)


class CSPDarknet(nn.Module):
    """CSPDarknet: 6x6/2 stem, four conv/2 + C3 stages, SPPF. Outputs P3, P4, P5.

    Args:
        width: channel multiplier (n 0.25, s 0.5, m 0.75).
        depth: C3 repeat multiplier (n/s 0.33, m 0.67).
    """

    strides = (8, 16, 32)

    def __init__(self, width: float, depth: float) -> None:
        super().__init__()
        c = [make_divisible(v * width) for v in (64, 128, 256, 512, 1024)]
        self.stem = Conv(3, c[0], 6, 2, 2)
        self.stage2 = nn.Sequential(Conv(c[0], c[1], 3, 2), C3(c[1], c[1], scaled_depth(3, depth)))
        self.stage3 = nn.Sequential(Conv(c[1], c[2], 3, 2), C3(c[2], c[2], scaled_depth(6, depth)))
        self.stage4 = nn.Sequential(Conv(c[2], c[3], 3, 2), C3(c[3], c[3], scaled_depth(9, depth)))
        self.stage5 = nn.Sequential(
            Conv(c[3], c[4], 3, 2), C3(c[4], c[4], scaled_depth(3, depth)), SPPF(c[4], c[4])
        )
        self.channels = (c[2], c[3], c[4])

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        p3 = self.stage3(self.stage2(self.stem(x)))
        p4 = self.stage4(p3)
        return [p3, p4, self.stage5(p4)]


def _leaky(c1: int, c2: int, k: int) -> Conv:
    return Conv(c1, c2, k, act=nn.LeakyReLU(0.1, inplace=True))


class Darknet19(nn.Module):
    """Darknet-19 with the YOLOv2 passthrough layer, as used by YOLO6D. One stride-32 output.

    Args:
        width: channel multiplier (1.0 is the original network).
    """

    strides = (32,)

    def __init__(self, width: float = 1.0) -> None:
        super().__init__()
        c = [make_divisible(v * width) for v in (32, 64, 128, 256, 512, 1024)]

        def stage(c_in: int, c_out: int, n_pairs: int) -> list[nn.Module]:
            layers: list[nn.Module] = [_leaky(c_in, c_out, 3)]
            for _ in range(n_pairs):
                layers += [_leaky(c_out, c_out // 2, 1), _leaky(c_out // 2, c_out, 3)]
            return layers

        pool = nn.MaxPool2d(2, 2)
        self.to_stride16 = nn.Sequential(
            _leaky(3, c[0], 3),
            pool,
            _leaky(c[0], c[1], 3),
            pool,
            *stage(c[1], c[2], 1),
            pool,
            *stage(c[2], c[3], 1),
            pool,
            *stage(c[3], c[4], 2),
        )
        self.to_stride32 = nn.Sequential(
            nn.MaxPool2d(2, 2), *stage(c[4], c[5], 2), _leaky(c[5], c[5], 3), _leaky(c[5], c[5], 3)
        )
        self.passthrough = nn.Sequential(_leaky(c[4], c[1], 1), SpaceToDepth())
        self.fuse = _leaky(c[5] + 4 * c[1], c[5], 3)
        self.channels = (c[5],)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        p4 = self.to_stride16(x)
        p5 = self.to_stride32(p4)
        return [self.fuse(torch.cat([self.passthrough(p4), p5], dim=1))]
