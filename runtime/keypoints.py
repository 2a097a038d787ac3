"""The 9 control points of an object: the one place that fixes their order.

Point 0 is the centre of the object's 3D bounding box; points 1..8 are its corners
in YOLO6D's order, z fastest: corner i = (x[i>>2 & 1], y[i>>1 & 1], z[i & 1]) with
index 0 = min and 1 = max of the axis-aligned box in the model frame.

This order is written into every exported model's metadata (``keypoint_order``).
"""

from __future__ import annotations

import numpy as np

NUM_KEYPOINTS = 9
KEYPOINT_ORDER = "centroid, then box corners i=(x[i>>2&1], y[i>>1&1], z[i&1]), 0=min 1=max"

#: Pairs of corner indices (1..8, in the 9-point numbering) joined by a box edge.
BOX_EDGES: tuple[tuple[int, int], ...] = tuple(
    (a + 1, b + 1) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1
)


def box_keypoints(box_min: np.ndarray, box_size: np.ndarray) -> np.ndarray:
    """9 control points of an axis-aligned box.

    Args:
        box_min: (3,) mm, minimum corner (BOP ``min_x, min_y, min_z``).
        box_size: (3,) mm, edge lengths (BOP ``size_x, size_y, size_z``).

    Returns:
        (9, 3) float64 mm: the centre, then the 8 corners in the order above.
    """
    box_min = np.asarray(box_min, dtype=np.float64).reshape(3)
    box_size = np.asarray(box_size, dtype=np.float64).reshape(3)
    bits = (np.arange(8)[:, None] >> np.array([2, 1, 0])) & 1  # (8, 3): x, y, z selector
    corners = box_min + bits * box_size
    centre = box_min + 0.5 * box_size
    return np.vstack([centre, corners])


def keypoints_from_vertices(vertices: np.ndarray) -> np.ndarray:
    """9 control points of the axis-aligned box around a mesh's vertices (N, 3) mm."""
    vertices = np.asarray(vertices, dtype=np.float64)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    return box_keypoints(lo, hi - lo)


def project(points: np.ndarray, R: np.ndarray, t: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Pinhole projection of model points under a pose.

    Args:
        points: (N, 3) mm in the model frame.
        R: (3, 3) rotation model -> camera.
        t: (3,) mm translation model -> camera.
        K: (3, 3) camera intrinsics.

    Returns:
        (N, 2) float64 pixel coordinates (x right, y down).
    """
    cam = np.asarray(points, dtype=np.float64) @ np.asarray(R, dtype=np.float64).T
    return to_pixels(cam + np.asarray(t, dtype=np.float64).reshape(1, 3), K)


def to_pixels(camera_points: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Pinhole projection of points already in the camera frame: (N, 3) mm -> (N, 2) px."""
    uvw = camera_points @ np.asarray(K, dtype=np.float64).T
    return uvw[:, :2] / uvw[:, 2:3]
