"""Sparse viewpoint models for region-based refinement (SRT3D's construction).

For each of V viewpoints spread evenly over the sphere around an object, the outer
contour of its silhouette is sampled at P points, each kept with its 3D position on the
object and the 3D direction of the contour's outward normal in that view (both in the
object's frame, mm). At run time the view nearest to the current pose gives contour
points to project, without rendering anything.

The silhouettes are rasterised with OpenCV from the mesh, seen by a perspective camera
from the view's direction (``_view_contour``), so building needs only numpy and OpenCV.
A set of models (one per class of a pose model) is stored as ``MODEL.contours.npz`` next
to the ONNX model (format: see ``docs/model_format.md``, "Contour sidecar").
"""

from __future__ import annotations

import io
import math
import zipfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .display import shown
from .errors import ModelFormatError
from .ply import Mesh
from .results import write_bytes_atomic

CONTOUR_FORMAT_VERSION = 1
#: Silhouettes are drawn in a square of this many px spanning 1.2 object diameters.
RASTER_SIZE = 400
#: px: outline depths come from surface points within this distance (binned this coarsely).
DEPTH_CELL_PX = 2.0
#: mm from the object of the views' cameras (more for objects over a third of it across).
VIEW_DISTANCE_MM = 800.0
#: Sub-pixel bits of the polygon vertices handed to cv2.fillPoly.
_SHIFT = 4


@dataclass(frozen=True)
class ContourModel:
    """Contour points of one object seen from V viewpoints.

    Attributes:
        views: (V, 3) unit vectors, object frame, from the object's origin towards the
            camera of each view.
        points: (V, P, 3) float32 mm, object frame: contour points, in order along the
            contour (so that a view's projected points outline its silhouette).
        normals: (V, P, 3) float32 unit vectors, object frame: the contour's outward
            normal at each point, in the view's image plane.
    """

    views: np.ndarray
    points: np.ndarray
    normals: np.ndarray

    def nearest_view(self, R: np.ndarray, t: np.ndarray) -> int:
        """Index of the view closest to the camera direction of pose (R (3, 3), t (3,) mm)."""
        towards_camera = R.T @ (-t / np.linalg.norm(t))
        return int(np.argmax(self.views @ towards_camera))


def sphere_directions(count: int) -> np.ndarray:
    """(count, 3) unit vectors spread evenly over the sphere (Fibonacci lattice)."""
    i = np.arange(count) + 0.5
    z = 1 - 2 * i / count
    azimuth = math.pi * (1 + 5**0.5) * i
    r = np.sqrt(1 - z**2)
    return np.stack([r * np.cos(azimuth), r * np.sin(azimuth), z], axis=1)


def view_rotation(towards_camera: np.ndarray) -> np.ndarray:
    """(3, 3) rotation object -> view camera whose optical axis looks at the object."""
    z = -towards_camera / np.linalg.norm(towards_camera)
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z])


def build_contour_model(
    mesh: Mesh,
    diameter: float,
    views: int = 1000,
    points: int = 100,
    progress: Callable[[Iterable], Iterable] = iter,
) -> ContourModel:
    """The sparse viewpoint model of ``mesh`` (mm) with ``views`` views of ``points`` points.

    Args:
        diameter: mm, the object's diameter (sets the raster scale).
        progress: wraps the iteration over the views (e.g. a progress bar).

    Raises:
        ValueError: the mesh has no faces, or a view's silhouette is degenerate.
    """
    if len(mesh.faces) == 0:
        raise ValueError("the mesh has no faces: nothing to draw a silhouette of")
    directions = sphere_directions(views)
    samples = _edge_samples(mesh, DEPTH_CELL_PX * 1.2 * diameter / RASTER_SIZE)
    contours = [
        _view_contour(mesh, samples, view_rotation(direction), diameter, points)
        for direction in progress(directions)
    ]
    contour_points = np.stack([c[0] for c in contours]).astype(np.float32)
    contour_normals = np.stack([c[1] for c in contours]).astype(np.float32)
    return ContourModel(directions.astype(np.float32), contour_points, contour_normals)


