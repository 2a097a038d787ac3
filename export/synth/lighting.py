"""Random lighting: ambient + one directional light with a random colour temperature."""

from __future__ import annotations

import numpy as np

from .renderer import Lighting

# Approximate linear-RGB colour of a black body, normalised to a maximum of 1.
_KELVIN = np.array([2000, 3000, 4000, 5000, 6500, 8000, 10000], np.float64)
_KELVIN_RGB = np.array(
    [
        [1.00, 0.54, 0.17],
        [1.00, 0.71, 0.42],
        [1.00, 0.82, 0.64],
        [1.00, 0.89, 0.81],
        [1.00, 0.97, 0.98],
        [0.89, 0.92, 1.00],
        [0.79, 0.86, 1.00],
    ]
)


def temperature_rgb(kelvin: float) -> np.ndarray:
    """RGB (3,) of a black body at ``kelvin`` (2000..10000 K), unit mean."""
    rgb = np.array([np.interp(kelvin, _KELVIN, _KELVIN_RGB[:, c]) for c in range(3)])
    return rgb / rgb.mean()


def sample_lighting(rng: np.random.Generator) -> Lighting:
    """A light from the camera's side of the scene, 2700-8000 K, random strength and gloss."""
    direction = rng.normal(size=3)
    direction[2] = -abs(direction[2]) - 0.3  # towards the camera (negative z)
    direction /= np.linalg.norm(direction)
    colour = temperature_rgb(rng.uniform(2700, 8000))
    ambient = rng.uniform(0.25, 0.6) * temperature_rgb(rng.uniform(4000, 8000))
    return Lighting(
        direction=direction,
        color=rng.uniform(0.45, 0.95) * colour,
        ambient=ambient,
        specular=float(rng.uniform(0.0, 0.35)),
        shininess=float(rng.uniform(5, 60)),
    )
