"""Target assignment: which predictors learn which ground-truth object.

An object (its 9 projected keypoints in input pixels) is given to the levels whose
stride suits its size (always the best one), to the grid cell holding its centroid
and the two neighbouring cells nearest to it (YOLOv5-6D), and, with anchors, to the
anchors whose shape is within a factor 4 of the object's box.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from bislim6d.runtime.direct import NUM_DIRECT_CHANNELS
from bislim6d.runtime.keypoints import NUM_KEYPOINTS

from .decode import PredictorGrid

#: An object is assigned to a level when its box side / stride lies in this range.
SIZE_RANGE = (2.0, 24.0)
#: The level whose size / stride is nearest this value always gets the object.
BEST_SIZE_IN_STRIDES = 6.0
ANCHOR_RATIO_LIMIT = 4.0


@dataclass
class Targets:
    """Positive predictors of a batch.

    Attributes:
        batch_index: (P,) image of each positive.
        predictor: (P,) index into ``raw``'s N axis.
        keypoints: (P, 9, 2) target keypoints, input px.
        class_id: (P,) class index.
        direct: (P, 7) direct pose channel targets (``bislim6d.runtime.direct``).
    """

    batch_index: torch.Tensor
    predictor: torch.Tensor
    keypoints: torch.Tensor
    class_id: torch.Tensor
    direct: torch.Tensor

    def __len__(self) -> int:
        return int(self.predictor.numel())


def _levels_for(size: float, strides: tuple[int, ...]) -> list[int]:
    ratios = np.array([size / s for s in strides])
    levels = set(np.flatnonzero((ratios >= SIZE_RANGE[0]) & (ratios <= SIZE_RANGE[1])))
    levels.add(int(np.argmin(np.abs(np.log(ratios / BEST_SIZE_IN_STRIDES)))))
    return sorted(int(v) for v in levels)


def _cells_for(centroid: np.ndarray, stride: int, rows: int, cols: int) -> list[tuple[int, int]]:
    g = centroid / stride
    cx, cy = int(g[0]), int(g[1])
    fx, fy = g[0] - cx, g[1] - cy
    candidates = [
        (cx, cy),
        (cx - 1 if fx < 0.5 else cx + 1, cy),
        (cx, cy - 1 if fy < 0.5 else cy + 1),
    ]
    return [(x, y) for x, y in candidates if 0 <= x < cols and 0 <= y < rows]


def _anchors_for(box_wh: np.ndarray, anchors_px: np.ndarray | None) -> list[int]:
    if anchors_px is None:
        return [0]
    ratio = box_wh[None] / anchors_px
    worst = np.maximum(ratio, 1 / ratio).max(axis=1)
    chosen = np.flatnonzero(worst < ANCHOR_RATIO_LIMIT)
    return [int(v) for v in chosen] if chosen.size else [int(np.argmin(worst))]


def assign_targets(
    keypoints: list[np.ndarray],
    class_ids: list[np.ndarray],
    grid: PredictorGrid,
    strides: tuple[int, ...],
    input_size: tuple[int, int],
    anchors: list[list[tuple[float, float]]] | None = None,
    direct: list[np.ndarray] | None = None,
) -> Targets:
    """Assign the objects of a batch to predictors.

    Args:
        keypoints: per image, (M, 9, 2) projected keypoints in input px.
        class_ids: per image, (M,) class indices.
        grid: the PredictorGrid of this input size.
        strides: head strides; input_size: (H, W).
        anchors: per level, anchor sizes in px, or None.
        direct: per image, (M, 7) direct pose targets, or None (zeros).

    Objects whose centroid lies outside the input are not assigned.
    """
    num_anchors = 1 if anchors is None else len(anchors[0])
    H, W = input_size
    if direct is None:
        direct = [np.zeros((len(c), NUM_DIRECT_CHANNELS)) for c in class_ids]
    rows_b, rows_p, rows_k, rows_c, rows_d = [], [], [], [], []
    for b, (kps, cls, poses) in enumerate(zip(keypoints, class_ids, direct, strict=True)):
        for kp, c, pose in zip(kps, cls, poses, strict=True):
            centroid = kp[0]
            if not (0 <= centroid[0] < W and 0 <= centroid[1] < H):
                continue
            box_wh = np.maximum(kp.max(axis=0) - kp.min(axis=0), 1.0)
            for level in _levels_for(float(box_wh.max()), strides):
                rows, cols = grid.shapes[level]
                level_anchors = None if anchors is None else np.asarray(anchors[level], float)
                for x, y in _cells_for(centroid, strides[level], rows, cols):
                    for a in _anchors_for(box_wh, level_anchors):
                        index = grid.level_offsets[level] + (y * cols + x) * num_anchors + a
                        rows_b.append(b)
                        rows_p.append(index)
                        rows_k.append(kp)
                        rows_c.append(int(c))
                        rows_d.append(pose)
    return Targets(
        torch.tensor(rows_b, dtype=torch.long),
        torch.tensor(rows_p, dtype=torch.long),
        torch.tensor(np.array(rows_k, np.float32).reshape(-1, NUM_KEYPOINTS, 2)),
        torch.tensor(rows_c, dtype=torch.long),
        torch.tensor(np.array(rows_d, np.float32).reshape(-1, NUM_DIRECT_CHANNELS)),
    )