def _edge_samples(mesh: Mesh, spacing: float) -> np.ndarray:
    """(S, 3) mm: the mesh's vertices and points along its edges at most ``spacing`` mm
    apart (an outline runs along edges: its depth is read from these)."""
    edges = np.unique(np.sort(mesh.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
    start, end = mesh.vertices[edges[:, 0]], mesh.vertices[edges[:, 1]]
    pieces = np.ceil(np.linalg.norm(end - start, axis=1) / spacing).astype(int)
    inner = np.maximum(pieces - 1, 0)  # points strictly inside each edge
    edge = np.repeat(np.arange(len(edges)), inner)
    first = np.repeat(np.cumsum(inner) - inner, inner)  # index of each edge's first point
    fraction = (np.arange(len(edge)) - first + 1) / pieces[edge]  # j / pieces, j = 1..
    along = start[edge] + fraction[:, None] * (end - start)[edge]
    return np.vstack([mesh.vertices, along])


def _view_contour(
    mesh: Mesh, samples: np.ndarray, R: np.ndarray, diameter: float, count: int
) -> tuple[np.ndarray, np.ndarray]:
    """(count, 3) contour points and (count, 3) outward normals, object frame, of one view;
    ``samples``: (S, 3) mm surface points whose depths the outline takes.

    The view is a perspective camera VIEW_DISTANCE_MM (at least 3 diameters) from the
    object's origin, as in SRT3D: a perspective outline is wider than the orthographic
    one (by 0.6% for an object of 140 mm at 650 mm), a bias the refinement would turn
    into depth.
    """
    distance = max(VIEW_DISTANCE_MM, 3 * diameter)
    camera = mesh.vertices @ R.T + [0.0, 0.0, distance]  # x right, y down, z forward
    focal = RASTER_SIZE * distance / (1.2 * diameter)  # px: 1.2 diameters fill the raster
    centre = RASTER_SIZE / 2
    pixels = focal * camera[:, :2] / camera[:, 2:] + centre
    mask = np.zeros((RASTER_SIZE, RASTER_SIZE), np.uint8)
    triangles = np.round(pixels[_facing(mesh, camera)] * (1 << _SHIFT)).astype(np.int32)
    # One call for all faces: fillPoly's even-odd rule would cancel a convex mesh's front
    # and back faces, so only the faces turned towards the camera are drawn (layers of
    # them overlap only where the mesh is concave, inside the outline).
    cv2.fillPoly(mask, triangles, 255, lineType=cv2.LINE_8, shift=_SHIFT)
    outline = _resampled_outline(mask, count)
    normals_2d = _outward_normals(outline)
    sample_camera = samples @ R.T + [0.0, 0.0, distance]
    sample_pixels = focal * sample_camera[:, :2] / sample_camera[:, 2:] + centre
    depth = _front_depth(outline, sample_pixels, sample_camera[:, 2])
    # No half-pixel shift: OpenCV fills every pixel that the rounded polygon reaches, so
    # the outermost filled pixels' centres lie on the true outline on average.
    points_view = np.column_stack([(outline - centre) * depth[:, None] / focal, depth - distance])
    normals_view = np.column_stack([normals_2d, np.zeros(count)])
    return points_view @ R, normals_view @ R


def _facing(mesh: Mesh, camera: np.ndarray) -> np.ndarray:
    """(F', 3) the faces turned towards a camera at the origin, ``camera``: (N, 3) mm vertices
    in its frame. Faces are taken as wound either way consistently: the winding's sign is
    the sign of the mesh's volume."""
    a, b, c = (camera[mesh.faces[:, k]] for k in range(3))
    normals = np.cross(b - a, c - a)
    outward = np.sign(np.einsum("ij,ij->i", normals, a).sum()) or 1.0  # 6 x signed volume
    return mesh.faces[outward * np.einsum("ij,ij->i", normals, a) < 0]


def _resampled_outline(mask: np.ndarray, count: int) -> np.ndarray:
    """(count, 2) px points evenly spaced along the longest outer contour of ``mask``."""
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        raise ValueError("empty silhouette")
    outline = max(contours, key=len)[:, 0].astype(np.float64)
    closed = np.vstack([outline, outline[:1]])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
    if arc[-1] < 3:
        raise ValueError("silhouette too small to outline")
    at = np.linspace(0, arc[-1], count, endpoint=False)
    return np.column_stack([np.interp(at, arc, closed[:, k]) for k in (0, 1)])


def _outward_normals(outline: np.ndarray) -> np.ndarray:
    """(P, 2) unit outward normals of a closed polygon (P, 2) in image coordinates."""
    tangent = np.roll(outline, -1, axis=0) - np.roll(outline, 1, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
    normal = np.column_stack([tangent[:, 1], -tangent[:, 0]])
    x, y = outline[:, 0], outline[:, 1]
    signed_area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    return -normal if signed_area < 0 else normal


def _front_depth(
    outline: np.ndarray, pixels: np.ndarray, depth: np.ndarray, cell: float = DEPTH_CELL_PX
) -> np.ndarray:
    """(P,) depth of the surface in front at each outline point (P, 2) px of one view.

    A camera sees an object's outline where its front-most surface ends, so each point
    takes the smallest depth of the surface points (``pixels`` (S, 2) px, ``depth`` (S,))
    projecting within ``cell`` px of it, or of the nearest one when none is that close.
    Points are binned in ``cell`` px cells, the front-most one kept per cell, and each
    outline point looks at the 5 x 5 cells around it, so the cost does not grow with the
    mesh.
    """
    size = int(RASTER_SIZE / cell) + 1
    cells = np.clip((pixels / cell).astype(np.int64), 0, size - 1)
    cell_ids = cells[:, 1] * size + cells[:, 0]
    order = np.lexsort((depth, cell_ids))  # by cell, front-most first within a cell
    first = order[np.unique(cell_ids[order], return_index=True)[1]]
    grid = np.full(size * size, -1, np.int64)
    grid[cell_ids[first]] = first
    grid = grid.reshape(size, size)
    offsets = np.arange(-2, 3)
    home = np.clip((outline / cell).astype(np.int64), 0, size - 1)
    ys = np.clip(home[:, 1, None, None] + offsets[None, :, None], 0, size - 1)
    xs = np.clip(home[:, 0, None, None] + offsets[None, None, :], 0, size - 1)
    candidates = grid[ys, xs].reshape(len(outline), -1)  # (P, 25) vertex ids, -1: none
    d2 = ((pixels[candidates] - outline[:, None, :]) ** 2).sum(axis=2)
    d2[candidates < 0] = np.inf
    close = d2 <= cell**2
    candidate_depth = np.where(close, depth[candidates], np.inf)
    front = candidates[np.arange(len(outline)), candidate_depth.argmin(axis=1)]
    nearest = candidates[np.arange(len(outline)), d2.argmin(axis=1)]
    chosen = np.where(close.any(axis=1), front, nearest)
    lost = chosen < 0  # nothing in the 5 x 5 cells: the nearest surface point anywhere
    if lost.any():
        d2_all = ((pixels[None] - outline[lost, None]) ** 2).sum(axis=2)
        chosen[lost] = d2_all.argmin(axis=1)
    return depth[chosen]


def contour_sidecar_path(model_path: str | Path) -> Path:
    """Where the contour models of ``model.onnx`` live: ``model.contours.npz`` beside it."""
    model_path = Path(model_path)
    return model_path.with_name(model_path.stem + ".contours.npz")


def save_contour_models(
    path: str | Path, models: dict[int, ContourModel], diameters: dict[int, float]
) -> None:
    """Write ``{obj_id: ContourModel}`` and each object's diameter (mm) as one npz
    (float16 points and normals), atomically; OutputWriteError when it cannot."""
    arrays: dict[str, np.ndarray] = {
        "version": np.array(CONTOUR_FORMAT_VERSION),
        "obj_ids": np.array(sorted(models), np.int64),
        "diameters": np.array([diameters[i] for i in sorted(models)], np.float64),
    }
    for obj_id, model in models.items():
        arrays[f"views_{obj_id}"] = model.views.astype(np.float32)
        arrays[f"points_{obj_id}"] = model.points.astype(np.float16)
        arrays[f"normals_{obj_id}"] = model.normals.astype(np.float16)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    write_bytes_atomic(Path(path), buffer.getvalue())


def load_contour_models(
    path: str | Path, obj_ids: list[int], diameters: list[float]
) -> dict[int, ContourModel]:
    """Read and check the contour sidecar of a pose model with these objects.

    Args:
        obj_ids: the pose model's BOP object ids; each must have contours.
        diameters: their diameters (mm, the model's metadata): the sidecar's must agree
            within 1%, so that contours of other meshes (or in other units) are refused.

    Raises:
        ModelFormatError: missing, unreadable, another version, arrays of wrong shape,
            objects missing or of another size.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelFormatError(
            f"{shown(path)}: no contour models for --refine region; build them with "
            "`bislim6d contours MODEL MODELS_DIR` (MODELS_DIR: the BOP models/ folder)"
        )
    try:
        with np.load(path) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ModelFormatError(f"{shown(path)}: not a readable contour file ({exc})") from None
    version = int(arrays["version"]) if "version" in arrays else -1
    if version != CONTOUR_FORMAT_VERSION:
        raise ModelFormatError(
            f"{shown(path)}: contour format version {version}, this runtime reads "
            f"{CONTOUR_FORMAT_VERSION}: rebuild it with `bislim6d contours`"
        )
    stored = dict(zip(_array(arrays, "obj_ids", path).tolist(),
                      _array(arrays, "diameters", path).tolist(), strict=False))  # fmt: skip
    models = {}
    for obj_id, diameter in zip(obj_ids, diameters, strict=True):
        if obj_id not in stored:
            raise ModelFormatError(f"{shown(path)}: no contours of object {obj_id}")
        if abs(stored[obj_id] - diameter) > 0.01 * diameter:
            raise ModelFormatError(
                f"{shown(path)}: object {obj_id} has diameter {stored[obj_id]:.1f} mm there, "
                f"{diameter:.1f} mm in the model: contours of another mesh"
            )
        models[obj_id] = _checked_model(arrays, obj_id, path)
    return models


def _array(arrays: dict[str, np.ndarray], key: str, path: Path) -> np.ndarray:
    if key not in arrays:
        raise ModelFormatError(f"{shown(path)}: lacks the array {key!r}")
    return arrays[key]


def _checked_model(arrays: dict[str, np.ndarray], obj_id: int, path: Path) -> ContourModel:
    """One object's ContourModel from the sidecar's arrays, shapes and values checked."""
    views = _array(arrays, f"views_{obj_id}", path).astype(np.float64)
    points = _array(arrays, f"points_{obj_id}", path).astype(np.float64)
    normals = _array(arrays, f"normals_{obj_id}", path).astype(np.float64)
    v, p = points.shape[:2] if points.ndim == 3 else (0, 0)
    if views.shape != (v, 3) or points.shape != (v, p, 3) or normals.shape != (v, p, 3):
        raise ModelFormatError(f"{shown(path)}: object {obj_id}: arrays of inconsistent shape")
    if v == 0 or p < 8 or not (np.isfinite(points).all() and np.isfinite(normals).all()):
        raise ModelFormatError(f"{shown(path)}: object {obj_id}: empty or non-finite contours")
    return ContourModel(views, points, normals)
