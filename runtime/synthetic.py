"""Generated model outputs for benchmarking the post-processing without a network.

``synthetic_raw`` builds the raw output a trained model would give for a few objects:
every object's projected keypoints encoded (the inverse of ``decode``) at its centroid cell
and the 8 neighbouring cells with lower confidence and a little keypoint noise (and, for a
model with direct pose channels, its exact direct pose), all other predictors at low
confidence. It exists so that ``bislim6d benchmark --postprocess-only``
times decode + NMS + PnP on realistic work.
"""

from __future__ import annotations

import cv2
import numpy as np

from .contract import CLASS_CHANNEL, CONF_CHANNEL, ModelSpec, direct_channel
from .decode import GridTables, grid_tables
from .direct import encode_direct, focal_length
from .keypoints import box_keypoints, project
from .letterbox import Letterbox

SYNTHETIC_IMAGE_SIZE = (480, 640)
SYNTHETIC_K = np.array([[572.4, 0.0, 325.3], [0.0, 573.6, 242.0], [0.0, 0.0, 1.0]])


def synthetic_spec(
    num_classes: int = 10, input_size: tuple[int, int] = (416, 416), seed: int = 0
) -> ModelSpec:
    """A model description with ``num_classes`` boxes of 60-200 mm, strides 8/16/32, no anchors."""
    rng = np.random.default_rng(seed)
    sizes = rng.uniform(60.0, 200.0, (num_classes, 3))
    keypoints = np.stack([box_keypoints(-size / 2, size) for size in sizes])
    return ModelSpec(
        class_names=[f"object{i + 1}" for i in range(num_classes)],
        obj_ids=list(range(1, num_classes + 1)),
        keypoints_3d=keypoints,
        diameters=np.linalg.norm(sizes, axis=1),
        symmetric=[False] * num_classes,
        input_size=input_size,
        strides=[8, 16, 32],
        camera_matrix=SYNTHETIC_K,
        training={"synthetic": "benchmark only"},
    )


def _logit(p: np.ndarray | float) -> np.ndarray:
    p = np.clip(p, 1e-6, 1 - 1e-6)
    return np.log(p / (1 - p))


def _encode(raw: np.ndarray, tables: GridTables, row: int, keypoints: np.ndarray) -> None:
    """Write the offsets that ``decode`` turns into ``keypoints`` (9, 2) input px at one row."""
    cell, stride, anchor = tables.cells[row], tables.strides[row], tables.anchors[row]
    grid = keypoints / stride - cell
    raw[row, 0:2] = _logit((grid[0] + 0.5) / 2.0)
    raw[row, 2:18] = (grid[1:] / anchor).ravel()


def _random_pose(rng: np.random.Generator, K: np.ndarray, image_size: tuple[int, int]):
    R = cv2.Rodrigues(rng.normal(size=3))[0]
    depth = rng.uniform(600.0, 1200.0)
    h, w = image_size
    pixel = rng.uniform([0.15 * w, 0.15 * h], [0.85 * w, 0.85 * h])
    t = depth * np.linalg.solve(K, np.array([pixel[0], pixel[1], 1.0]))
    return R, t


def synthetic_raw(
    spec: ModelSpec,
    num_objects: int,
    seed: int = 0,
    K: np.ndarray = SYNTHETIC_K,
    image_size: tuple[int, int] = SYNTHETIC_IMAGE_SIZE,
) -> tuple[np.ndarray, Letterbox]:
    """A raw output (N, 19 + C + D) float32 holding ``num_objects`` objects, and its letterbox."""
    rng = np.random.default_rng(seed)
    tables = grid_tables(spec)
    letterbox = Letterbox.fit(image_size, spec.input_size)
    raw = rng.normal(0.0, 1.0, (tables.num_predictors, spec.num_channels))
    raw[:, CONF_CHANNEL] = rng.normal(-8.0, 1.5, tables.num_predictors)
    classes = slice(CLASS_CHANNEL, direct_channel(spec.num_classes))
    raw[:, classes] -= 4.0
    focal_input = focal_length(K) * float(np.mean(letterbox.scale_xy))
    level_starts = np.flatnonzero(np.diff(tables.strides, prepend=0.0))
    for index in range(num_objects):
        class_id = index % spec.num_classes
        R, t = _random_pose(rng, K, image_size)
        direct = encode_direct(R[None], (R @ spec.keypoints_3d[class_id][0] + t)[None], focal_input)
        keypoints = letterbox.to_input(project(spec.keypoints_3d[class_id], R, t, K))
        level = index % len(level_starts)
        stride = spec.strides[level]
        rows, cols = spec.input_size[0] // stride, spec.input_size[1] // stride
        col0, row0 = np.clip((keypoints[0] / stride).astype(int), 1, [cols - 2, rows - 2])
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                row = level_starts[level] + ((row0 + dr) * cols + col0 + dc) * spec.num_anchors
                noisy = keypoints + rng.normal(0.0, 0.5, keypoints.shape)
                _encode(raw, tables, row, noisy)
                raw[row, CONF_CHANNEL] = 4.0 if dr == dc == 0 else 1.0
                raw[row, classes] = -4.0
                raw[row, CLASS_CHANNEL + class_id] = 5.0
                raw[row, direct_channel(spec.num_classes) :] = direct[0, : spec.num_direct_channels]
    return raw.astype(np.float32), letterbox
