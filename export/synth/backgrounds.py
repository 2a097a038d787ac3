"""Background images: random crops, scales and flips of photos, or procedural ones."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from bislim6d.runtime.bop import IMAGE_SUFFIXES
from bislim6d.runtime.errors import DatasetError, ImageReadError


def find_backgrounds(folder: Path) -> list[Path]:
    """Image files directly in (or below) a folder; error when there are none."""
    if not folder.is_dir():
        raise DatasetError(f"{folder}: backgrounds folder not found")
    paths = sorted(p for p in folder.rglob("*") if p.suffix.lower() in IMAGE_SUFFIXES)
    if not paths:
        raise DatasetError(
            f"{folder}: no images ({', '.join(IMAGE_SUFFIXES)}) in the backgrounds folder"
        )
    return paths


def load_backgrounds(paths: list[Path], size: tuple[int, int]) -> list[np.ndarray]:
    """Decode backgrounds as RGB uint8, shrunk so the short side is at most 2x the output's."""
    width, height = size
    images = []
    for path in paths:
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            raise ImageReadError(f"{path}: could not decode this background image")
        scale = 2 * min(width, height) / min(image.shape[:2])
        if scale < 1:
            image = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        images.append(cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
    return images


def random_crop(rng: np.random.Generator, image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Random crop (35-100% of the largest with the output's aspect), resized, maybe mirrored."""
    width, height = size
    h, w = image.shape[:2]
    largest = min(w / width, h / height)
    scale = largest * rng.uniform(0.35, 1.0)
    cw, ch = max(1, int(width * scale)), max(1, int(height * scale))
    x0, y0 = int(rng.integers(0, w - cw + 1)), int(rng.integers(0, h - ch + 1))
    crop = cv2.resize(
        image[y0 : y0 + ch, x0 : x0 + cw], (width, height), interpolation=cv2.INTER_LINEAR
    )
    return cv2.flip(crop, 1) if rng.random() < 0.5 else crop


def procedural_background(rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    """Smooth random colour field with texture noise and a few random shapes, RGB uint8."""
    width, height = size
    coarse = rng.uniform(0, 255, size=(int(rng.integers(2, 8)), int(rng.integers(2, 8)), 3))
    image = cv2.resize(coarse.astype(np.float32), (width, height), interpolation=cv2.INTER_CUBIC)
    fine = rng.normal(0, rng.uniform(2, 20), size=(height // 4, width // 4, 3)).astype(np.float32)
    image += cv2.resize(fine, (width, height), interpolation=cv2.INTER_LINEAR)
    canvas = np.clip(image, 0, 255).astype(np.uint8)
    for _ in range(int(rng.integers(0, 12))):
        colour = tuple(int(c) for c in rng.integers(0, 256, 3))
        p, q = rng.integers(0, (width, height)), rng.integers(0, (width, height))
        if rng.random() < 0.5:
            cv2.rectangle(canvas, tuple(int(a) for a in p), tuple(int(a) for a in q), colour, -1)
        else:
            cv2.line(
                canvas,
                tuple(int(a) for a in p),
                tuple(int(a) for a in q),
                colour,
                int(rng.integers(1, 12)),
            )
    return canvas


class BackgroundSource:
    """Draws backgrounds: crops of the given photos, procedural when there are none."""

    def __init__(self, images: list[np.ndarray], size: tuple[int, int]) -> None:
        self.images, self.size = images, size

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """(H, W, 3) uint8 RGB background."""
        if not self.images:
            return procedural_background(rng, self.size)
        return random_crop(rng, self.images[int(rng.integers(len(self.images)))], self.size)
