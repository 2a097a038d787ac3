"""Necks that fuse backbone maps (P3, P4, P5) into three output maps for the heads.

* ``BiFPNNeck``: BiFPN topology with fast normalised fusion (Tan et al., "EfficientDet",
  CVPR 2020):
  P4td = F(P4, up(P5)); P3out = F(P3, up(P4td)); P4out = F(P4, P4td, down(P3out));
  P5out = F(P5, down(P4out)). ``slim=True`` builds it from GSConv / VoVGSCSP (the
  BiSlim-neck); ``slim=False`` from dense convs and C3 (the csp-bifpn ablation);
  ``vertical=True`` adds MFPN-6D's vertical residuals (each output adds its input level).
  MagicCubePose uses the dense one and reads its stride-16 maps (``sub_top``).
* ``PANNeck``: YOLOv5's PAN with concatenation (the csp-pan ablation).
"""

from __future__ import annotations

import torch
from torch import nn

from .blocks import C3, Conv, GSConv, VoVGSCSP, WeightedFusion


class BiFPNNeck(nn.Module):
    """Three-level BiFPN; heads read the *out* nodes. Output channels equal the inputs'."""

    def __init__(
        self, channels: tuple[int, int, int], depth: int, slim: bool, vertical: bool = False
    ) -> None:
        super().__init__()
        c3, c4, c5 = channels

        def lateral(c1: int, c2: int, s: int = 1) -> nn.Module:
            k = 3 if s == 2 else 1
            return GSConv(c1, c2, k, s) if slim else Conv(c1, c2, k, s)

        def block(c1: int, c2: int) -> nn.Module:
            return VoVGSCSP(c1, c2, depth) if slim else C3(c1, c2, depth, shortcut=False)

        self.reduce5 = lateral(c5, c4)
        self.fuse4td, self.node4td = WeightedFusion(2), block(c4, c4)
        self.reduce4 = lateral(c4, c3)
        self.fuse3, self.node3 = WeightedFusion(2), block(c3, c3)
        self.down3 = lateral(c3, c4, 2)
        self.fuse4, self.node4 = WeightedFusion(3), block(c4, c4)
        self.down4 = lateral(c4, c4, 2)
        self.fuse5, self.node5 = WeightedFusion(2), block(c4, c5)
        self.up = nn.Upsample(scale_factor=2.0, mode="nearest")
        self.vertical = vertical
        self.channels = channels

    def forward(
        self, feats: list[torch.Tensor], sub_top: bool = False
    ) -> list[torch.Tensor] | tuple[list[torch.Tensor], tuple[torch.Tensor, ...]]:
        """The out nodes [P3out, P4out, P5out]; with ``sub_top`` also the stride-16 maps
        (P4 in, P4td, P4out) that MagicCubeNet compares."""
        p3, p4, p5 = feats
        p5_reduced = self.reduce5(p5)
        p4_td = self.node4td(self.fuse4td([p4, self.up(p5_reduced)]))
        p3_out = self.node3(self.fuse3([p3, self.up(self.reduce4(p4_td))]))
        p4_out = self.node4(self.fuse4([p4, p4_td, self.down3(p3_out)]))
        p5_out = self.node5(self.fuse5([p5_reduced, self.down4(p4_out)]))
        outputs = [p3_out, p4_out, p5_out]
        if self.vertical:
            outputs = [p3_out + p3, p4_out + p4, p5_out + p5]
        return (outputs, (p4, p4_td, p4_out)) if sub_top else outputs


class PANNeck(nn.Module):
    """YOLOv5 PAN: top-down then bottom-up path, fusion by concatenation + C3."""

    def __init__(self, channels: tuple[int, int, int], depth: int) -> None:
        super().__init__()
        c3, c4, c5 = channels
        self.reduce5 = Conv(c5, c4, 1)
        self.td4 = C3(2 * c4, c4, depth, shortcut=False)
        self.reduce4 = Conv(c4, c3, 1)
        self.out3 = C3(2 * c3, c3, depth, shortcut=False)
        self.down3 = Conv(c3, c3, 3, 2)
        self.out4 = C3(2 * c3, c4, depth, shortcut=False)
        self.down4 = Conv(c4, c4, 3, 2)
        self.out5 = C3(2 * c4, c5, depth, shortcut=False)
        self.up = nn.Upsample(scale_factor=2.0, mode="nearest")
        self.channels = channels

    def forward(self, feats: list[torch.Tensor]) -> list[torch.Tensor]:
        p3, p4, p5 = feats
        h5 = self.reduce5(p5)
        h4 = self.reduce4(self.td4(torch.cat([self.up(h5), p4], dim=1)))
        p3_out = self.out3(torch.cat([self.up(h4), p3], dim=1))
        p4_out = self.out4(torch.cat([self.down3(p3_out), h4], dim=1))
        p5_out = self.out5(torch.cat([self.down4(p4_out), h5], dim=1))
        return [p3_out, p4_out, p5_out]
