"""Surface textures for the table, walls and distractors: photos and procedural patterns.

A TextureBank holds square RGB layers (photos resized to the layer size, then procedural
ones: plain, wood grain, mottled noise, printed squares), uploaded once into the
renderer's texture array. A Material says how one draw uses them: which layer, and an
affine map from the surface's texture coordinates (mm) to texture space, which makes a
random crop (offset), scale, stretch and rotation of the layer; the mirrored repeat in
the shader hides the tiling seams.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from .renderer import Material

#: Side (px) of every texture layer.
LAYER_SIZE = 1024


def _smooth_noise(rng: np.random.Generator, size: int, cells: int) -> np.ndarray:
    """(size, size) float32 noise in about [0, 1], smooth over size / cells px."""
    coarse = rng.random((cells, cells)).astype(np.float32)
    return cv2.resize(coarse, (size, size), interpolation=cv2.INTER_CUBIC)


def _plain(rng: np.random.Generator, size: int) -> np.ndarray:
    grain = 0.96 + 0.04 * _smooth_noise(rng, size, 64) + rng.normal(0, 0.01, (size, size))
    return np.repeat(grain[:, :, None], 3, axis=2)


def _stretched_noise(rng: np.random.Generator, size: int, cells: tuple[int, int]) -> np.ndarray:
    """(size, size) float32 noise in about [0, 1] with (rows, columns) cells: streaks."""
    coarse = rng.random(cells).astype(np.float32)
    return cv2.resize(coarse, (size, size), interpolation=cv2.INTER_CUBIC)


def _wood(rng: np.random.Generator, size: int) -> np.ndarray:
    """Planks of wood grain along x: warped growth lines and fine streaks."""
    y = np.mgrid[0:size, 0:size][0].astype(np.float32) / size
    warp = 0.6 * _stretched_noise(rng, size, (12, 3)) + 0.1 * _stretched_noise(rng, size, (60, 8))
    lines = 0.5 + 0.5 * np.cos(2 * np.pi * rng.uniform(10, 40) * (y + 0.08 * warp))
    streaks = _stretched_noise(rng, size, (300, 6))
    tone = 0.62 + 0.2 * lines**4 + 0.18 * streaks
    planks = int(rng.integers(1, 5))  # darker seams between planks
    seam = np.abs(((y * planks) % 1.0) - 0.5) > 0.497
    tone = np.where(seam, 0.35, tone)
    base = np.array([0.74, 0.52, 0.32]) * rng.uniform(0.6, 1.25) * rng.uniform(0.9, 1.1, 3)
    return tone[:, :, None] * base


def _mottled(rng: np.random.Generator, size: int) -> np.ndarray:
    tone = sum(w * _smooth_noise(rng, size, c) for w, c in ((0.5, 8), (0.3, 32), (0.2, 128)))
    colour = rng.uniform(0.4, 1.0, 3)
    return (0.5 + 0.5 * tone)[:, :, None] * colour


def _printed_squares(rng: np.random.Generator, size: int) -> np.ndarray:
    """White sheet with a grid of random black-and-white square patterns."""
    cells = int(rng.integers(6, 16))
    bits = rng.random((cells * 4, cells * 4)) < 0.5
    bits[0::4] = bits[3::4] = bits[:, 0::4] = bits[:, 3::4] = False  # white rows between
    bits[1::4, 1::4] |= True  # every pattern has a dark corner cell
    image = np.where(bits, 0.08, 0.95).astype(np.float32)
    image = cv2.resize(image, (size, size), interpolation=cv2.INTER_NEAREST)
    return np.repeat(image[:, :, None], 3, axis=2)


_PROCEDURAL = (_plain, _wood, _wood, _mottled, _mottled, _printed_squares)


@functools.lru_cache(maxsize=2)
def procedural_layers(seed: int, size: int = LAYER_SIZE) -> tuple[np.ndarray, ...]:
    """The procedural layers (size, size, 3) uint8 RGB, the plain one first (read-only;
    cached: every renderer of a process shares them)."""
    rng = np.random.default_rng([seed, 7])
    layers = tuple(
        np.clip(np.rint(255 * make(rng, size)), 0, 255).astype(np.uint8) for make in _PROCEDURAL
    )
    for layer in layers:
        layer.flags.writeable = False
    return layers


class TextureBank:
    """Texture layers (photos, then procedural) and random materials using them.

    Args:
        photos: RGB uint8 photos (any size; resized to squares).
        seed: seed of the procedural layers.
        size: px, side of every layer.
    """

    def __init__(self, photos: list[np.ndarray], seed: int, size: int = LAYER_SIZE) -> None:
        square = [cv2.resize(p, (size, size), interpolation=cv2.INTER_AREA) for p in photos]
        procedural = procedural_layers(seed, size)
        self.layers = np.stack([*square, *procedural])
        self.photo_layers = list(range(len(square)))
        self.plain_layer = len(square)
        self.procedural_layers = list(range(len(square) + 1, len(self.layers)))

    def _transform(self, rng: np.random.Generator, period_mm: tuple[float, float]) -> np.ndarray:
        """(2, 3) mm -> texture space: a random rotation, a period in mm (one layer width)
        drawn log-uniformly from ``period_mm`` with a slight stretch, and a random offset."""
        period = np.exp(rng.uniform(*np.log(period_mm))) * np.exp(rng.normal(0, 0.15, 2))
        angle = rng.uniform(0, 2 * np.pi)
        c, s = np.cos(angle), np.sin(angle)
        linear = np.array([[c, -s], [s, c]]) / period[:, None]
        return np.c_[linear, rng.uniform(0, 2, 2)]

    def surface(
        self,
        rng: np.random.Generator,
        period_mm: tuple[float, float],
        photo_fraction: float,
        plain_fraction: float,
        gloss: tuple[float, float] = (0.0, 0.3),
    ) -> tuple[Material, np.ndarray]:
        """A random material and its tint (3,).

        Photos (when there are any) with probability ``photo_fraction``, plain colour with
        ``plain_fraction``, else a procedural pattern; photos get a mild tint, plain
        surfaces a random colour. ``gloss`` is the range of specular strength.
        """
        roll = rng.random()
        if self.photo_layers and roll < photo_fraction:
            layer = self.photo_layers[int(rng.integers(len(self.photo_layers)))]
            tint = rng.uniform(0.75, 1.1) * rng.uniform(0.85, 1.15, 3)
        elif roll < photo_fraction + plain_fraction or not self.procedural_layers:
            layer = self.plain_layer
            tint = rng.uniform(0.08, 1.0, 3) * rng.uniform(0.5, 1.0)
        else:
            layer = self.procedural_layers[int(rng.integers(len(self.procedural_layers)))]
            tint = rng.uniform(0.7, 1.1) * rng.uniform(0.85, 1.15, 3)
        material = Material(
            layer,
            self._transform(rng, period_mm),
            specular=float(rng.uniform(*gloss)),
            shininess=float(np.exp(rng.uniform(np.log(4), np.log(80)))),
        )
        return material, np.clip(tint, 0.0, 1.3)
