"""Class-aware confidence-weighted NMS (REFERENCE.md section 5).

Candidates of one class whose keypoint boxes overlap (IoU >= ``iou``) with the best
remaining candidate form a cluster; the cluster becomes one detection whose keypoints are
the confidence-weighted mean of its members' and whose score is the best member's. A
cluster of one passes unchanged; candidates of different classes never merge.
"""

from __future__ import annotations

import numpy as np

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


def weighted_nms(candidates: Candidates, iou: float, max_detections: int = 100) -> Candidates:
    """Fuse overlapping candidates of the same class (see the module docstring).

    Args:
        candidates: M candidates (keypoints (M, 9, 2) px).
        iou: IoU of keypoint boxes at or above which two candidates are one object.
        max_detections: stop after this many detections.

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
    leaders, membership = _clusters(same_cluster, max_detections)
    weights = membership * scores[None, :]  # (K, M)
    flat = keypoints.reshape(len(scores), int(np.prod(keypoints.shape[1:])))
    fused = (weights @ flat) / weights.sum(axis=1, keepdims=True)
    lone = membership.sum(axis=1) == 1
    fused[lone] = flat[leaders[lone]]  # a cluster of one passes bit-exactly unchanged
    return Candidates(fused.reshape(-1, *keypoints.shape[1:]), scores[leaders], class_ids[leaders])


def _clusters(same_cluster: np.ndarray, max_clusters: int) -> tuple[np.ndarray, np.ndarray]:
    """Greedy clustering of candidates sorted best first.

    Args:
        same_cluster: (M, M) bool, whether two candidates may be one object.
        max_clusters: stop after this many clusters.

    Returns:
        leaders (K,) int64 index of each cluster's best candidate, and membership (K, M)
        float64, 1 where a candidate belongs to a cluster.
    """
    free = np.ones(len(same_cluster), bool)
    leaders, rows = [], []
    while len(leaders) < max_clusters:
        remaining = np.flatnonzero(free)
        if len(remaining) == 0:
            break
        members = same_cluster[remaining[0]] & free
        free &= ~members
        leaders.append(remaining[0])
        rows.append(members)
    membership = np.array(rows, np.float64).reshape(len(rows), len(same_cluster))
    return np.asarray(leaders, np.int64), membership
