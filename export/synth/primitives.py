"""Simple meshes (box, cylinder, sphere) used as distractors and occluders.

All are centred on the origin with unit size (box edges 1, cylinder radius 0.5 and
height 1, sphere radius 0.5); the scene scales them per axis. Colours are white: the
renderer tints them per draw.
"""

from __future__ import annotations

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
