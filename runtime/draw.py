"""Drawing poses on images: projected 3D box, axes, name and score; ground-truth masks."""

from __future__ import annotations

import cv2
import numpy as np

from .detection import Detection
from .keypoints import BOX_EDGES, project

_PALETTE = np.array(
    [[56, 56, 255], [151, 157, 255], [31, 112, 255], [29, 178, 255], [49, 210, 207],
     [10, 249, 72], [23, 204, 146], [134, 219, 61], [211, 188, 0], [255, 149, 0],
     [255, 56, 132], [203, 56, 255]], np.uint8,
)  # fmt: skip
_AXIS_COLOURS = ((0, 0, 255), (0, 255, 0), (255, 0, 0))  # x red, y green, z blue (BGR)


def colour(index: int) -> tuple[int, int, int]:
    """A distinct BGR colour per class index."""
    return tuple(int(c) for c in _PALETTE[index % len(_PALETTE)])


def _pt(p: np.ndarray) -> tuple[int, int]:
    return int(round(float(p[0]))), int(round(float(p[1])))


def _finite(points: np.ndarray) -> bool:
    return bool(np.all(np.isfinite(points))) and bool(np.all(np.abs(points) < 1e6))


def draw_box(
    image: np.ndarray, keypoints: np.ndarray, bgr: tuple[int, int, int], thickness: int = 2
) -> None:
    """Draw the 3D box edges and centroid given its 9 projected keypoints (9, 2) px, in place."""
    if not _finite(keypoints):
        return
    for a, b in BOX_EDGES:
        cv2.line(image, _pt(keypoints[a]), _pt(keypoints[b]), bgr, thickness, cv2.LINE_AA)
    cv2.circle(image, _pt(keypoints[0]), 3, bgr, -1, cv2.LINE_AA)


def draw_axes(
    image: np.ndarray, R: np.ndarray, t: np.ndarray, K: np.ndarray, length_mm: float
) -> None:
    """Draw the object frame's x, y, z axes (red, green, blue) of ``length_mm``, in place."""
    points = np.vstack([np.zeros(3), np.eye(3) * length_mm])
    if np.any((points @ R.T + t)[:, 2] <= 0):
        return
    uv = project(points, R, t, K)
    if not _finite(uv):
        return
    for axis in range(3):
        cv2.line(image, _pt(uv[0]), _pt(uv[axis + 1]), _AXIS_COLOURS[axis], 2, cv2.LINE_AA)


def draw_label(image: np.ndarray, text: str, anchor: np.ndarray, bgr: tuple[int, int, int]) -> None:
    """Draw text on a filled background just above ``anchor`` (x, y) px, in place."""
    if not _finite(anchor):
        return
    (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.5, 1)
    x, y = _pt(anchor)
    x = min(max(x, 0), max(image.shape[1] - w, 0))
    y = min(max(y, h + base), image.shape[0])
    cv2.rectangle(image, (x, y - h - base), (x + w, y), bgr, -1)
    cv2.putText(
        image, text, (x, y - base), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA
    )


def draw_detections(
    image: np.ndarray, detections: list[Detection], K: np.ndarray, axis_lengths: np.ndarray
) -> np.ndarray:
    """A copy of a BGR image with each detection drawn.

    Args:
        image: (h, w, 3) uint8 BGR.
        detections: what to draw; the 3D box uses the pose when ``pose_ok`` else the
            predicted keypoints.
        K: (3, 3) intrinsics of the image.
        axis_lengths: (C,) mm axis length per class.
    """
    canvas = image.copy()
    for det in detections:
        bgr = colour(det.class_id)
        draw_box(canvas, det.keypoints, bgr)
        if det.pose_ok:
            draw_axes(canvas, det.R, det.t, K, float(axis_lengths[det.class_id]))
        text = f"{det.name} {det.score:.2f}" + ("" if det.pose_ok else " (no pose)")
        draw_label(canvas, text, det.box[:2], bgr)
    return canvas


def overlay_mask(
    image: np.ndarray, mask: np.ndarray, bgr: tuple[int, int, int], alpha: float = 0.4
) -> None:
    """Blend a colour into the pixels where ``mask`` (h, w) is non-zero, in place."""
    region = mask > 0
    if region.shape != image.shape[:2]:
        return
    image[region] = ((1 - alpha) * image[region] + alpha * np.array(bgr)).astype(np.uint8)
