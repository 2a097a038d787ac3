"""Things resting on a table: stable resting orientations, 2D footprints, tight packing.

The table frame has its origin on the table plane, z up (mm). A mesh rests on the plane
when its lowest vertex has z = 0. Its footprint is the rectangle, in the plane, that holds
the projection of all its vertices in the resting orientation; two things whose
footprints do not overlap cannot interpenetrate (each lies inside its footprint's prism).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .geometry import rotation_between

_DOWN = np.array([0.0, 0.0, -1.0])


@dataclass(frozen=True)
class RestPose:
    """A resting orientation of a mesh, before its yaw about the plane normal.

    Attributes:
        R: (3, 3) rotation model -> table frame.
        lift: mm, z translation that puts the lowest vertex of ``R @ vertices`` on the plane.
        box: (2, 2) mm, [[x_min, y_min], [x_max, y_max]] of ``R @ vertices`` in the plane.
    """

    R: np.ndarray
    lift: float
    box: np.ndarray

    @property
    def half(self) -> np.ndarray:
        """(2,) mm half extents of the footprint rectangle."""
        return 0.5 * (self.box[1] - self.box[0])


def make_rest_pose(vertices: np.ndarray, R: np.ndarray) -> RestPose:
    """The RestPose of model vertices (N, 3) mm turned by R (3, 3)."""
    turned = vertices @ R.T
    box = np.stack([turned[:, :2].min(axis=0), turned[:, :2].max(axis=0)])
    return RestPose(np.asarray(R, np.float64), float(-turned[:, 2].min()), box)


def surface_centroid(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted centroid (3,) mm of a triangle mesh's surface (stands in for the centre
    of mass; exact for thin-walled objects, close for compact solid ones)."""
    tri = vertices[faces]
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    return (tri.mean(axis=1) * area[:, None]).sum(axis=0) / max(area.sum(), 1e-12)


def is_stable(
    vertices: np.ndarray, centroid: np.ndarray, R: np.ndarray, margin: float = 0.1
) -> bool:
    """Whether the mesh stands still in orientation R (3, 3): the centroid's projection lies
    inside the convex hull of the vertices touching the plane (within 1% of the height or
    1 mm), at least ``margin`` times the footprint's smaller half extent inside it."""
    turned = vertices @ R.T
    height = float(np.ptp(turned[:, 2]))
    touching = turned[turned[:, 2] <= turned[:, 2].min() + max(1.0, 0.01 * height), :2]
    if len(touching) < 3:
        return False
    hull = cv2.convexHull(touching.astype(np.float32))
    if len(hull) < 3:
        return False
    centre = (R @ centroid)[:2]
    inside = cv2.pointPolygonTest(hull, (float(centre[0]), float(centre[1])), True)
    half = 0.5 * np.ptp(turned[:, :2], axis=0).min()
    return inside > margin * half


def rest_poses(vertices: np.ndarray, faces: np.ndarray) -> list[RestPose]:
    """Upright (model +z up) first, then each stable pose with another model axis
    (-z, +x, -x, +y, -y) pointing down.

    Args:
        vertices: (N, 3) mm model vertices.
        faces: (F, 3) triangle indices.
    """
    centroid = surface_centroid(vertices, faces)
    poses = [make_rest_pose(vertices, np.eye(3))]
    for axis in np.array([[0, 0, 1], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], float):
        R = rotation_between(axis, _DOWN)
        if is_stable(vertices, centroid, R):
            poses.append(make_rest_pose(vertices, R))
    return poses


def yaw_matrix(yaw: float) -> np.ndarray:
    """Rotation (3, 3) by ``yaw`` radians about the table normal (z)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


_SIGNS = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)


def _axes(yaw: np.ndarray) -> np.ndarray:
    """(..., 2, 2) edge directions (rows) of rectangles turned by ``yaw`` (...,) radians."""
    c, s = np.cos(yaw), np.sin(yaw)
    axes = np.empty((*np.shape(yaw), 2, 2))
    axes[..., 0, 0], axes[..., 0, 1], axes[..., 1, 0], axes[..., 1, 1] = c, s, -s, c
    return axes


@dataclass(frozen=True)
class Footprint:
    """A rectangle on the table plane.

    Attributes:
        centre: (2,) mm.
        half: (2,) mm half extents along the rectangle's own axes.
        yaw: radians, angle of the rectangle's first axis from the table's x axis.
    """

    centre: np.ndarray
    half: np.ndarray
    yaw: float

    @property
    def axes(self) -> np.ndarray:
        """(2, 2) unit axes of the rectangle as rows."""
        return _axes(np.float64(self.yaw))

    @property
    def radius(self) -> float:
        """mm, circumradius."""
        return float(np.linalg.norm(self.half))

    def corners(self) -> np.ndarray:
        """(4, 2) mm corners, counter-clockwise."""
        return self.centre + (_SIGNS * self.half) @ self.axes


def _arrays(footprints: list[Footprint]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centres (N, 2), half extents (N, 2) and edge directions (N, 2, 2) of rectangles."""
    if not footprints:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2, 2))
    centres = np.array([f.centre for f in footprints])
    halves = np.array([f.half for f in footprints])
    return centres, halves, _axes(np.array([f.yaw for f in footprints]))


