"""Table-top scenes: a random subset of the objects resting in a cluster on a textured table,
box, cylinder and ball distractors (and optional distractor meshes) around and among
them, sometimes a wall, seen from a camera on the upper hemisphere.

World (table) frame: origin on the table plane under the objects' cluster, z up, mm.
Objects stand upright (model +z up, as the LM-O meshes) with a random yaw, or now and
then lie on another stable side; footprints never overlap (``placement``). The camera
looks at a point near the cluster from a random azimuth, elevation and distance, with a
small roll. Everything is returned in the camera frame, ready to draw.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from bislim6d.runtime.ply import Mesh

from .geometry import look_at_rotation
from .objects import SynthObject
from .placement import (
    Footprint,
    RestPose,
    make_rest_pose,
    place_in_region,
    place_near,
    rest_poses,
    resting_transform,
    yaw_matrix,
)
from .renderer import DISTRACTOR_LABEL, DrawItem, Material
from .scene import Placed
from .textures import TextureBank

_CUBE = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
_LYING = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # model z -> table y


@dataclass(frozen=True)
class TabletopConfig:
    """How table-top scenes are drawn.

    Attributes:
        objects_per_image: (min, max) objects per image, distinct while there are enough.
        all_objects_fraction: extra chance that an image shows every object.
        side_fraction: chance that an object lies on another stable side.
        cluster_spread_mm: largest gap added between neighbouring objects (per image, a
            random spread up to this).
        distractors: (min, max) distractors per image.
        near_distractor_fraction: share of distractors put among the objects.
        distance_mm: (min, max) camera distance from the point it looks at.
        elevation_deg: (min, max) camera elevation above the table plane.
        roll_sd_deg: standard deviation of the camera roll (clipped at 3 sd).
        wall_fraction: chance of a wall behind the table.
        distractor_meshes: paths of extra distractor meshes (PLY, mm).
    """

    MODE: ClassVar[str] = "tabletop"

    objects_per_image: tuple[int, int] = (1, 8)
    all_objects_fraction: float = 0.2
    side_fraction: float = 0.15
    cluster_spread_mm: float = 50.0
    distractors: tuple[int, int] = (4, 20)
    near_distractor_fraction: float = 0.6
    distance_mm: tuple[float, float] = (600.0, 1300.0)
    elevation_deg: tuple[float, float] = (10.0, 85.0)
    roll_sd_deg: float = 15.0
    wall_fraction: float = 0.4
    distractor_meshes: tuple[str, ...] = ()


@dataclass
class Restable:
    """A mesh that can rest on the table.

    Attributes:
        key: its name in the renderer.
        poses: its resting orientations, upright first.
        centre: (3,) mm model-frame centre of its bounding sphere.
        radius: mm, radius of that sphere.
    """

    key: str
    poses: list[RestPose]
    centre: np.ndarray
    radius: float


def restable(key: str, mesh: Mesh) -> Restable:
    """A Restable of a mesh in mm."""
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    centre = 0.5 * (lo + hi)
    radius = float(np.linalg.norm(mesh.vertices - centre, axis=1).max())
    return Restable(key, rest_poses(mesh.vertices, mesh.faces), centre, radius)


@dataclass
class TabletopAssets:
    """What a table-top scene is drawn from (built once per render process).

    Attributes:
        objects: the dataset's objects.
        restables: their Restables, index for index.
        distractor_meshes: Restables of the extra distractor meshes.
        textures: texture layers and material sampling.
    """

    objects: list[SynthObject]
    restables: list[Restable]
    distractor_meshes: list[Restable]
    textures: TextureBank


@dataclass
class TabletopScene:
    """One sampled scene.

    Attributes:
        placed: objects (labels 1..n), then distractors, table and wall, camera frame.
        R_wc: (3, 3) rotation table -> camera.
        t_wc: (3,) mm translation table -> camera.
        target: (3,) mm table-frame point the camera looks at.
    """

    placed: list[Placed]
    R_wc: np.ndarray
    t_wc: np.ndarray
    target: np.ndarray


def orbit_camera(
    target: np.ndarray, azimuth: float, elevation: float, distance: float, roll: float
) -> tuple[np.ndarray, np.ndarray]:
    """Table -> camera transform (R (3, 3), t (3,) mm) of a camera ``distance`` mm from
    ``target`` (3,) mm at ``azimuth`` and ``elevation`` (rad) looking at it, rolled by
    ``roll`` rad."""
    towards_camera = np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ]
    )
    R = look_at_rotation(-towards_camera, np.array([0.0, 0.0, 1.0]), roll)
    return R, -R @ (target + distance * towards_camera)


def sample_roll(rng: np.random.Generator, cfg: TabletopConfig) -> float:
    """A camera roll (rad): normal with ``cfg.roll_sd_deg``, clipped at 3 sd."""
    sd = np.radians(cfg.roll_sd_deg)
    return float(np.clip(rng.normal(0.0, sd), -3 * sd, 3 * sd))


def sample_camera(
    rng: np.random.Generator, cfg: TabletopConfig, target: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Table -> camera transform (R (3, 3), t (3,) mm) of a camera looking at ``target``
    (3,) mm from a random azimuth, elevation and distance, with a random roll."""
    azimuth = rng.uniform(0, 2 * np.pi)
    elevation = np.radians(rng.uniform(*cfg.elevation_deg))
    distance = rng.uniform(*cfg.distance_mm)
    return orbit_camera(target, azimuth, elevation, distance, sample_roll(rng, cfg))


