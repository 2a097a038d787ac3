"""Camera geometry for rendering: an OpenGL projection built exactly from K, and pose sampling.

Conventions are BOP/OpenCV: camera x right, y down, z forward; a model point X maps to
``x_cam = R @ X + t`` (mm) and to pixel ``(u, v) = K x_cam / z`` with pixel centres at
integer coordinates (``bislim6d.runtime.keypoints.project``).
"""

from __future__ import annotations

import numpy as np


def gl_projection(K: np.ndarray, width: int, height: int, near: float, far: float) -> np.ndarray:
    """OpenGL projection (4, 4) that rasterises camera points exactly where K projects them.

    Window pixel column i spans [i, i+1) in GL, with its centre at i + 0.5, which is where
    OpenCV puts pixel coordinate u = i; so the window coordinate is u + 0.5 (same for v).
    Image row v is mapped to window y = v + 0.5 without flipping, so the buffer read back
    from GL (bottom row first) comes out in image order, row 0 at the top.

    Args:
        K: (3, 3) intrinsics (fx, fy, cx, cy, optional skew K[0, 1]).
        width, height: px, the size of the render target.
        near, far: mm, clipping distances along z.

    Returns:
        (4, 4) float64 matrix mapping homogeneous camera points (mm) to clip coordinates.
    """
    fx, skew, cx = K[0, 0], K[0, 1], K[0, 2]
    fy, cy = K[1, 1], K[1, 2]
    P = np.zeros((4, 4))
    P[0] = [2 * fx / width, 2 * skew / width, 2 * (cx + 0.5) / width - 1, 0]
    P[1] = [0, 2 * fy / height, 2 * (cy + 0.5) / height - 1, 0]
    P[2] = [0, 0, (far + near) / (far - near), -2 * far * near / (far - near)]
    P[3] = [0, 0, 1, 0]
    return P


def shifted_intrinsics(K: np.ndarray, x0: float, y0: float) -> np.ndarray:
    """K (3, 3) of the window whose top-left pixel is image pixel (x0, y0)."""
    K = np.array(K, dtype=np.float64)
    K[0, 2] -= x0
    K[1, 2] -= y0
    return K


def look_at_rotation(view_dir: np.ndarray, up: np.ndarray, roll: float = 0.0) -> np.ndarray:
    """Rotation (3, 3) model -> camera for a camera looking along ``view_dir`` (model frame).

    The model's ``up`` (3,) projects upward in the image (towards negative v), then the
    image is rolled by ``roll`` radians about the optical axis.
    """
    z = view_dir / np.linalg.norm(view_dir)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-8:  # looking straight along up: any horizontal x will do
        x = np.cross(z, np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0]))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    c, s = np.cos(roll), np.sin(roll)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]) @ R


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation (3, 3) taking unit direction a (3,) to unit direction b (3,)."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    v, c = np.cross(a, b), float(a @ b)
    if c < -1 + 1e-9:  # opposite: turn half a circle about any axis orthogonal to a
        axis = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
        axis /= np.linalg.norm(axis)
        return 2 * np.outer(axis, axis) - np.eye(3)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """Uniformly distributed rotation (3, 3) (from a random unit quaternion)."""
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def backproject(u: float, v: float, z: float, K: np.ndarray) -> np.ndarray:
    """Camera point (3,) mm at depth z (mm) that projects to pixel (u, v) under K (3, 3)."""
    return z * np.linalg.solve(K, np.array([u, v, 1.0]))
