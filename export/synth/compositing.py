"""Put the rendering over a background and imitate a real camera (jitter, blur, noise)."""

from __future__ import annotations

import cv2
import numpy as np


def composite(render: np.ndarray, labels: np.ndarray, background: np.ndarray) -> np.ndarray:
    """Rendered pixels (H, W, 3) where labels (H, W) > 0, the background elsewhere."""
    out = background.copy()
    drawn = labels > 0
    out[drawn] = render[drawn]
    return out


def camera_effects(rng: np.random.Generator, image: np.ndarray) -> np.ndarray:
    """Colour jitter, slight defocus blur and sensor noise on an RGB uint8 image (H, W, 3)."""
    gain = rng.uniform(0.85, 1.15) * rng.uniform(0.92, 1.08, size=3)
    offset = rng.uniform(-15, 15)
    out = image.astype(np.float32) * gain.astype(np.float32) + np.float32(offset)
    sigma = rng.uniform(0.0, 1.2)
    if sigma > 0.3:
        out = cv2.GaussianBlur(out, (0, 0), sigma)
    noise_sd = rng.uniform(0.0, 6.0)
    if noise_sd > 0.5:
        noise = np.empty_like(out)
        cv2.setRNGSeed(int(rng.integers(2**31)))  # OpenCV's generator is much faster here
        cv2.randn(noise, 0.0, noise_sd)
        out += noise
    return np.clip(out, 0, 255).astype(np.uint8)