@dataclass
class _Thing:
    """Something resting on the table: its mesh, pose on the table and bounding sphere.

    ``centre`` is the model-frame (unscaled) centre of the sphere, ``radius`` in mm.
    """

    key: str
    pose: RestPose
    footprint: Footprint | None  # None until placed
    scale: np.ndarray
    centre: np.ndarray
    radius: float
    obj_id: int | None = None

    def draw_item(
        self, R_wc: np.ndarray, t_wc: np.ndarray, label: int, material: Material, tint: np.ndarray
    ) -> Placed:
        """The Placed (camera frame) of this thing seen by the camera (R_wc, t_wc)."""
        R, t = resting_transform(self.pose, self.footprint)
        R, t = R_wc @ R, R_wc @ t + t_wc
        item = DrawItem(self.key, R, t, label, self.scale, tint, material)
        return Placed(item, R @ (self.scale * self.centre) + t, self.radius, self.obj_id)


def _primitive(rng: np.random.Generator) -> tuple[str, np.ndarray, np.ndarray]:
    """A random distractor primitive: mesh key, per-axis scale (3,) mm and the rotation
    (3, 3) it rests in (a fifth of the cylinders lie on their side). A quarter are
    small clutter (15-60 mm)."""
    small = rng.random() < 0.25
    roll = rng.random()
    if roll < 0.4:  # cartons, books, sheets; erasers, dice
        flat = rng.random() < 0.4
        height = rng.uniform(3, 40) if flat else rng.uniform(30, 220)
        size = np.array([*rng.uniform(60, 320, 2), height])
        return "textured_box", size * (rng.uniform(0.1, 0.3) if small else 1.0), np.eye(3)
    if roll < 0.85:  # cups, cans, bottles, rolls; pens, lids
        diameter, height = rng.uniform(35, 120), rng.uniform(40, 260)
        if small:
            diameter, height = diameter * rng.uniform(0.15, 0.5), height * rng.uniform(0.1, 0.6)
        R = _LYING if rng.random() < 0.2 else np.eye(3)
        return "textured_cylinder", np.array([diameter, diameter, height]), R
    return "sphere", np.full(3, rng.uniform(15, 50) if small else rng.uniform(40, 110)), np.eye(3)


