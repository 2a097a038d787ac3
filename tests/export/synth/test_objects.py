"""Object loading: models_info computed from meshes (diameter, box), normals, units."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bislim6d.export.synth.objects import (
    load_objects,
    max_pairwise_distance,
    models_info_entry,
    vertex_normals,
)
from bislim6d.export.synth.primitives import PRIMITIVES
from bislim6d.runtime.errors import DatasetError
from bislim6d.runtime.ply import Mesh, write_ply


@pytest.mark.parametrize("shape", ["ball", "flat", "needle"])
def test_max_pairwise_distance_is_exact(shape: str) -> None:
    rng = np.random.default_rng(3)
    points = rng.normal(size=(1500, 3))
    if shape == "ball":
        points /= np.linalg.norm(points, axis=1, keepdims=True)
    points *= {"ball": [50, 50, 50], "flat": [80, 60, 2], "needle": [3, 4, 120]}[shape]
    brute = np.sqrt(((points[:, None] - points[None]) ** 2).sum(-1)).max()
    assert max_pairwise_distance(points) == pytest.approx(brute, rel=1e-9)


def test_models_info_of_a_box() -> None:
    mesh = PRIMITIVES["box"]()
    mesh.vertices = mesh.vertices * [60.0, 40.0, 80.0] + [5.0, -3.0, 10.0]
    info = models_info_entry(mesh)
    assert info["diameter"] == pytest.approx(np.sqrt(60**2 + 40**2 + 80**2))
    assert (info["min_x"], info["size_y"], info["min_z"]) == pytest.approx((-25.0, 40.0, -30.0))


@pytest.mark.parametrize("name", sorted(PRIMITIVES))
def test_primitives_are_wound_outward(name: str) -> None:
    mesh = PRIMITIVES[name]()
    normals = vertex_normals(mesh.vertices, mesh.faces)
    assert np.all((normals * mesh.vertices).sum(axis=1) > 0)


def test_single_mesh_units_and_missing_colours(tmp_path: Path) -> None:
    box = PRIMITIVES["box"]()
    write_ply(tmp_path / "box.ply", Mesh(box.vertices * 0.1, box.faces))  # a 0.1 cm cube
    (obj,) = load_objects(tmp_path / "box.ply", unit="cm")
    assert np.ptp(obj.mesh.vertices, axis=0) == pytest.approx([1.0, 1.0, 1.0])  # 0.1 cm = 1 mm
    assert obj.mesh.colors is not None and obj.mesh.normals is not None
    assert obj.radius == pytest.approx(np.sqrt(3) / 2, rel=1e-6)
    assert obj.info["name"] == "box"  # the file's name, new-config's class name
    assert obj.info["diameter"] == pytest.approx(np.sqrt(3), rel=1e-6)


def test_models_folder_selection_errors(tmp_path: Path) -> None:
    write_ply(tmp_path / "obj_000003.ply", PRIMITIVES["box"]())
    assert [o.obj_id for o in load_objects(tmp_path)] == [3]
    with pytest.raises(DatasetError, match=r"no mesh for object\(s\) \[4\]"):
        load_objects(tmp_path, obj_ids=[4])
    with pytest.raises(DatasetError, match="expected a BOP models folder or a .ply"):
        load_objects(tmp_path / "model.obj")
