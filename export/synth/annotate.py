"""Per-instance masks and the BOP ``scene_gt_info`` entries of a rendered scene."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .renderer import COVERAGE_LABELS, Renderer
from .scene import Placed


@dataclass
class InstanceMasks:
    """Masks and statistics of one object instance.

    Attributes:
        full: (H, W) bool, the whole silhouette inside the image (ignoring occlusion).
        visible: (H, W) bool, its visible part.
        info: BOP scene_gt_info entry (bbox_obj may extend outside the image).
    """

    full: np.ndarray
    visible: np.ndarray
    info: dict


def bbox_xywh(mask: np.ndarray, x0: int = 0, y0: int = 0) -> list[int]:
    """BOP box [x, y, w, h] px of a mask's True pixels, offset by (x0, y0); [-1]*4 if empty.

    As in the BOP toolkit (and so in the real datasets' annotations), w = x_max - x_min
    and h = y_max - y_min of the covered pixels: a one-pixel mask has w = h = 0.
    """
    rows, cols = np.any(mask, axis=1), np.any(mask, axis=0)
    if not rows.any():
        return [-1, -1, -1, -1]
    y_lo, y_hi = np.flatnonzero(rows)[[0, -1]]
    x_lo, x_hi = np.flatnonzero(cols)[[0, -1]]
    return [int(x0 + x_lo), int(y0 + y_lo), int(x_hi - x_lo), int(y_hi - y_lo)]


def projected_window(points_cam: np.ndarray, K: np.ndarray) -> tuple[int, int, int, int]:
    """Pixel window (x0, y0, x1, y1), inclusive, holding the projection of camera points (N, 3)."""
    uv = points_cam @ K.T
    uv = uv[:, :2] / uv[:, 2:3]
    lo, hi = np.floor(uv.min(axis=0)).astype(int) - 1, np.ceil(uv.max(axis=0)).astype(int) + 1
    return int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1])


def _corners_cam(p: Placed, box_corners: dict[str, np.ndarray]) -> np.ndarray:
    return (box_corners[p.item.key] * p.item.scale) @ p.item.R.T + p.item.t


def instance_masks(
    renderer: Renderer,
    K: np.ndarray,
    placed: list[Placed],
    labels: np.ndarray,
    coverage: np.ndarray,
    box_corners: dict[str, np.ndarray],
) -> list[InstanceMasks]:
    """Full and visible masks of every object instance of a rendered scene.

    The full silhouette comes from the coverage bits when the window of the instance's
    projected 3D box lies inside the rendered canvas (the image and its margin);
    otherwise (reaching farther out, or a label beyond the coverage bits) the instance is
    rendered alone in that window. Either way px_count_all and bbox_obj include the
    object's pixels outside the image, as in BOP; ``mask`` holds the part inside it.

    Args:
        renderer: the renderer that drew ``labels``.
        K: (3, 3) intrinsics.
        placed: the scene (objects carry labels 1..n, distractors DISTRACTOR_LABEL).
        labels: (H, W) uint8 label image from ``Renderer.render``.
        coverage: (H, W) uint32 coverage bits from ``Renderer.render``.
        box_corners: per mesh key, (8, 3) mm corners of the model's 3D box.
    """
    height, width = labels.shape
    margin = renderer.margin
    results = []
    for p in placed:
        if p.obj_id is None:
            continue
        label = p.item.label
        x0, y0, x1, y1 = projected_window(_corners_cam(p, box_corners), K)
        in_canvas = min(x0, y0) >= -margin and x1 < width + margin and y1 < height + margin
        if in_canvas and label <= COVERAGE_LABELS:
            bits = coverage[y0 + margin : y1 + margin + 1, x0 + margin : x1 + margin + 1]
            window_mask = (bits & np.uint32(1 << (label - 1))) != 0
        else:
            x0, y0 = max(x0, -width), max(y0, -height)
            x1, y1 = min(x1, 2 * width - 1), min(y1, 2 * height - 1)
            window_mask = renderer.render_silhouette(K, p.item, (x0, y0, x1 - x0 + 1, y1 - y0 + 1))
        # The silhouette lies inside the window, so only that part of the image is examined.
        full, visible = np.zeros((2, height, width), bool)
        overlap = _overlap(x0, y0, window_mask.shape, (height, width))
        if overlap is not None:
            in_image, in_window = overlap
            full[in_image] = window_mask[in_window]
            visible[in_image] = labels[in_image] == label
        count_all, count_visib = int(window_mask.sum()), int(visible.sum())
        info = {
            "bbox_obj": bbox_xywh(window_mask, x0, y0),
            "bbox_visib": bbox_xywh(visible),
            "px_count_all": count_all,
            "px_count_valid": int(full.sum()),
            "px_count_visib": count_visib,
            "visib_fract": count_visib / count_all if count_all else 0.0,
        }
        results.append(InstanceMasks(full, visible, info))
    return results


def _overlap(x0: int, y0: int, window_shape: tuple[int, int], image_shape: tuple[int, int]):
    """Slices (image, window) of the part of a window at image offset (x0, y0) inside the
    image, or None when they do not overlap."""
    (h, w), (height, width) = window_shape, image_shape
    ix0, iy0 = max(x0, 0), max(y0, 0)
    ix1, iy1 = min(x0 + w, width), min(y0 + h, height)
    if ix1 <= ix0 or iy1 <= iy0:
        return None
    in_image = (slice(iy0, iy1), slice(ix0, ix1))
    return in_image, (slice(iy0 - y0, iy1 - y0), slice(ix0 - x0, ix1 - x0))