def _distractor(rng: np.random.Generator, assets: TabletopAssets) -> _Thing:
    """A random distractor (a mesh half the time when there are any), not yet placed."""
    meshes = assets.distractor_meshes
    if meshes and rng.random() < 0.5:
        r = meshes[int(rng.integers(len(meshes)))]
        pose = r.poses[int(rng.integers(len(r.poses)))]
        return _Thing(r.key, pose, None, np.ones(3), r.centre, r.radius)
    key, scale, R = _primitive(rng)
    # The scaled unit cube is the box, and the bounding box of the cylinder and the ball.
    pose = make_rest_pose(_CUBE * scale, R)
    return _Thing(key, pose, None, scale, np.zeros(3), 0.5 * float(np.linalg.norm(scale)))


def _distractor_material(
    rng: np.random.Generator, key: str, bank: TextureBank
) -> tuple[Material, np.ndarray]:
    """Material and tint (3,): photo or pattern textures on boxes and cylinders, plain
    colours on balls, the meshes' own colours (sometimes tinted) on distractor meshes."""
    if key.startswith("textured_"):
        return bank.surface(rng, (60.0, 500.0), photo_fraction=0.7, plain_fraction=0.15)
    material = Material(specular=float(rng.uniform(0, 0.4)), shininess=float(rng.uniform(5, 60)))
    if key == "sphere":
        return material, rng.uniform(0.1, 1.0, 3)
    return material, rng.uniform(0.6, 1.2, 3) if rng.random() < 0.5 else np.ones(3)


def _object_material(rng: np.random.Generator) -> tuple[Material, np.ndarray]:
    """Gloss of an object and a slight tint (3,) of its vertex colours."""
    material = Material(
        specular=float(rng.uniform(0.0, 0.5)),
        shininess=float(np.exp(rng.uniform(np.log(5), np.log(100)))),
    )
    return material, rng.uniform(0.92, 1.08, 3)


def _choose_objects(rng: np.random.Generator, cfg: TabletopConfig, count: int) -> np.ndarray:
    """Indices of the objects in one image: distinct while ``count`` objects suffice."""
    lo, hi = cfg.objects_per_image
    n = hi if rng.random() < cfg.all_objects_fraction else int(rng.integers(lo, hi + 1))
    return rng.choice(count, size=n, replace=n > count)


def _place_objects(
    rng: np.random.Generator, cfg: TabletopConfig, assets: TabletopAssets, spread: float
) -> list[_Thing]:
    """A random subset of the objects in a cluster about the origin."""
    things: list[_Thing] = []
    for index in _choose_objects(rng, cfg, len(assets.objects)):
        r, obj = assets.restables[index], assets.objects[index]
        sides = r.poses[1:]
        lying = sides and rng.random() < cfg.side_fraction
        pose = sides[int(rng.integers(len(sides)))] if lying else r.poses[0]
        footprints = [t.footprint for t in things]
        footprint = place_near(rng, pose.half, footprints, footprints, spread)
        if footprint is not None:
            things.append(
                _Thing(r.key, pose, footprint, np.ones(3), r.centre, r.radius, obj.obj_id)
            )
    return things


def _table_region(rng: np.random.Generator, cluster: list[Footprint]) -> Footprint:
    """A table 0.7-2.5 m by 0.7-2.5 m (larger when the cluster needs it) at a random yaw,
    holding every footprint of the cluster at least 50 mm from its edges."""
    yaw = float(rng.uniform(0, 2 * np.pi))
    axes = Footprint(np.zeros(2), np.ones(2), yaw).axes
    corners = np.vstack([f.corners() for f in cluster]) @ axes.T  # in the table's axes
    lo, hi = corners.min(axis=0) - 50.0, corners.max(axis=0) + 50.0
    half = 0.5 * np.maximum(rng.uniform(700, 2500, 2), hi - lo)
    low = hi - half  # equals lo + half when the cluster sets the size: rounding may flip them
    centre = rng.uniform(np.minimum(low, lo + half), np.maximum(low, lo + half))
    return Footprint(centre @ axes, half, yaw)


