"""Direct pose channels (format 2): encoding, decoding and fusion with the PnP pose.

A predictor of a model with ``direct_pose = "allocentric-6d+log-depth"`` carries 7 more
channels after its classes:

* 0..5: the first two columns of the *allocentric* rotation ``R_allo``, the object's
  rotation relative to the viewing ray through its keypoint-0 centre. The camera-frame
  rotation is ``R = R_ray R_allo``, with ``R_ray`` the smallest rotation taking the optical
  axis (0, 0, 1) onto that ray. An object moved across the image along with the camera
  ray keeps its appearance and its allocentric rotation, so crops and shifts of training
  images do not change the target;
* 6: ``log(z / f)``, with z the depth (mm) of the keypoint-0 centre and f the focal
  length (px, mean of fx and fy) of the network input. Zooming an image scales f and the
  object's apparent size together, so the value is unchanged by it.

The two columns are orthonormalised by Gram-Schmidt when decoded; everything is
vectorised over detections.
"""

from __future__ import annotations

import numpy as np

NUM_DIRECT_CHANNELS = 7
DEPTH_CHANNEL = 6  # log(z / f) in the direct channels


def rotation_from_6d(columns: np.ndarray) -> np.ndarray:
    """(M, 6) two rotation columns, not necessarily orthonormal -> (M, 3, 3) rotations."""
    a1, a2 = columns[:, :3], columns[:, 3:6]
    b1 = a1 / np.maximum(np.linalg.norm(a1, axis=1, keepdims=True), 1e-12)
    b2 = a2 - (b1 * a2).sum(axis=1, keepdims=True) * b1
    b2 /= np.maximum(np.linalg.norm(b2, axis=1, keepdims=True), 1e-12)
    return np.stack([b1, b2, np.cross(b1, b2)], axis=2)


def ray_rotation(points: np.ndarray) -> np.ndarray:
    """(M, 3, 3) smallest rotations taking (0, 0, 1) to the directions of points (M, 3).

    ``R = I + [v]x + [v]x^2 / (1 + c)`` with ``v = e_z x q``, ``c = q_z`` for the unit
    direction q (Rodrigues' formula); points must lie in front of the camera (z > 0).
    """
    q = points / np.linalg.norm(points, axis=1, keepdims=True)
    qx, qy, qz = q[:, 0], q[:, 1], q[:, 2]
    k = 1.0 / (1.0 + qz)
    R = np.empty((len(q), 3, 3))
    R[:, 0] = np.stack([1 - k * qx * qx, -k * qx * qy, qx], axis=1)
    R[:, 1] = np.stack([-k * qx * qy, 1 - k * qy * qy, qy], axis=1)
    R[:, 2] = np.stack([-qx, -qy, qz], axis=1)
    return R


def encode_direct(R: np.ndarray, centres_cam: np.ndarray, focal_px: float) -> np.ndarray:
    """Direct channel targets of objects.

    Args:
        R: (M, 3, 3) model -> camera rotations.
        centres_cam: (M, 3) mm camera coordinates of each object's keypoint-0 centre.
        focal_px: focal length of the network input, px.

    Returns:
        (M, 7) float64: R_allo's first two columns, then log(z / f).
    """
    R_allo = np.transpose(ray_rotation(centres_cam), (0, 2, 1)) @ R
    columns = np.concatenate([R_allo[:, :, 0], R_allo[:, :, 1]], axis=1)
    return np.concatenate([columns, np.log(centres_cam[:, 2:3] / focal_px)], axis=1)


def focal_length(K: np.ndarray) -> float:
    """The focal length f of the depth channel: the mean of fx and fy of K (3, 3), px."""
    return 0.5 * float(K[0, 0] + K[1, 1])


def direct_depth(direct: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(M,) mm depth of the keypoint-0 centres from direct channels (M, 7) whose depth
    channel is log(z / f) for the focal length of K (3, 3)."""
    return np.exp(direct[:, DEPTH_CHANNEL]) * focal_length(K)


def decode_direct(
    direct: np.ndarray, centres_px: np.ndarray, centres_mm: np.ndarray, K: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Poses from direct channels.

    Args:
        direct: (M, 7) channels whose depth channel is log(z / f) for the focal length of
            ``K`` (the network input's value plus log of the letterbox scale).
        centres_px: (M, 2) image px of each object's keypoint-0 centre (decoded keypoint 0).
        centres_mm: (M, 3) mm the keypoint-0 centre in each object's model frame.
        K: (3, 3) intrinsics of the image.

    Returns:
        R (M, 3, 3) and t (M, 3) mm, model -> camera.
    """
    z = direct_depth(direct, K)
    pixels = np.concatenate([centres_px, np.ones((len(centres_px), 1))], axis=1)
    rays = np.linalg.solve(K, pixels.T).T
    centres_cam = rays / rays[:, 2:3] * z[:, None]
    R = ray_rotation(centres_cam) @ rotation_from_6d(direct[:, :6])
    t = centres_cam - np.einsum("mij,mj->mi", R, centres_mm)
    return R, t


def with_depth(R: np.ndarray, t: np.ndarray, centre_mm: np.ndarray, depth_mm: float) -> np.ndarray:
    """Translation (3,) mm that moves an object's centre along its ray to ``depth_mm``.

    The object keeps rotation R (3, 3) and its centre's image position; ``centre_mm``
    (3,) is the keypoint-0 centre in the model frame and t (3,) mm the translation to
    correct.
    """
    centre_cam = R @ centre_mm + t
    return centre_cam * (depth_mm / centre_cam[2]) - R @ centre_mm
