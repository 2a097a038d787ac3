"""Small generated meshes and a test camera for the synth tests."""

from __future__ import annotations

import numpy as np

from bislim6d.export.synth.primitives import box_mesh
from bislim6d.runtime.ply import Mesh

WIDTH, HEIGHT = 320, 240
#: Intrinsics with fx != fy and an off-centre principal point, to catch axis mix-ups.
K_TEST = np.array([[300.0, 0.0, 171.3], [0.0, 280.0, 112.6], [0.0, 0.0, 1.0]])


def coloured_box(size_mm: tuple[float, float, float]) -> Mesh:
    """A box of the given edge lengths (mm) centred at the origin, grey, flat normals."""
    mesh = box_mesh()
    return Mesh(
        mesh.vertices * np.asarray(size_mm),
        mesh.faces,
        np.full_like(mesh.colors, 200),
        mesh.normals,
    )