def sample_tabletop(
    rng: np.random.Generator, cfg: TabletopConfig, assets: TabletopAssets
) -> TabletopScene:
    """Objects, distractors, table (and maybe a wall) of one random table-top scene."""
    spread = float(rng.uniform(0.0, cfg.cluster_spread_mm))
    objects = _place_objects(rng, cfg, assets, spread)
    cluster = [t.footprint for t in objects]
    centres = np.array([f.centre for f in cluster]) if cluster else np.zeros((1, 2))
    middle = centres.mean(axis=0)
    table = _table_region(rng, cluster or [Footprint(middle, np.full(2, 50.0), 0.0)])
    extent = float(np.linalg.norm(centres - middle, axis=1).max()) + 100.0
    target = np.append(middle + rng.normal(0, 0.3 * extent, 2), rng.uniform(0, 80))
    R_wc, t_wc = sample_camera(rng, cfg, target)

    placed = [
        thing.draw_item(R_wc, t_wc, label, *_object_material(rng))
        for label, thing in enumerate(objects, start=1)
    ]
    things = list(objects)
    for _ in range(int(rng.integers(cfg.distractors[0], cfg.distractors[1] + 1))):
        thing = _distractor(rng, assets)
        footprints = [t.footprint for t in things]
        if cluster and rng.random() < cfg.near_distractor_fraction:
            where = place_near(
                rng, thing.pose.half, cluster, footprints, spread + 40, table, tries=10
            )
        else:
            where = place_in_region(rng, thing.pose.half, table, footprints, tries=10)
        if where is None:
            continue
        thing.footprint = where
        p = thing.draw_item(
            R_wc, t_wc, DISTRACTOR_LABEL, *_distractor_material(rng, thing.key, assets.textures)
        )
        if p.centre[2] > p.radius + 50.0:  # wholly in front of the camera
            things.append(thing)
            placed.append(p)
    placed.append(
        _plane(
            rng,
            assets.textures,
            R_wc,
            t_wc,
            yaw_matrix(table.yaw),
            np.append(table.centre, 0.0),
            2 * table.half,
        )
    )
    if rng.random() < cfg.wall_fraction:
        placed.append(_wall(rng, assets.textures, R_wc, t_wc, table))
    return TabletopScene(placed, R_wc, t_wc, target)


def _plane(
    rng: np.random.Generator,
    bank: TextureBank,
    R_wc: np.ndarray,
    t_wc: np.ndarray,
    R: np.ndarray,
    t: np.ndarray,
    size: np.ndarray,
) -> Placed:
    """A textured rectangle (table or wall) of size (2,) mm, posed by (R, t) in the table
    frame; it casts no shadow."""
    material, tint = bank.surface(rng, (100.0, 800.0), photo_fraction=0.55, plain_fraction=0.15)
    R, t = R_wc @ R, R_wc @ t + t_wc
    item = DrawItem("plane", R, t, DISTRACTOR_LABEL, np.array([*size, 1.0]), tint, material, False)
    return Placed(item, t, 0.5 * float(np.linalg.norm(size)), None)


def _wall(
    rng: np.random.Generator,
    bank: TextureBank,
    R_wc: np.ndarray,
    t_wc: np.ndarray,
    table: Footprint,
) -> Placed:
    """A 5 m wide wall along the table edge farthest along the camera's viewing direction,
    from 1 m below the table to 2 m above it, facing the table."""
    viewing = R_wc[2, :2]  # the camera's z axis in the table frame, on the plane
    normals = np.vstack([table.axes, -table.axes])  # outward normals of the four edges
    out = normals[int(np.argmax(normals @ viewing))]
    edge = table.centre + out * float(np.abs(table.axes @ out) @ table.half)
    # The plane's +z (its normal) faces the table, its y axis points up.
    up = np.array([0.0, 0.0, 1.0])
    normal = np.append(-out, 0.0)
    R = np.stack([np.cross(up, normal), up, normal], axis=1)
    return _plane(rng, bank, R_wc, t_wc, R, np.append(edge, 500.0), np.array([5000.0, 3000.0]))
