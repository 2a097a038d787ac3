"""Training losses: PLoss (BiSlim-6D), the YOLO6D loss, and MFPN-6D's FIoU confidence.

L = l_pt L_pt + l_conf L_conf + l_cls L_cls (+ l_ciou L_ciou for PLoss), where

* L_pt: smooth-L1 between decoded and true keypoints of positive predictors, in strides;
* L_conf: BCE of every predictor's confidence, weighted w_obj on positives and w_noobj
  elsewhere (weighted mean); the positives' targets are computed on the decoded
  predictions and detached:
  - ``yolo6d``: YOLO6D's distance confidence c(D) = (exp(a(1 - D/d_th)) - 1)/(exp(a) - 1)
    for D < d_th else 0, averaged over the 9 points; off for the first warm-up epochs;
  - ``ploss``: (1 - b) c(D) + b IoU of the keypoint boxes, so confidence learns from the
    rough box early; plus the CIoU term of paper eqs. 3-5 on the keypoint boxes;
  - ``fiou``: FIoU, the weighted IoU of the front, side and top faces' projected boxes;
* L_cls: BCE of the class scores of positives against one-hot targets;
* with direct pose channels (``bislim6d.runtime.direct``), l_depth L_depth + l_rot L_rot:
  L_depth the mean absolute error of log(z / f) (a relative depth error), L_rot the
  point-matching loss of the allocentric rotation: the mean distance between the 8 box
  corners (about the centre, in diameters) under the predicted and true rotation, for
  symmetric objects from each predicted corner to the nearest true corner.

d_th is a fraction of the input's longer side (30 px at 640 in the YOLO6D paper).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from bislim6d.runtime.bop import ObjectModel
from bislim6d.runtime.contract import CLASS_CHANNEL, CONF_CHANNEL, NUM_KEYPOINT_CHANNELS
from bislim6d.runtime.direct import DEPTH_CHANNEL

from .decode import PredictorGrid, decode_keypoints
from .targets import Targets

LOSSES = ("ploss", "yolo6d", "fiou")
#: Corner indices (in the 9-point numbering) of the x=max, y=max and z=max box faces.
FACES = tuple(tuple(i + 1 for i in range(8) if (i >> (2 - axis)) & 1) for axis in range(3))


@dataclass
class LossConfig:
    """Loss kind and weights (all of them are used)."""

    kind: str = "ploss"
    l_pt: float = 1.0
    l_conf: float = 1.0
    l_cls: float = 0.5
    l_ciou: float = 1.0
    w_obj: float = 5.0
    w_noobj: float = 0.1
    alpha: float = 2.0
    d_th_fraction: float = 30.0 / 640.0
    iou_blend: float = 0.5
    l_depth: float = 2.0
    l_rot: float = 1.0
    l_magic: float = 0.01  # MagicCubeNet's L_M (magiccube only; the paper's lambda_M)
    conf_warmup_epochs: int = 0  # yolo6d: epochs without the confidence term
    fiou_weights: tuple[float, float, float] = (0.4, 0.3, 0.3)

    def __post_init__(self) -> None:
        if self.kind not in LOSSES:
            raise ValueError(f"unknown loss {self.kind!r}; choose from {LOSSES}")


def keypoint_boxes(kp: torch.Tensor) -> torch.Tensor:
    """(P, K, 2) points -> (P, 4) x1, y1, x2, y2 of their axis-aligned box."""
    return torch.cat([kp.min(dim=1).values, kp.max(dim=1).values], dim=1)


def box_iou_terms(a: torch.Tensor, b: torch.Tensor, eps: float = 1e-7) -> tuple[torch.Tensor, ...]:
    """IoU and CIoU of paired boxes (P, 4) xyxy; returns (iou, ciou), each (P,)."""
    inter_wh = (torch.minimum(a[:, 2:], b[:, 2:]) - torch.maximum(a[:, :2], b[:, :2])).clamp(0)
    inter = inter_wh[:, 0] * inter_wh[:, 1]
    wa, ha = (a[:, 2] - a[:, 0]).clamp(min=eps), (a[:, 3] - a[:, 1]).clamp(min=eps)
    wb, hb = (b[:, 2] - b[:, 0]).clamp(min=eps), (b[:, 3] - b[:, 1]).clamp(min=eps)
    iou = inter / (wa * ha + wb * hb - inter + eps)
    enclose_wh = torch.maximum(a[:, 2:], b[:, 2:]) - torch.minimum(a[:, :2], b[:, :2])
    c2 = (enclose_wh**2).sum(dim=1) + eps
    rho2 = (((a[:, :2] + a[:, 2:]) - (b[:, :2] + b[:, 2:])) ** 2).sum(dim=1) / 4
    v = (4 / math.pi**2) * (torch.atan(wb / hb) - torch.atan(wa / ha)) ** 2
    with torch.no_grad():
        alpha = v / (1 - iou + v + eps)
    return iou, iou - rho2 / c2 - alpha * v


def distance_confidence(
    pred: torch.Tensor, true: torch.Tensor, d_th: float, a: float
) -> torch.Tensor:
    """YOLO6D confidence of (P, 9, 2) predictions against targets, px; (P,) in [0, 1]."""
    d = torch.linalg.norm(pred - true, dim=-1)
    c = (torch.exp(a * (1 - d / d_th)) - 1) / (math.exp(a) - 1)
    return torch.where(d < d_th, c, torch.zeros_like(c)).mean(dim=1)


def face_iou(pred: torch.Tensor, true: torch.Tensor, weights: tuple[float, ...]) -> torch.Tensor:
    """FIoU: weighted IoU of the projected front/side/top faces' boxes, (P,)."""
    total = torch.zeros(pred.shape[0], dtype=pred.dtype, device=pred.device)
    for face, w in zip(FACES, weights, strict=True):
        iou, _ = box_iou_terms(keypoint_boxes(pred[:, face]), keypoint_boxes(true[:, face]))
        total = total + w * iou
    return total


