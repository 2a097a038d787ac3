"""Class-aware confidence-weighted NMS.

YOLO6D (Tekin et al., "Real-Time Seamless Single Shot 6D Object Pose Prediction", CVPR
2018) fuses the best cell with its neighbours, weighting each cell's keypoints by its
confidence; this generalises it to clusters. Candidates are taken best score first; the
best remaining candidate and every remaining candidate of its class whose keypoint box
(the xyxy box spanned by its 9 keypoints) overlaps it with IoU >= ``iou`` form a cluster.
The cluster becomes one detection whose keypoints are the score-weighted mean of its
members' and whose score is the best member's. A cluster of one passes unchanged;
candidates of different classes never merge. A candidate always belongs to its own
cluster, so degenerate (zero-area) boxes, whose IoU with anything is 0, stay single.
"""

from __future__ import annotations

import numpy as np

from .contract import DEFAULT_MAX_DETECTIONS
from .decode import Candidates


def keypoint_boxes(keypoints: np.ndarray) -> np.ndarray:
    """(M, 4) xyxy boxes spanned by keypoints (M, 9, 2)."""
    return np.concatenate([keypoints.min(axis=1), keypoints.max(axis=1)], axis=1)


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU matrix (M, K) of xyxy boxes a (M, 4) and b (K, 4); 0 where the union is empty."""
    w = np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0])
    h = np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1])
    inter = np.maximum(w, 0.0) * np.maximum(h, 0.0)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = area_a[:, None] + area_b[None, :] - inter
    return inter / np.maximum(union, 1e-12)


def weighted_nms(
    candidates: Candidates,
    iou: float,
    max_detections: int = DEFAULT_MAX_DETECTIONS,
    max_per_class: int | None = None,
) -> Candidates:
    """Fuse overlapping candidates of the same class (see the module docstring).

    The direct pose channels of a cluster are fused like its keypoints.

    Args:
        candidates: M candidates (keypoints (M, 9, 2) px).
        iou: IoU of keypoint boxes at or above which two candidates are one object.
        max_detections: stop after this many detections.
        max_per_class: keep at most this many detections (the best) of each class;
            None for no limit.

    Returns:
        The fused detections, best score first.
    """
    order = np.argsort(-candidates.scores, kind="stable")
    keypoints = candidates.keypoints[order]
    scores = candidates.scores[order]
    class_ids = candidates.class_ids[order]
    boxes = keypoint_boxes(keypoints)
    same_cluster = box_iou(boxes, boxes) >= iou
    same_cluster &= class_ids[:, None] == class_ids[None, :]
    np.fill_diagonal(same_cluster, True)
    leaders, membership = _clusters(same_cluster, class_ids, max_detections, max_per_class)
    weights = membership * scores[None, :]  # (K, M)
    flat_keypoints = keypoints.reshape(len(scores), int(np.prod(keypoints.shape[1:])))
    flat = np.concatenate([flat_keypoints, candidates.direct[order]], axis=1)
    fused = (weights @ flat) / weights.sum(axis=1, keepdims=True)
    lone = membership.sum(axis=1) == 1
    fused[lone] = flat[leaders[lone]]  # a cluster of one passes bit-exactly unchanged
    split = flat_keypoints.shape[1]
    return Candidates(
        fused[:, :split].reshape(-1, *keypoints.shape[1:]),
        scores[leaders],
        class_ids[leaders],
        fused[:, split:],
    )


def _clusters(
    same_cluster: np.ndarray, class_ids: np.ndarray, max_clusters: int, max_per_class: int | None
) -> tuple[np.ndarray, np.ndarray]:
    """Greedy clustering of candidates sorted best first.

    Args:
        same_cluster: (M, M) bool, whether two candidates may be one object (diagonal True).
        class_ids: (M,) class of each candidate.
        max_clusters: stop after this many clusters.
        max_per_class: once a class has this many clusters, its other candidates are
            dropped (None: no limit).

    Returns:
        leaders (K,) int64 index of each cluster's best candidate, and membership (K, M)
        float64, 1 where a candidate belongs to a cluster.
    """
    free = np.ones(len(same_cluster), bool)
    per_class: dict[int, int] = {}
    leaders, rows = [], []
    while len(leaders) < max_clusters:
        remaining = np.flatnonzero(free)
        if len(remaining) == 0:
            break
        leader = remaining[0]
        members = same_cluster[leader] & free
        free &= ~members
        leaders.append(leader)
        rows.append(members)
        cls = int(class_ids[leader])
        per_class[cls] = per_class.get(cls, 0) + 1
        if per_class[cls] == max_per_class:
            free &= class_ids != cls
    membership = np.array(rows, np.float64).reshape(len(rows), len(same_cluster))
    return np.asarray(leaders, np.int64), membership