def overlap_matrix(a: tuple, b: tuple, gap: float = 0.0) -> np.ndarray:
    """(T, N) bool: which of rectangles ``a`` come closer than ``gap`` mm to which of ``b``.

    ``a`` and ``b`` are (centres, halves, axes) as from ``_arrays``. Separating-axis test
    on the rectangles grown by gap / 2: two rectangles are apart when their projections
    on one of their four edge directions are.
    """
    (ca, ha, axa), (cb, hb, axb) = a, b
    ha, hb = ha + 0.5 * gap, hb + 0.5 * gap
    offset = cb[None] - ca[:, None]  # (T, N, 2)
    apart = np.zeros((len(ca), len(cb)), bool)
    for k in range(2):
        u = axa[:, k]  # (T, 2): an edge direction of each a
        reach = ha[:, k, None] + (np.abs(np.einsum("njd,td->tnj", axb, u)) * hb).sum(axis=2)
        apart |= np.abs(np.einsum("tnd,td->tn", offset, u)) >= reach
        v = axb[:, k]  # (N, 2): an edge direction of each b
        across = np.abs(np.einsum("tjd,nd->tnj", axa, v)) * ha[:, None]
        apart |= np.abs(np.einsum("tnd,nd->tn", offset, v)) >= hb[None, :, k] + across.sum(axis=2)
    return ~apart


def footprints_overlap(a: Footprint, b: Footprint, gap: float = 0.0) -> bool:
    """Whether two rectangles come closer than ``gap`` mm."""
    return bool(overlap_matrix(_arrays([a]), _arrays([b]), gap)[0, 0])


def resting_transform(pose: RestPose, footprint: Footprint) -> tuple[np.ndarray, np.ndarray]:
    """Model -> table transform (R (3, 3), t (3,) mm) that rests the mesh in ``footprint``."""
    Rz = yaw_matrix(footprint.yaw)
    box_centre = np.append(pose.box.mean(axis=0), 0.0)
    t = np.append(footprint.centre, pose.lift) - Rz @ box_centre
    return Rz @ pose.R, t


def inside(a: Footprint, region: Footprint) -> bool:
    """Whether rectangle ``a`` lies wholly inside rectangle ``region``."""
    return bool(_inside(_arrays([a]), region)[0])


def _inside(a: tuple, region: Footprint) -> np.ndarray:
    """(T,) bool: which rectangles ``a`` (centres, halves, axes) lie wholly inside ``region``."""
    centres, halves, axes = a
    corners = centres[:, None] + np.einsum("kj,tj,tjd->tkd", _SIGNS, halves, axes)
    local = (corners - region.centre) @ region.axes.T
    return np.all(np.abs(local) <= region.half, axis=(1, 2))


def _first_free(
    candidates: tuple, placed: list[Footprint], region: Footprint | None, gap_mm: float
) -> Footprint | None:
    """The first candidate (centres, halves, yaws) inside ``region`` overlapping none of
    ``placed``, or None."""
    centres, halves, yaws = candidates
    rects = (centres, halves, _axes(yaws))
    free = ~overlap_matrix(rects, _arrays(placed), gap_mm).any(axis=1)
    if region is not None:
        free &= _inside(rects, region)
    if not free.any():
        return None
    i = int(np.argmax(free))
    return Footprint(centres[i], halves[i], float(yaws[i]))


def place_near(
    rng: np.random.Generator,
    half: np.ndarray,
    anchors: list[Footprint],
    placed: list[Footprint],
    spread_mm: float,
    region: Footprint | None = None,
    gap_mm: float = 2.0,
    tries: int = 30,
) -> Footprint | None:
    """A footprint of half extents ``half`` (2,) mm beside a random anchor, overlapping none
    of ``placed`` and inside ``region`` (when given).

    Each try turns the rectangle by a random yaw and puts it in a random direction from
    a random anchor, between touching-close and ``spread_mm`` farther; the distance grows
    from try to try so crowded anchors still get neighbours, and the first free try wins.
    Without anchors it goes at the origin.

    Returns:
        the footprint, or None when every try failed.
    """
    half = np.asarray(half, np.float64)
    yaws = rng.uniform(0.0, 2.0 * np.pi, tries)
    if not anchors:
        return _first_free((np.zeros((1, 2)), half[None], yaws[:1]), placed, region, gap_mm)
    centres, _, _ = _arrays(anchors)
    radii = np.array([a.radius for a in anchors])
    pick = rng.integers(len(anchors), size=tries)
    angle = rng.uniform(0.0, 2.0 * np.pi, tries)
    reach = 0.5 * (radii[pick] + np.linalg.norm(half)) + rng.uniform(0.0, spread_mm, tries)
    reach *= 1.0 + np.arange(tries) / tries
    points = centres[pick] + reach[:, None] * np.stack([np.cos(angle), np.sin(angle)], 1)
    return _first_free((points, np.tile(half, (tries, 1)), yaws), placed, region, gap_mm)


def place_in_region(
    rng: np.random.Generator,
    half: np.ndarray,
    region: Footprint,
    placed: list[Footprint],
    gap_mm: float = 2.0,
    tries: int = 20,
) -> Footprint | None:
    """A footprint of half extents ``half`` (2,) mm at a uniform random point of ``region``,
    randomly turned, inside it and overlapping none of ``placed``; None after ``tries``."""
    points = region.centre + (rng.uniform(-1.0, 1.0, (tries, 2)) * region.half) @ region.axes
    yaws = rng.uniform(0.0, 2.0 * np.pi, tries)
    halves = np.tile(np.asarray(half, np.float64), (tries, 1))
    return _first_free((points, halves, yaws), placed, region, gap_mm)
