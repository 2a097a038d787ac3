"""PLY meshes: what is read from ascii and binary files, and how broken files are refused."""

from __future__ import annotations

import numpy as np
import pytest

from bislim6d.runtime.errors import DatasetError
from bislim6d.runtime.ply import Mesh, read_ply, write_ply

ASCII_HEADER = """ply
format ascii 1.0
comment a unit square and a triangle above it
element vertex 5
property float x
property float y
property float z
property uchar red
property uchar green
property uchar blue
element face 2
property list uchar int vertex_indices
end_header
"""
ASCII_BODY = """0 0 0 255 0 0
1 0 0 0 255 0
1 1 0 0 0 255
0 1 0 10 20 30
0.5 0.5 2 1 2 3
4 0 1 2 3
3 0 1 4
"""


def test_ascii_quads_are_fanned_into_triangles_with_colours(tmp_path):
    path = tmp_path / "square.ply"
    path.write_text(ASCII_HEADER + ASCII_BODY)
    mesh = read_ply(path)
    assert mesh.vertices.shape == (5, 3) and mesh.vertices[4].tolist() == [0.5, 0.5, 2.0]
    assert mesh.faces.tolist() == [[0, 1, 2], [0, 2, 3], [0, 1, 4]]
    assert mesh.colors[3].tolist() == [10, 20, 30] and mesh.normals is None


def test_binary_round_trip_keeps_vertices_faces_colours_and_normals(tmp_path):
    rng = np.random.default_rng(0)
    mesh = Mesh(
        rng.normal(size=(6, 3)) * 50,
        np.array([[0, 1, 2], [2, 3, 4], [4, 5, 0]]),
        rng.integers(0, 256, (6, 3)).astype(np.uint8),
        np.tile([0.0, 0.0, 1.0], (6, 1)),
    )
    write_ply(tmp_path / "m.ply", mesh)
    back = read_ply(tmp_path / "m.ply")
    np.testing.assert_allclose(back.vertices, mesh.vertices, rtol=1e-6)
    assert back.faces.tolist() == mesh.faces.tolist()
    assert np.array_equal(back.colors, mesh.colors)
    np.testing.assert_allclose(back.normals, mesh.normals)


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("0 1 0 10 20 30\n0.5 0.5 2 1 2 3\n4 0 1 2 3\n3 0 1 4\n", "", "ends after 3 of 5 vertex"),
        ("1 1 0 0 0 255", "1 1 0 0 0", "vertex row 3 has 5 values, expected 6"),
        ("0 1 0 10", "0 one 0 10", "vertex rows hold values that are not numbers"),
        ("3 0 1 4", "3 0 1", "face row 2 announces 3 indices and holds 2"),
        ("3 0 1 4", "3 0 1 9", "face indices outside the 5 vertices"),
        ("vertex 5", "vertex five", "expected 'element NAME COUNT'"),
        ("property float z", "property real z", "unknown property type 'real'"),
        ("ply\nformat", "solid\nformat", "not a PLY file"),
    ],
)
def test_broken_ascii_files_name_the_problem(tmp_path, old, new, message):
    path = tmp_path / "broken.ply"
    text = ASCII_HEADER + ASCII_BODY
    assert old in text
    path.write_text(text.replace(old, new))
    with pytest.raises(DatasetError, match=message) as error:
        read_ply(path)
    assert str(error.value).startswith(f"{path}: ")


def test_a_truncated_binary_file_names_the_element_it_ends_in(tmp_path):
    mesh = Mesh(np.eye(3) * 10, np.array([[0, 1, 2]] * 4))
    write_ply(tmp_path / "m.ply", mesh)
    data = (tmp_path / "m.ply").read_bytes()
    for cut, element in ((60, "3 vertex"), (6, "4 face")):  # faces: 4 x 13 bytes
        (tmp_path / "cut.ply").write_bytes(data[:-cut])
        with pytest.raises(DatasetError, match=f"ends inside the {element} records"):
            read_ply(tmp_path / "cut.ply")
