"""Direct-pose heads: MagicCubePose's (paper 002) and SMO-6DPose's (paper 003).

* ``SubnetHead``: after a 1x1 projection of every level to one width, one tower of
  depthwise-separable convs per task, shared by the levels (EfficientDet / EfficientPose):
  class (objectness + classes), box (the 9 keypoints: the projected 3D box), rotation
  (6 numbers) and translation (log depth; the 2D centre is keypoint 0). The outputs are
  laid out as the runtime contract's ``raw`` with the direct pose channels
  (``bislim6d.runtime.direct``).
* ``MagicCubeNet``: on the sub-top BiFPN level (stride 16) the maps before, inside and
  after the fusion (P1, P2, P3) are one "magic cube"; P1 and P3 pass an attention module
  and are pulled towards P2 with smooth-L1 (L_M). It is a training loss only: inference
  and the exported graph do not contain it. The paper does not say which attention
  module; this one is squeeze-and-excitation channel attention with a 1x1 conv.
* ``SmoHead``: SMO-6DPose's subnetworks: class and box towers, and rotation (axis-angle)
  and translation subnetworks of MHSA + iterative refinement (``RefinedSubnet``). The
  paper also feeds the camera intrinsics to the network, because it regresses metric
  translation; the format's translation (the centre pixel and log(z / f)) does not depend
  on the intrinsics, which the runtime applies when it decodes, so no camera input is
  needed (docs/model_format.md).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from bislim6d.runtime.contract import NUM_BOX_CHANNELS, NUM_KEYPOINT_CHANNELS
from bislim6d.runtime.direct import NUM_DIRECT_CHANNELS

from .blocks import Conv
from .densenet import SelfAttention2d

#: Prior probability of an object in a predictor, and its logit: the confidence and
#: class biases start there.
PRIOR = 0.01
PRIOR_LOGIT = math.log(PRIOR / (1 - PRIOR))
#: Initial direct pose channels: the identity rotation and log(z / f) of an object at
#: about 1 m from a VGA camera (f about 600 px).
DIRECT_BIAS = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.5)


class SeparableConv(nn.Module):
    """3x3 depthwise conv -> 1x1 pointwise Conv-BN-SiLU, same width."""

    def __init__(self, width: int) -> None:
        super().__init__()
        self.depthwise = nn.Conv2d(width, width, 3, padding=1, groups=width, bias=False)
        self.pointwise = Conv(width, width, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.pointwise(self.depthwise(x))


class DirectHead(nn.Module):
    """What the direct-pose heads share: a 1x1 projection of every level to one width, and
    the layout of ``raw`` (B, N, 19 + C + 7), one predictor per cell. A subclass computes
    one level's (B, 19 + C + 7, H, W) channels in ``level_outputs``."""

    num_anchors = 1
    num_direct = NUM_DIRECT_CHANNELS

    def __init__(self, channels: tuple[int, ...], num_classes: int, width: int) -> None:
        super().__init__()
        self.project = nn.ModuleList(Conv(c, width, 1) for c in channels)
        self.num_outputs = NUM_BOX_CHANNELS + num_classes + NUM_DIRECT_CHANNELS

    def level_outputs(self, p: torch.Tensor, coarsest: bool) -> torch.Tensor:
        raise NotImplementedError

    def forward(self, feats: list[torch.Tensor]) -> torch.Tensor:
        outputs = []
        for level, (project, x) in enumerate(zip(self.project, feats, strict=True)):
            y = self.level_outputs(project(x), coarsest=level == len(feats) - 1)
            b, c, h, w = y.shape
            outputs.append(y.permute(0, 2, 3, 1).reshape(b, h * w, c))
        return torch.cat(outputs, dim=1)


class SubnetHead(DirectHead):
    """Task towers shared by the levels (MagicCubePose / EfficientPose)."""

    def __init__(
        self, channels: tuple[int, ...], num_classes: int, width: int, depth: int = 2
    ) -> None:
        super().__init__(channels, num_classes, width)
        sizes = {
            "box": NUM_KEYPOINT_CHANNELS,
            "class": 1 + num_classes,
            "rotation": 6,
            "translation": 1,
        }
        self.towers = nn.ModuleDict(
            {task: nn.Sequential(*(SeparableConv(width) for _ in range(depth))) for task in sizes}
        )
        self.outputs = nn.ModuleDict({task: nn.Conv2d(width, n, 1) for task, n in sizes.items()})
        self._init_biases()

    def _init_biases(self) -> None:
        with torch.no_grad():
            for conv in self.outputs.values():
                conv.bias.zero_()
            self.outputs["class"].bias.fill_(PRIOR_LOGIT)
            self.outputs["rotation"].bias.copy_(torch.tensor(DIRECT_BIAS[:6]))
            self.outputs["translation"].bias.fill_(DIRECT_BIAS[6])

    def level_outputs(self, p: torch.Tensor, coarsest: bool) -> torch.Tensor:
        return torch.cat([self.outputs[t](tower(p)) for t, tower in self.towers.items()], dim=1)