@dataclass
class ObjectShapes:
    """What the rotation loss needs of each class.

    Attributes:
        corners: (C, 8, 3) box corners about the keypoint-0 centre, in diameters.
        symmetric: (C,) bool, whether the closest-corner form of the loss applies.
    """

    corners: torch.Tensor
    symmetric: torch.Tensor

    @classmethod
    def of(cls, objects: list[ObjectModel]) -> ObjectShapes:
        """The shapes of ``objects``, in class order."""
        corners = [(o.keypoints[1:] - o.keypoints[0]) / o.diameter for o in objects]
        return cls(
            torch.tensor(np.array(corners), dtype=torch.float32),
            torch.tensor([o.symmetric for o in objects]),
        )


def rotation_from_6d(columns: torch.Tensor) -> torch.Tensor:
    """(P, 6) two rotation columns -> (P, 3, 3) rotations, by Gram-Schmidt."""
    b1 = F.normalize(columns[:, :3], dim=1, eps=1e-6)
    a2 = columns[:, 3:6]
    b2 = F.normalize(a2 - (b1 * a2).sum(dim=1, keepdim=True) * b1, dim=1, eps=1e-6)
    return torch.stack([b1, b2, torch.cross(b1, b2, dim=1)], dim=2)


def rotation_loss(
    pred: torch.Tensor, true: torch.Tensor, corners: torch.Tensor, symmetric: torch.Tensor
) -> torch.Tensor:
    """Point-matching loss of rotations pred, true (P, 3, 3) on corners (P, 8, 3); scalar.

    Rows with ``symmetric`` (P,) take each predicted corner's distance to the nearest true
    corner instead of to its own.
    """
    moved_pred = corners @ pred.transpose(1, 2)
    moved_true = corners @ true.transpose(1, 2)
    own = torch.linalg.norm(moved_pred - moved_true, dim=2)
    nearest = torch.cdist(moved_pred, moved_true).min(dim=2).values
    return torch.where(symmetric[:, None], nearest, own).mean()


