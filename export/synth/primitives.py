"""Simple meshes (box, cylinder, sphere, plane) used as distractors, occluders and table.

All are centred on the origin with unit size (box edges 1, cylinder radius 0.5 and
height 1, sphere radius 0.5, plane a unit square in z = 0 facing +z); the scene scales
them per axis. Colours are white: the renderer tints them per draw.

The textured ones also carry texture axes (N, 6) per vertex: vectors tu (3,) and tv (3,)
such that the texture coordinate, in mm, of a vertex drawn with per-axis scale S is
(tu . S, tv . S). A box face or a cap thus gets the planar coordinates of its two
in-plane axes and a cylinder's side its arc length and height, whatever the scale.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bislim6d.runtime.ply import Mesh

from .objects import vertex_normals


def _flat_mesh(vertices: np.ndarray, faces: np.ndarray) -> Mesh:
    """Unshared vertices per face so every triangle gets its own flat normal."""
    vertices = vertices[faces].reshape(-1, 3)
    faces = np.arange(len(vertices)).reshape(-1, 3)
    colors = np.full((len(vertices), 3), 255, np.uint8)
    return Mesh(vertices, faces, colors, vertex_normals(vertices, faces))


def box_mesh() -> Mesh:
    """Unit cube centred at the origin, 12 triangles, flat shaded."""
    bits = (np.arange(8)[:, None] >> np.array([2, 1, 0])) & 1
    corners = bits - 0.5
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([(a, b, c) for a, b, c, d in quads] + [(a, c, d) for a, b, c, d in quads])
    return _flat_mesh(corners.astype(np.float64), faces)


def cylinder_mesh(segments: int = 24) -> Mesh:
    """Cylinder of radius 0.5 and height 1 along z, centred at the origin."""
    angle = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack([0.5 * np.cos(angle), 0.5 * np.sin(angle)], axis=1)
    vertices = np.vstack(
        [np.c_[ring, np.full(segments, -0.5)], np.c_[ring, np.full(segments, 0.5)]]
    )
    vertices = np.vstack([vertices, [[0, 0, -0.5], [0, 0, 0.5]]])
    i, j = np.arange(segments), (np.arange(segments) + 1) % segments
    bottom, top = 2 * segments, 2 * segments + 1
    faces = np.concatenate(
        [
            np.stack([i, j, i + segments], 1),
            np.stack([j, j + segments, i + segments], 1),
            np.stack([np.full(segments, bottom), j, i], 1),
            np.stack([np.full(segments, top), i + segments, j + segments], 1),
        ]
    )
    return Mesh(
        vertices, faces, np.full((len(vertices), 3), 255, np.uint8), vertex_normals(vertices, faces)
    )


def sphere_mesh(rings: int = 12, segments: int = 24) -> Mesh:
    """UV sphere of radius 0.5 centred at the origin."""
    theta = np.pi * np.arange(1, rings) / rings
    phi = 2 * np.pi * np.arange(segments) / segments
    t, p = np.meshgrid(theta, phi, indexing="ij")
    body = 0.5 * np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(
        -1, 3
    )
    vertices = np.vstack([[[0, 0, 0.5]], body, [[0, 0, -0.5]]])
    south = len(vertices) - 1

    def ring_index(r: np.ndarray, s: np.ndarray) -> np.ndarray:
        return 1 + r * segments + s % segments

    s = np.arange(segments)
    faces = [np.stack([np.zeros(segments, int), ring_index(0, s + 1), ring_index(0, s)], 1)]
    for r in range(rings - 2):
        a, b = ring_index(r, s), ring_index(r, s + 1)
        c, d = ring_index(r + 1, s), ring_index(r + 1, s + 1)
        faces += [np.stack([a, b, c], 1), np.stack([b, d, c], 1)]
    last = rings - 2
    faces.append(
        np.stack([np.full(segments, south), ring_index(last, s), ring_index(last, s + 1)], 1)
    )
    faces = np.concatenate(faces)[:, ::-1]  # counter-clockwise seen from outside
    normals = vertices / np.linalg.norm(vertices, axis=1, keepdims=True)
    return Mesh(vertices, faces, np.full((len(vertices), 3), 255, np.uint8), normals)


PRIMITIVES = {"box": box_mesh, "cylinder": cylinder_mesh, "sphere": sphere_mesh}


@dataclass
class TexturedMesh:
    """A mesh with texture axes (N, 6): tu (3,) and tv (3,) per vertex (module docstring)."""

    mesh: Mesh
    tex: np.ndarray


def _planar_axes(positions: np.ndarray, normal_axis: np.ndarray) -> np.ndarray:
    """Texture axes (N, 6) of flat faces: the two coordinates other than the normal's axis."""
    tex = np.zeros((len(positions), 6))
    for i, (point, k) in enumerate(zip(positions, normal_axis, strict=True)):
        a, b = [axis for axis in range(3) if axis != k]
        tex[i, a], tex[i, 3 + b] = point[a], point[b]
    return tex