class ChannelAttention(nn.Module):
    """Squeeze-and-excitation gate, then a 1x1 Conv-BN (linear)."""

    def __init__(self, channels: int, reduction: int = 4) -> None:
        super().__init__()
        hidden = max(8, channels // reduction)
        self.gate = nn.Sequential(
            nn.AdaptiveAvgPool2d(1),
            nn.Conv2d(channels, hidden, 1),
            nn.SiLU(inplace=True),
            nn.Conv2d(hidden, channels, 1),
            nn.Sigmoid(),
        )
        self.mix = Conv(channels, channels, 1, act=None)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.mix(x * self.gate(x))


class MagicCubeNet(nn.Module):
    """L_M = smoothL1(A1(P1), P2) + smoothL1(A3(P3), P2), P2 detached (the "ground truth")."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.attend_first = ChannelAttention(channels)
        self.attend_third = ChannelAttention(channels)

    def forward(self, p1: torch.Tensor, p2: torch.Tensor, p3: torch.Tensor) -> torch.Tensor:
        target = p2.detach()
        return F.smooth_l1_loss(self.attend_first(p1), target) + F.smooth_l1_loss(
            self.attend_third(p3), target
        )


def rotation_columns(axis_angle: torch.Tensor) -> torch.Tensor:
    """(B, 3, H, W) axis-angle vectors -> (B, 6, H, W) first two columns of their rotations.

    Rodrigues: R = I + sin(a) [k]x + (1 - cos(a)) [k]x^2 with a = |v|, k = v / a; written
    elementwise so that it exports to ONNX as plain arithmetic.
    """
    angle = torch.sqrt((axis_angle**2).sum(dim=1, keepdim=True) + 1e-12)
    kx, ky, kz = (axis_angle / angle).unbind(dim=1)
    s, c = torch.sin(angle[:, 0]), 1 - torch.cos(angle[:, 0])
    columns = (
        1 - c * (ky**2 + kz**2), s * kz + c * kx * ky, -s * ky + c * kx * kz,
        -s * kz + c * kx * ky, 1 - c * (kx**2 + kz**2), s * kx + c * ky * kz,
    )  # fmt: skip
    return torch.stack(columns, dim=1)


class RefinedSubnet(nn.Module):
    """SMO-6DPose's rotation / translation subnetwork at one width.

    A separable conv, a first estimate (1x1 conv), then ``iterations`` rounds of: MHSA over
    the positions (on the coarsest level only; the paper drops it at high resolutions),
    and an iterative refinement module (``iterations`` separable convs on the features
    concatenated with the estimate) whose output is added to the features, and which
    corrects the estimate by a 1x1 conv.
    """

    def __init__(self, width: int, outputs: int, iterations: int, heads: int) -> None:
        super().__init__()
        self.stem = SeparableConv(width)
        self.first = nn.Conv2d(width, outputs, 1)
        self.attention = nn.ModuleList(SelfAttention2d(width, heads) for _ in range(iterations))
        self.refine = nn.ModuleList(
            nn.Sequential(
                Conv(width + outputs, width, 1),
                *(SeparableConv(width) for _ in range(iterations)),
            )
            for _ in range(iterations)
        )
        self.correct = nn.ModuleList(nn.Conv2d(width, outputs, 1) for _ in range(iterations))

    def forward(self, x: torch.Tensor, attend: bool) -> torch.Tensor:
        x = self.stem(x)
        estimate = self.first(x)
        for attention, refine, correct in zip(
            self.attention, self.refine, self.correct, strict=True
        ):
            if attend:
                x = attention(x)
            x = x + refine(torch.cat([x, estimate], dim=1))
            estimate = estimate + correct(x)
        return estimate


class SmoHead(DirectHead):
    """SMO-6DPose's prediction subnetworks -> raw (B, N, 19 + C + 7), one predictor per cell.

    Class and box (the 8 corners) towers as in ``SubnetHead``; the translation subnetwork
    gives the object centre (keypoint 0) and log(z / f), the rotation subnetwork an
    axis-angle vector, turned into the format's two rotation columns in the graph.
    """

    def __init__(
        self, channels: tuple[int, ...], num_classes: int, width: int, iterations: int = 2
    ) -> None:
        super().__init__(channels, num_classes, width)
        heads = 4
        self.class_tower = nn.Sequential(SeparableConv(width), SeparableConv(width))
        self.class_out = nn.Conv2d(width, 1 + num_classes, 1)
        self.box_tower = nn.Sequential(SeparableConv(width), SeparableConv(width))
        self.box_out = nn.Conv2d(width, NUM_KEYPOINT_CHANNELS - 2, 1)
        self.rotation = RefinedSubnet(width, 3, iterations, heads)
        self.translation = RefinedSubnet(width, 3, iterations, heads)
        with torch.no_grad():
            self.class_out.bias.fill_(PRIOR_LOGIT)
            self.translation.first.bias.copy_(torch.tensor([0.0, 0.0, DIRECT_BIAS[6]]))

    def level_outputs(self, p: torch.Tensor, coarsest: bool) -> torch.Tensor:
        translation = self.translation(p, attend=coarsest)
        rotation = rotation_columns(self.rotation(p, attend=coarsest))
        return torch.cat(
            [
                translation[:, :2],  # keypoint 0: the object centre
                self.box_out(self.box_tower(p)),
                self.class_out(self.class_tower(p)),
                rotation,
                translation[:, 2:],
            ],
            dim=1,
        )
