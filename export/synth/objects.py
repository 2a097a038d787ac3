"""The objects to render: meshes read from a BOP ``models/`` folder or a single mesh file.

Every object ends up in millimetres with vertex colours and normals, and with the
``models_info.json`` entry (diameter, box) the BOP reader needs; the entry is computed
from the mesh when the input has none.
"""

from __future__ import annotations

import re
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bislim6d.runtime.bop import read_json
from bislim6d.runtime.errors import DatasetError
from bislim6d.runtime.ply import Mesh, read_ply, write_ply

from .writer import write_json_atomic

#: Millimetres per unit of the input mesh.
UNITS_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
_MODEL_NAME = re.compile(r"obj_(\d+)\.ply$")
_DEFAULT_GREY = 180


@dataclass
class SynthObject:
    """One object: its BOP id, mesh (mm) and models_info entry.

    Attributes:
        obj_id: BOP object id.
        mesh: vertices (N, 3) mm, faces, colours (N, 3) uint8 and normals (N, 3), all set.
        info: the models_info.json entry (diameter, min_x.., size_x.., symmetries).
        radius: mm, radius of the sphere about the box centre that holds every vertex.
        centre: (3,) mm, the box centre in the model frame.
    """

    obj_id: int
    mesh: Mesh
    info: dict
    radius: float
    centre: np.ndarray


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (N, 3) of a triangle mesh."""
    tri = vertices[faces]  # (F, 3, 3)
    face_normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # length = 2 * area
    normals = np.zeros_like(vertices)
    for corner in range(3):
        np.add.at(normals, faces[:, corner], face_normals)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return normals / np.maximum(length, 1e-12)


def max_pairwise_distance(points: np.ndarray) -> float:
    """Largest distance between two of the points (N, 3), exact.

    With r(p) the distance of p from the box centre, |p - q| <= r(p) + r(q); a point whose
    r(p) + max r falls short of a distance already found cannot be in the farthest pair.
    That prunes most vertices of a mesh; the rest are compared blockwise.
    """
    points = np.unique(np.asarray(points, dtype=np.float64), axis=0)
    if len(points) < 2:
        return 0.0
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    radius = np.linalg.norm(points - centre, axis=1)
    order = np.argsort(-radius)
    points, radius = points[order], radius[order]
    best = float(np.linalg.norm(points - points[0], axis=1).max())  # a lower bound
    keep = radius + radius[0] >= best
    points, radius = points[keep], radius[keep]
    sq = (points**2).sum(axis=1)
    for start in range(0, len(points), 512):
        if radius[start] + radius[0] < best:
            break
        block = slice(start, start + 512)
        d2 = sq[block, None] + sq[None, :] - 2.0 * points[block] @ points.T
        best = max(best, float(np.sqrt(max(d2.max(), 0.0))))
    return best


def models_info_entry(mesh: Mesh) -> dict:
    """models_info.json entry (diameter, box) computed from a mesh in mm."""
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    entry = {"diameter": max_pairwise_distance(mesh.vertices)}
    for axis, name in enumerate("xyz"):
        entry[f"min_{name}"] = float(lo[axis])
        entry[f"size_{name}"] = float(hi[axis] - lo[axis])
    return entry


def _complete(mesh: Mesh, scale_mm: float) -> Mesh:
    vertices = mesh.vertices * scale_mm
    colors = mesh.colors
    if colors is None:
        colors = np.full((len(vertices), 3), _DEFAULT_GREY, np.uint8)
    normals = mesh.normals
    if normals is None or not np.all(np.isfinite(normals)):
        normals = vertex_normals(vertices, mesh.faces)
    return Mesh(vertices, mesh.faces, colors, normals)


def _make_object(obj_id: int, mesh: Mesh, info: dict | None) -> SynthObject:
    if len(mesh.faces) == 0:
        raise DatasetError(f"object {obj_id}: the mesh has no faces to render")
    info = dict(info) if info is not None else models_info_entry(mesh)
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    centre = 0.5 * (lo + hi)
    radius = float(np.linalg.norm(mesh.vertices - centre, axis=1).max())
    return SynthObject(obj_id, mesh, info, radius, centre)


def load_models_dir(models_dir: Path, obj_ids: list[int] | None = None) -> list[SynthObject]:
    """Objects of a BOP models folder (``obj_XXXXXX.ply`` in mm, optional models_info.json)."""
    files = {int(m.group(1)): p for p in models_dir.iterdir() if (m := _MODEL_NAME.search(p.name))}
    if not files:
        raise DatasetError(f"{models_dir}: no obj_XXXXXX.ply meshes in this models folder")
    info_path = models_dir / "models_info.json"
    infos = read_json(info_path) if info_path.is_file() else {}
    if not isinstance(infos, dict):
        raise DatasetError(f"{info_path}: expected an object keyed by obj_id")
    wanted = sorted(files) if obj_ids is None else obj_ids
    missing = [i for i in wanted if i not in files]
    if missing:
        raise DatasetError(f"{models_dir}: no mesh for object(s) {missing}; has {sorted(files)}")
    return [_make_object(i, _complete(read_ply(files[i]), 1.0), infos.get(str(i))) for i in wanted]


def load_objects(
    source: Path, unit: str = "mm", obj_ids: list[int] | None = None
) -> list[SynthObject]:
    """Objects from a BOP models folder (always mm) or one PLY mesh (obj_id 1, in ``unit``;
    its models_info entry also holds the file's name, ``name``, which ``new-config`` takes
    as the class name)."""
    source = Path(source)
    if source.is_dir():
        return load_models_dir(source, obj_ids)
    if source.suffix.lower() != ".ply":
        raise DatasetError(f"{source}: expected a BOP models folder or a .ply mesh")
    if obj_ids not in (None, [1]):
        raise DatasetError(f"{source}: a single mesh is object 1; --objects {obj_ids} selects none")
    mesh = _complete(read_ply(source), UNITS_MM[unit])
    return [_make_object(1, mesh, {**models_info_entry(mesh), "name": source.stem})]


def find_meshes(folder: Path) -> list[Path]:
    """The PLY meshes directly in a folder, sorted; error when there are none."""
    if not folder.is_dir():
        raise DatasetError(f"{folder}: mesh folder not found")
    paths = sorted(p for p in folder.iterdir() if p.suffix.lower() == ".ply")
    if not paths:
        raise DatasetError(f"{folder}: no .ply meshes in this folder")
    return paths


def load_mesh(path: Path) -> Mesh:
    """A PLY mesh in mm with colours (grey where missing) and normals."""
    mesh = read_ply(path)
    if len(mesh.faces) == 0:
        raise DatasetError(f"{path}: the mesh has no faces to render")
    return _complete(mesh, 1.0)


def write_models(objects: list[SynthObject], source: Path, models_out: Path) -> None:
    """Write OUT/models: the meshes (copied when unchanged, else rewritten) + models_info.json."""
    models_out.mkdir(parents=True, exist_ok=True)
    for obj in objects:
        target = models_out / f"obj_{obj.obj_id:06d}.ply"
        original = source / target.name if source.is_dir() else None
        if original is not None and original.is_file():
            if not target.is_file() or target.stat().st_size != original.stat().st_size:
                shutil.copyfile(original, target.with_name(target.name + ".tmp"))
                target.with_name(target.name + ".tmp").replace(target)
        else:
            write_ply(target, obj.mesh)
    info = {str(obj.obj_id): obj.info for obj in objects}
    write_json_atomic(models_out / "models_info.json", info)