def textured_box() -> TexturedMesh:
    """Unit cube (as ``box_mesh``) with planar texture axes per face."""
    mesh = box_mesh()
    return TexturedMesh(mesh, _planar_axes(mesh.vertices, np.abs(mesh.normals).argmax(axis=1)))


def textured_cylinder(segments: int = 32) -> TexturedMesh:
    """Cylinder of radius 0.5 and height 1 along z: a smooth side whose seam vertices are
    doubled (the arc-length coordinate runs 0..pi around) and two flat caps."""
    angle = 2 * np.pi * np.arange(segments + 1) / segments
    ring = np.stack([0.5 * np.cos(angle), 0.5 * np.sin(angle)], axis=1)
    ring[-1] = ring[0]  # the seam: the same point twice, exactly
    n = segments + 1
    side = np.vstack([np.c_[ring, np.full(n, -0.5)], np.c_[ring, np.full(n, 0.5)]])
    side_normals = np.tile(np.c_[np.cos(angle), np.sin(angle), np.zeros(n)], (2, 1))
    side_tex = np.zeros((2 * n, 6))
    side_tex[:, 0] = np.tile(0.5 * angle, 2)
    side_tex[:, 5] = side[:, 2]
    i = np.arange(segments)
    side_faces = np.concatenate(
        [np.stack([i, i + 1, i + n], 1), np.stack([i + 1, i + 1 + n, i + n], 1)]
    )
    vertices, normals, tex, faces = [side], [side_normals], [side_tex], [side_faces]
    start = 2 * n
    for z in (-0.5, 0.5):
        cap = np.vstack([[0.0, 0.0, z], np.c_[ring[:-1], np.full(segments, z)]])
        rim = start + 1 + i
        rim_next = start + 1 + (i + 1) % segments
        centre = np.full(segments, start)
        order = [centre, rim_next, rim] if z < 0 else [centre, rim, rim_next]
        vertices.append(cap)
        normals.append(np.tile([0.0, 0.0, np.sign(z)], (segments + 1, 1)))
        tex.append(_planar_axes(cap, np.full(segments + 1, 2)))
        faces.append(np.stack(order, 1))
        start += segments + 1
    vertices = np.vstack(vertices)
    mesh = Mesh(
        vertices,
        np.concatenate(faces),
        np.full((len(vertices), 3), 255, np.uint8),
        np.vstack(normals),
    )
    return TexturedMesh(mesh, np.vstack(tex))


def plane_mesh() -> TexturedMesh:
    """Unit square in z = 0 centred at the origin, facing +z, with planar texture axes."""
    corners = np.array([[-0.5, -0.5, 0.0], [0.5, -0.5, 0.0], [0.5, 0.5, 0.0], [-0.5, 0.5, 0.0]])
    mesh = Mesh(
        corners,
        np.array([[0, 1, 2], [0, 2, 3]]),
        np.full((4, 3), 255, np.uint8),
        np.tile([0.0, 0.0, 1.0], (4, 1)),
    )
    return TexturedMesh(mesh, _planar_axes(corners, np.full(4, 2)))


TEXTURED_PRIMITIVES = {
    "textured_box": textured_box,
    "textured_cylinder": textured_cylinder,
    "plane": plane_mesh,
}