class PoseLoss:
    """Callable loss: (raw (B, N, 19 + C + D), Targets, epoch) -> (total, {term: value}).

    ``shapes`` is needed when ``num_direct`` (D) is not 0.
    """

    def __init__(
        self,
        config: LossConfig,
        grid: PredictorGrid,
        input_size: tuple[int, int],
        shapes: ObjectShapes | None = None,
        num_direct: int = 0,
    ):
        self.config = config
        self.grid = grid
        self.d_th = config.d_th_fraction * max(input_size)
        self.shapes, self.num_direct = shapes, num_direct

    def __call__(
        self, raw: torch.Tensor, targets: Targets, epoch: int = 0
    ) -> tuple[torch.Tensor, dict[str, float]]:
        cfg, grid = self.config, self.grid
        conf_logits = raw[..., CONF_CHANNEL]
        conf_target = torch.zeros_like(conf_logits)
        conf_weight = torch.full_like(conf_logits, cfg.w_noobj)
        zero = raw.sum() * 0.0
        l_pt = l_cls = l_ciou = l_depth = l_rot = zero
        class_end = raw.shape[-1] - self.num_direct
        if len(targets):
            b, n = targets.batch_index.to(raw.device), targets.predictor.to(raw.device)
            p = raw[b, n]
            kp_true = targets.keypoints.to(raw.device)
            stride = grid.stride[n].to(raw.device)
            kp_pred = decode_keypoints(
                p[:, :NUM_KEYPOINT_CHANNELS],
                grid.cell[n].to(raw.device),
                stride,
                grid.anchor[n].to(raw.device),
            )
            s = stride[:, None, None]
            l_pt = F.smooth_l1_loss(kp_pred / s, kp_true / s)
            iou, ciou = box_iou_terms(keypoint_boxes(kp_pred), keypoint_boxes(kp_true))
            if cfg.kind == "ploss":
                l_ciou = (1 - ciou).mean()
            conf_target[b, n] = self._confidence_target(kp_pred.detach(), kp_true, iou.detach())
            conf_weight[b, n] = cfg.w_obj
            num_classes = class_end - CLASS_CHANNEL
            onehot = F.one_hot(targets.class_id.to(raw.device), num_classes).to(raw.dtype)
            l_cls = F.binary_cross_entropy_with_logits(p[:, CLASS_CHANNEL:class_end], onehot)
            if self.num_direct:
                l_depth, l_rot = self._direct_terms(p[:, class_end:], targets)
        bce = F.binary_cross_entropy_with_logits(conf_logits, conf_target, reduction="none")
        l_conf = (bce * conf_weight).sum() / conf_weight.sum()
        conf_on = cfg.kind != "yolo6d" or epoch >= cfg.conf_warmup_epochs
        total = cfg.l_pt * l_pt + cfg.l_cls * l_cls + cfg.l_ciou * l_ciou
        if conf_on:
            total = total + cfg.l_conf * l_conf
        terms = {"pt": l_pt, "conf": l_conf, "cls": l_cls, "ciou": l_ciou}
        if self.num_direct:
            total = total + cfg.l_depth * l_depth + cfg.l_rot * l_rot
            terms |= {"depth": l_depth, "rot": l_rot}
        return total, {k: float(v.detach()) for k, v in terms.items()}

    def _direct_terms(
        self, pred: torch.Tensor, targets: Targets
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """L_depth and L_rot of the positives' direct channels pred (P, 7)."""
        true = targets.direct.to(pred.device)
        l_depth = (pred[:, DEPTH_CHANNEL] - true[:, DEPTH_CHANNEL]).abs().mean()
        class_id = targets.class_id.to(pred.device)
        l_rot = rotation_loss(
            rotation_from_6d(pred[:, :6]),
            rotation_from_6d(true[:, :6]),
            self.shapes.corners.to(pred.device)[class_id],
            self.shapes.symmetric.to(pred.device)[class_id],
        )
        return l_depth, l_rot

    def _confidence_target(
        self, kp_pred: torch.Tensor, kp_true: torch.Tensor, iou: torch.Tensor
    ) -> torch.Tensor:
        cfg = self.config
        if cfg.kind == "fiou":
            return face_iou(kp_pred, kp_true, cfg.fiou_weights).clamp(0, 1)
        c = distance_confidence(kp_pred, kp_true, self.d_th, cfg.alpha)
        if cfg.kind == "ploss":
            c = (1 - cfg.iou_blend) * c + cfg.iou_blend * iou.clamp(0, 1)
        return c
