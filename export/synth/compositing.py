"""Put the rendering over a background and imitate a real camera (jitter, blur, noise)."""

from __future__ import annotations

import cv2
import numpy as np


def composite(render: np.ndarray, labels: np.ndarray, background: np.ndarray) -> np.ndarray:
    """Rendered pixels (H, W, 3) where labels (H, W) > 0, the background elsewhere.

    Writes into ``background`` (a fresh crop) and returns it.
    """
    return cv2.copyTo(render, labels, background)  # copies where labels != 0


class NoiseBank:
    """Unit Gaussian noise, drawn once, of twice the image size; each image takes a window
    at a random offset (drawing fresh noise per image cost more than everything else here).

    Args:
        size: (width, height) px of the images.
        seed: seed of the noise field.
    """

    def __init__(self, size: tuple[int, int], seed: int) -> None:
        width, height = size
        rng = np.random.default_rng(seed)
        self.field = rng.standard_normal((2 * height, 2 * width, 3), dtype=np.float32)
        self.field.flags.writeable = False
        self.size = size

    def window(self, rng: np.random.Generator) -> np.ndarray:
        """(H, W, 3) float32 unit noise: a read-only view into the field."""
        width, height = self.size
        x0, y0 = int(rng.integers(0, width + 1)), int(rng.integers(0, height + 1))
        return self.field[y0 : y0 + height, x0 : x0 + width]

    def sample(self, rng: np.random.Generator, sd: float) -> np.ndarray:
        """(H, W, 3) float32 noise with standard deviation ``sd``."""
        return self.window(rng) * np.float32(sd)


def camera_effects(rng: np.random.Generator, image: np.ndarray, noise: NoiseBank) -> np.ndarray:
    """Colour jitter, slight defocus blur and sensor noise on an RGB uint8 image (H, W, 3)."""
    gain = rng.uniform(0.85, 1.15) * rng.uniform(0.92, 1.08, size=3)
    offset = rng.uniform(-15, 15)
    levels = np.arange(256, dtype=np.float64)[:, None] * gain + offset  # (256, 3) per channel
    out = cv2.LUT(image, np.clip(np.rint(levels), 0, 255).astype(np.uint8).reshape(256, 1, 3))
    sigma = rng.uniform(0.0, 1.2)
    if sigma > 0.3:
        out = cv2.GaussianBlur(out, (0, 0), sigma)
    noise_sd = rng.uniform(0.0, 6.0)
    if noise_sd > 0.5:
        out = cv2.add(out, noise.sample(rng, noise_sd), dtype=cv2.CV_8U)
    return out
