"""A Kinect-like colour camera for table-top renders: optics, sensor and image processing.

In the order light goes through a camera: slight defocus and now and then motion blur,
vignetting and exposure, white balance, shot and read noise, a Bayer mosaic
demosaiced again (colour fringes at edges), saturation and gamma, then a JPEG round
trip. The ranges come from the real Occluded-LINEMOD (Kinect v1) frames, which are
darker (mean grey level ~80) and less saturated than plain renders, sharp to about a
pixel, with little noise in flat regions (~0.7 grey levels after a 1-pixel blur,
correlated between neighbouring pixels and channels: demosaicing).
"""

from __future__ import annotations

import cv2
import numpy as np

from .compositing import NoiseBank


def _motion_kernel(length: float, angle: float) -> np.ndarray:
    """(k, k) float32 kernel of a straight blur ``length`` px long at ``angle`` radians."""
    size = int(np.ceil(length)) | 1
    kernel = np.zeros((size, size), np.float32)
    c = (size - 1) / 2
    dx, dy = 0.5 * (length - 1) * np.cos(angle), 0.5 * (length - 1) * np.sin(angle)
    cv2.line(
        kernel,
        (int(round(c - dx)), int(round(c - dy))),
        (int(round(c + dx)), int(round(c + dy))),
        1.0,
        1,
        cv2.LINE_AA,
    )
    return kernel / kernel.sum()


def _bayer_round_trip(image: np.ndarray) -> np.ndarray:
    """The RGB image sampled through an RGGB Bayer mosaic and demosaiced again."""
    h, w = image.shape[:2]
    mosaic = np.empty((h, w), np.uint8)
    mosaic[0::2, 0::2] = image[0::2, 0::2, 0]
    mosaic[0::2, 1::2] = image[0::2, 1::2, 1]
    mosaic[1::2, 0::2] = image[1::2, 0::2, 1]
    mosaic[1::2, 1::2] = image[1::2, 1::2, 2]
    # OpenCV names Bayer patterns by the second row's first two pixels: RGGB is "BG".
    return cv2.cvtColor(mosaic, cv2.COLOR_BayerBG2RGB)


class Sensor:
    """Camera effects on (H, W, 3) uint8 RGB images of one size.

    Args:
        size: (width, height) px.
        seed: seed of the noise field (``compositing.NoiseBank``).
    """

    def __init__(self, size: tuple[int, int], seed: int) -> None:
        width, height = size
        self.noise = NoiseBank(size, seed)
        y, x = np.mgrid[0:height, 0:width].astype(np.float32)
        radius2 = ((x - width / 2) ** 2 + (y - height / 2) ** 2) / (
            (width / 2) ** 2 + (height / 2) ** 2
        )  # 0 at the centre, 1 in the corners
        self.radius2 = np.repeat(radius2[:, :, None], 3, axis=2)  # (H, W, 3) float32
        self.ones = np.ones_like(self.radius2)

    def __call__(self, rng: np.random.Generator, image: np.ndarray) -> np.ndarray:
        """The image as the camera would record it (a new array)."""
        sigma = rng.uniform(0.0, 0.65)
        out = cv2.GaussianBlur(image, (0, 0), sigma) if sigma > 0.3 else image
        if rng.random() < 0.15:
            kernel = _motion_kernel(rng.uniform(2.0, 5.0), rng.uniform(0, np.pi))
            out = cv2.filter2D(out, -1, kernel)
        # Exposure, white balance and vignetting multiply the light.
        gain = rng.uniform(0.6, 1.1) * np.exp(rng.normal(0.0, 0.07, 3))
        levels = np.arange(256, dtype=np.float64)[:, None] * gain  # (256, 3) per channel
        out = cv2.LUT(out, np.clip(np.rint(levels), 0, 255).astype(np.uint8).reshape(256, 1, 3))
        falloff = cv2.scaleAdd(self.radius2, -rng.uniform(0.0, 0.4), self.ones)
        out = cv2.multiply(out, falloff, dtype=cv2.CV_8U)
        # Shot noise grows with the square root of the signal, read noise does not.
        sd = rng.uniform(0.5, 3.0) + rng.uniform(0.0, 0.3) * np.sqrt(np.arange(256))
        spread = cv2.LUT(out, sd.astype(np.float32).reshape(256, 1))  # (H, W, 3) float32
        out = cv2.add(out, cv2.multiply(spread, self.noise.window(rng)), dtype=cv2.CV_8U)
        if rng.random() < 0.5:
            out = _bayer_round_trip(out)
        out = self._tone(rng, out)
        if rng.random() < 0.5:
            quality = int(rng.integers(50, 96))
            _, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, quality])
            out = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)  # channel order is kept as is
        return out

    @staticmethod
    def _tone(rng: np.random.Generator, image: np.ndarray) -> np.ndarray:
        """Saturation (0.45-1.0 times) and gamma (0.85-1.2) of the camera's processing."""
        grey = cv2.cvtColor(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY), cv2.COLOR_GRAY2RGB)
        saturation = rng.uniform(0.45, 1.0)
        mixed = cv2.addWeighted(image, saturation, grey, 1.0 - saturation, 0.0)
        levels = 255.0 * (np.arange(256) / 255.0) ** rng.uniform(0.85, 1.2)
        return cv2.LUT(mixed, np.clip(np.rint(levels), 0, 255).astype(np.uint8))
