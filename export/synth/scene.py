"""Random multi-object scenes: poses covering the view sphere, LM-O-like distances, objects
anywhere in (and partly outside) the frame, non-overlapping in 3D, often overlapping in 2D,
plus primitive distractors, some placed as occluders in front of objects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import backproject, look_at_rotation, random_rotation, rotation_between
from .objects import SynthObject
from .primitives import PRIMITIVES
from .renderer import DISTRACTOR_LABEL, DrawItem

_UP = np.array([0.0, 0.0, 1.0])  # LM-O models stand on the table with +z up
_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class SceneConfig:
    """How scenes are drawn.

    Attributes:
        objects_per_image: (min, max) object instances per image.
        distance_mm: (min, max) camera distance of an object's centre.
        typical_distance_mm: where most distances fall (a normal about it, 3/4 of the mass).
        distractors: (min, max) primitive distractors per image.
        frame_margin: objects' centres may fall this fraction of the image size outside it
            (uniform over the image, or scattered about a previous object and clipped).
        upright_fraction: share of poses seen from the upper hemisphere (elevation -15..90
            deg, image roughly upright); the rest are uniform over all rotations.
        cluster_fraction: chance that an object is placed next to a previous one in the
            image (so objects occlude each other).
    """

    objects_per_image: tuple[int, int] = (3, 8)
    distance_mm: tuple[float, float] = (350.0, 1500.0)
    typical_distance_mm: float = 1000.0
    distractors: tuple[int, int] = (0, 4)
    frame_margin: float = 0.05
    upright_fraction: float = 0.75
    cluster_fraction: float = 0.5


@dataclass
class Placed:
    """A drawn item with its bounding sphere in the camera frame (centre (3,) mm, radius mm)."""

    item: DrawItem
    centre: np.ndarray
    radius: float
    obj_id: int | None  # None for distractors


def sample_distance(rng: np.random.Generator, cfg: SceneConfig) -> float:
    """Camera distance (mm): 3/4 from a normal about the typical distance, 1/4 uniform."""
    lo, hi = cfg.distance_mm
    if rng.random() < 0.25:
        return float(rng.uniform(lo, hi))
    mean, sd = np.clip(cfg.typical_distance_mm, lo, hi), (hi - lo) / 5.75
    return float(np.clip(rng.normal(mean, sd), lo, hi))


def sample_view_rotation(rng: np.random.Generator, cfg: SceneConfig) -> np.ndarray:
    """Rotation (3, 3) model -> camera for an object straight ahead of the camera."""
    if rng.random() >= cfg.upright_fraction:
        return random_rotation(rng)
    azimuth = rng.uniform(0, 2 * np.pi)
    elevation = np.arcsin(rng.uniform(np.sin(np.radians(-15)), 1.0))
    towards_camera = np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ]
    )
    roll = rng.normal(0.0, np.radians(15))
    return look_at_rotation(-towards_camera, _UP, roll)


def _fits(centre: np.ndarray, radius: float, placed: list[Placed]) -> bool:
    return all(np.linalg.norm(centre - p.centre) > radius + p.radius for p in placed)


def _pixel(rng, cfg, size, placed, K) -> tuple[float, float]:
    width, height = size
    objects = [p for p in placed if p.obj_id is not None]
    if objects and rng.random() < cfg.cluster_fraction:
        anchor = objects[rng.integers(len(objects))]
        u, v, w = K @ anchor.centre
        spread = K[0, 0] * anchor.radius / anchor.centre[2]
        u, v = u / w + rng.normal(0, spread), v / w + rng.normal(0, spread)
    else:
        m = cfg.frame_margin
        u, v = rng.uniform(-m * width, (1 + m) * width), rng.uniform(-m * height, (1 + m) * height)
    m = cfg.frame_margin
    return float(np.clip(u, -m * width, (1 + m) * width)), float(
        np.clip(v, -m * height, (1 + m) * height)
    )


def _place_object(rng, cfg, obj: SynthObject, label: int, K, size, placed) -> Placed | None:
    for _ in range(20):
        z = sample_distance(rng, cfg)
        centre = backproject(*_pixel(rng, cfg, size, placed, K), z, K)
        if _fits(centre, obj.radius, placed):
            R = rotation_between(_Z, centre) @ sample_view_rotation(rng, cfg)
            item = DrawItem(str(obj.obj_id), R, centre - R @ obj.centre, label)
            return Placed(item, centre, obj.radius, obj.obj_id)
    return None


def _place_distractor(rng, cfg, K, size, placed) -> Placed | None:
    kind = list(PRIMITIVES)[rng.integers(len(PRIMITIVES))]
    scale = rng.uniform(20, 120, size=3) if kind != "sphere" else np.full(3, rng.uniform(20, 100))
    radius = 0.5 * float(np.linalg.norm(scale))
    objects = [p for p in placed if p.obj_id is not None]
    for _ in range(20):
        if objects and rng.random() < 0.5:  # an occluder between the camera and an object
            target = objects[rng.integers(len(objects))]
            centre = target.centre * rng.uniform(0.45, 0.85) + rng.normal(0, 0.5 * target.radius, 3)
        else:
            z = rng.uniform(0.8 * cfg.distance_mm[0], 1.1 * cfg.distance_mm[1])
            centre = backproject(rng.uniform(0, size[0]), rng.uniform(0, size[1]), z, K)
        if centre[2] > radius + 50 and _fits(centre, radius, placed):
            tint = np.clip(rng.uniform(0.1, 1.0, 3) * rng.uniform(0.5, 1.0), 0.05, 1.0)
            item = DrawItem(kind, random_rotation(rng), centre, DISTRACTOR_LABEL, scale, tint)
            return Placed(item, centre, radius, None)
    return None


def sample_scene(
    rng: np.random.Generator,
    cfg: SceneConfig,
    objects: list[SynthObject],
    K: np.ndarray,
    size: tuple[int, int],
) -> list[Placed]:
    """Objects (labels 1..n in order) and distractors of one random scene.

    Objects are drawn without replacement while there are enough distinct ones; an
    object that cannot be placed without touching another in 20 tries is left out.
    """
    count = int(rng.integers(cfg.objects_per_image[0], cfg.objects_per_image[1] + 1))
    replace = count > len(objects)
    chosen = rng.choice(len(objects), size=count, replace=replace)
    placed: list[Placed] = []
    for index in chosen:
        p = _place_object(rng, cfg, objects[index], len(placed) + 1, K, size, placed)
        if p is not None:
            placed.append(p)
    for _ in range(int(rng.integers(cfg.distractors[0], cfg.distractors[1] + 1))):
        p = _place_distractor(rng, cfg, K, size, placed)
        if p is not None:
            placed.append(p)
    return placed
