"""A grid of augmented training samples with their target keypoints drawn, to look at."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bislim6d.runtime.draw import colour, draw_box
from bislim6d.runtime.results import write_image_atomic

from .data import PoseDataset


def augmentation_grid(
    dataset: PoseDataset, count: int, columns: int = 4, seed: int = 0
) -> np.ndarray:
    """(rows * H, columns * W, 3) uint8 BGR mosaic of ``count`` augmented samples.

    Each sample shows the network input with the 3D box of every target drawn from its
    9 keypoints, so a warp that broke the image/pose agreement is visible at once.
    """
    picks = np.random.default_rng(seed).choice(
        len(dataset), size=count, replace=count > len(dataset)
    )
    H, W = dataset.input_size
    rows = -(-count // columns)
    mosaic = np.zeros((rows * H, columns * W, 3), np.uint8)
    for n, index in enumerate(picks):
        image, keypoints, classes, _ = dataset[int(index)]
        tile = np.ascontiguousarray(
            (image.numpy().transpose(1, 2, 0)[:, :, ::-1] * 255).astype(np.uint8)
        )
        for kp, c in zip(keypoints, classes, strict=True):
            draw_box(tile, kp, colour(int(c)), thickness=1)
        r, col = divmod(n, columns)
        mosaic[r * H : (r + 1) * H, col * W : (col + 1) * W] = tile
    return mosaic


def write_augmentation_grid(dataset: PoseDataset, count: int, path: Path) -> None:
    """Write the mosaic of ``augmentation_grid`` as an image file (atomically)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    write_image_atomic(path, augmentation_grid(dataset, count))
