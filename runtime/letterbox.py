"""Letterboxing: fit an image into the network input keeping its aspect ratio.

The image is resized by one scale ``s = min(H / h, W / w)`` to ``(round(h s), round(w s))``,
centred on an (H, W) canvas and the border filled with the pad value. Pixel coordinates
follow OpenCV's convention (pixel centres at integers) and its resize's half-pixel
alignment, so a point at original pixel ``x`` lands at ``(x + 0.5) sx - 0.5 + pad_x`` with
``sx = new_w / w`` (likewise for y), and ``Letterbox.to_original`` inverts this exactly.
The torch side builds its training targets with the same ``Letterbox.to_input``.
``Letterbox.shifted`` moves the image inside the canvas (test-time augmentation); what
then falls outside the canvas is cut.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from .contract import DEFAULT_PAD_VALUE


@dataclass(frozen=True)
class Letterbox:
    """The mapping between original image pixels and letterboxed input pixels.

    Attributes:
        image_size: (h, w) px of the original image.
        input_size: (H, W) px of the network input.
        resized: (new_h, new_w) px of the scaled image inside the input.
        offset: (pad_top, pad_left) px of the scaled image inside the input.
    """

    image_size: tuple[int, int]
    input_size: tuple[int, int]
    resized: tuple[int, int]
    offset: tuple[int, int]

    @classmethod
    def fit(cls, image_size: tuple[int, int], input_size: tuple[int, int]) -> Letterbox:
        """The letterbox of an (h, w) image into an (H, W) input."""
        h, w = (int(v) for v in image_size)
        H, W = (int(v) for v in input_size)
        scale = min(H / h, W / w)
        new_h, new_w = max(1, round(h * scale)), max(1, round(w * scale))
        return cls((h, w), (H, W), (new_h, new_w), ((H - new_h) // 2, (W - new_w) // 2))

    def shifted(self, dx: int, dy: int) -> Letterbox:
        """The same letterbox with the image moved by (dx, dy) input px inside the canvas."""
        return replace(self, offset=(self.offset[0] + int(dy), self.offset[1] + int(dx)))

    @property
    def scale_xy(self) -> np.ndarray:
        """(2,) per-axis scale (sx, sy) from original to input pixels."""
        return np.array(
            [self.resized[1] / self.image_size[1], self.resized[0] / self.image_size[0]]
        )

    @property
    def offset_xy(self) -> np.ndarray:
        """(2,) (pad_left, pad_top) px."""
        return np.array([self.offset[1], self.offset[0]], np.float64)

    def to_input(self, points: np.ndarray) -> np.ndarray:
        """Original pixels (..., 2) -> letterboxed input pixels (..., 2), float64."""
        points = np.asarray(points, np.float64)
        return (points + 0.5) * self.scale_xy - 0.5 + self.offset_xy

    def to_original(self, points: np.ndarray) -> np.ndarray:
        """Letterboxed input pixels (..., 2) -> original pixels (..., 2), float64."""
        points = np.asarray(points, np.float64)
        return (points - self.offset_xy + 0.5) / self.scale_xy - 0.5

    def apply(self, image: np.ndarray, pad_value: int = DEFAULT_PAD_VALUE) -> np.ndarray:
        """Letterbox an (h, w, 3) uint8 image into an (H, W, 3) uint8 canvas.

        Parts of the resized image that the offset puts outside the canvas are cut.
        """
        if image.shape[:2] != self.image_size:
            raise ValueError(f"image is {image.shape[:2]}, letterbox made for {self.image_size}")
        H, W = self.input_size
        canvas = np.full((H, W, image.shape[2]), pad_value, np.uint8)
        new_h, new_w = self.resized
        if (new_h, new_w) == self.image_size:
            resized = image
        else:
            resized = cv2.resize(image, (new_w, new_h), interpolation=cv2.INTER_LINEAR)
        rows, src_rows = _overlap(self.offset[0], new_h, H)
        cols, src_cols = _overlap(self.offset[1], new_w, W)
        canvas[rows, cols] = resized[src_rows, src_cols]
        return canvas


def _overlap(offset: int, length: int, limit: int) -> tuple[slice, slice]:
    """Canvas and source slices of a span of ``length`` px placed at ``offset`` in [0, limit)."""
    start = max(offset, 0)
    stop = max(start, min(offset + length, limit))
    return slice(start, stop), slice(start - offset, stop - offset)


def input_tensor(canvas: np.ndarray) -> np.ndarray:
    """Letterboxed BGR uint8 canvas (H, W, 3) -> network input (1, 3, H, W) float32 RGB in [0, 1].

    BGR -> RGB, HWC -> CHW and / 255 happen in one pass per channel plane, written into
    the output (no intermediate float copies).
    """
    tensor = np.empty((1, 3, *canvas.shape[:2]), np.float32)
    for channel in range(3):
        np.multiply(canvas[:, :, 2 - channel], np.float32(1.0 / 255.0), out=tensor[0, channel])
    return tensor
