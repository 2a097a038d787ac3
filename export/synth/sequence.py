"""Camera sequences of a still table-top scene: one scene, a camera moving smoothly around it.

A sequence is one scene folder of a synth dataset, like a recorded video of a static
scene (LM-O's test scene is one). The scene, its lighting and background are drawn once;
the camera orbits the point the scene's camera looked at, at a steady azimuth rate, while
its elevation and distance swing slowly and smoothly within the configured ranges. Each
frame re-expresses the scene in that frame's camera (``seen_from``); the sensor effects
(noise, blur, colour) stay per frame.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .renderer import RoomLighting
from .scene import Placed
from .tabletop import TabletopConfig, TabletopScene, orbit_camera, sample_roll

#: (min, max) degrees the azimuth turns per frame, either way round.
AZIMUTH_RATE_DEG = (0.3, 1.2)
#: Largest swing of the elevation (degrees) and of the distance (fraction of its centre).
ELEVATION_SWING_DEG = 10.0
DISTANCE_SWING = 0.12
#: Frames per full swing of the elevation and of the distance (10 s and ~7 s at 30 fps),
#: so that the motion per frame does not depend on the sequence's length.
ELEVATION_PERIOD = 300
DISTANCE_PERIOD = 200


@dataclass(frozen=True)
class CameraPath:
    """A smooth camera motion around a table point.

    Attributes:
        target: (3,) mm table-frame point the camera looks at.
        azimuth: (start rad, rad per frame).
        elevation: (centre rad, swing rad, phase rad), one swing per ``ELEVATION_PERIOD``.
        distance: (centre mm, swing mm, phase rad), one swing per ``DISTANCE_PERIOD``.
        roll: rad, constant.
    """

    target: np.ndarray
    azimuth: tuple[float, float]
    elevation: tuple[float, float, float]
    distance: tuple[float, float, float]
    roll: float

    def camera(self, frame: int) -> tuple[np.ndarray, np.ndarray]:
        """Table -> camera transform (R (3, 3), t (3,) mm) at ``frame`` (0-based)."""
        e = 2 * np.pi * frame / ELEVATION_PERIOD + self.elevation[2]
        d = 2 * np.pi * frame / DISTANCE_PERIOD + self.distance[2]
        elevation = self.elevation[0] + self.elevation[1] * np.sin(e)
        distance = self.distance[0] + self.distance[1] * np.sin(d)
        azimuth = self.azimuth[0] + self.azimuth[1] * frame
        return orbit_camera(self.target, azimuth, elevation, distance, self.roll)


def _swing(rng: np.random.Generator, low: float, high: float, most: float) -> tuple[float, float]:
    """(centre, swing) with centre +- swing inside [low, high] and swing <= most."""
    swing = min(most, 0.5 * (high - low)) * rng.uniform(0.5, 1.0)
    return float(rng.uniform(low + swing, high - swing)), float(swing)


def sample_camera_path(
    rng: np.random.Generator, cfg: TabletopConfig, target: np.ndarray
) -> CameraPath:
    """A random smooth path of cameras looking at ``target`` (3,) mm, within ``cfg``'s
    elevation and distance ranges, with ``cfg``'s roll."""
    low, high = np.radians(cfg.elevation_deg)
    elevation = _swing(rng, low, high, np.radians(ELEVATION_SWING_DEG))
    d_low, d_high = cfg.distance_mm
    distance = _swing(rng, d_low, d_high, DISTANCE_SWING * 0.5 * (d_low + d_high))
    rate = np.radians(rng.uniform(*AZIMUTH_RATE_DEG)) * rng.choice([-1.0, 1.0])
    phases = rng.uniform(0, 2 * np.pi, 2)
    return CameraPath(
        np.asarray(target, np.float64),
        (float(rng.uniform(0, 2 * np.pi)), float(rate)),
        (*elevation, float(phases[0])),
        (*distance, float(phases[1])),
        sample_roll(rng, cfg),
    )


def seen_from(
    scene: TabletopScene, light: RoomLighting, R_wc: np.ndarray, t_wc: np.ndarray
) -> tuple[list[Placed], RoomLighting]:
    """The scene's items and lights (drawn in its own camera) in the camera of the table
    -> camera transform ``R_wc`` (3, 3), ``t_wc`` (3,) mm."""
    R = R_wc @ scene.R_wc.T  # old camera -> new camera
    t = t_wc - R @ scene.t_wc
    placed = [
        Placed(
            replace(p.item, R=R @ p.item.R, t=R @ p.item.t + t),
            R @ p.centre + t,
            p.radius,
            p.obj_id,
        )
        for p in scene.placed
    ]
    moved = replace(light, directions=light.directions @ R.T, up=R @ light.up)
    return placed, moved
