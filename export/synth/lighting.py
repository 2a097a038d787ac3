"""Random lighting: ambient + one directional light with a random colour temperature
(``float`` scenes), or room light over a table: 1-3 lights from above, the first casting
shadows, and ambient brighter from above than from below (``tabletop`` scenes)."""

from __future__ import annotations

import numpy as np

from .renderer import Lighting, RoomLighting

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


def _from_above(rng: np.random.Generator, elevation_deg: tuple[float, float]) -> np.ndarray:
    """Unit vector (3,) in the table frame (z up) at a random azimuth and elevation."""
    azimuth = rng.uniform(0, 2 * np.pi)
    elevation = np.radians(rng.uniform(*elevation_deg))
    return np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ]
    )


def sample_room_lighting(rng: np.random.Generator, R_wc: np.ndarray) -> RoomLighting:
    """Room light over a table, in the camera frame of the table -> camera rotation R_wc (3, 3).

    A main light 30-88 deg above the table (2700-6500 K, strength 0.45-1.0) casting soft
    shadows (penumbra 2-30 mm), 0-2 weaker fill lights from anywhere above 10 deg, and
    ambient 0.2-0.55 from above, 30-80% of that from below.
    """
    count = 1 + int(rng.integers(0, 3))
    directions = [_from_above(rng, (30.0, 88.0))]
    strength = rng.uniform(0.45, 1.0)
    colors = [strength * temperature_rgb(rng.uniform(2700, 6500))]
    for _ in range(count - 1):
        directions.append(_from_above(rng, (10.0, 88.0)))
        colors.append(strength * rng.uniform(0.1, 0.45) * temperature_rgb(rng.uniform(2700, 8000)))
    ambient_up = rng.uniform(0.2, 0.55) * temperature_rgb(rng.uniform(3500, 8000))
    return RoomLighting(
        directions=np.array(directions) @ R_wc.T,
        colors=np.array(colors),
        ambient_up=ambient_up,
        ambient_down=rng.uniform(0.3, 0.8) * ambient_up,
        up=R_wc[:, 2].copy(),
        penumbra_mm=float(np.exp(rng.uniform(np.log(2.0), np.log(30.0)))),
    )
