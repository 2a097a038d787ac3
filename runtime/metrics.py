"""Pose error metrics, numpy and OpenCV only; reusable by the torch side.

Poses map model points to the camera: ``x_cam = R @ x + t`` (R (3, 3), t (3,) mm).
``points`` are the model's vertices (N, 3) mm (BOP ``models_eval`` meshes when available).

* 2D projection error (Brachmann et al., CVPR 2016): mean pixel distance between the
  points projected with the estimated and with the true pose; correct when <= 5 px.
* ADD (Hinterstoisser et al., ACCV 2012): mean 3D distance between the points under both
  poses; correct when <= 0.1 diameter.
* ADD-S (same paper; objects with symmetries): mean over the true-posed points of the
  distance to the nearest estimated-posed point, found exactly with a k-d tree.
* ADD(-S): ADD-S for symmetric objects, ADD otherwise.
* 5cm5deg (Shotton et al., CVPR 2013): translation error (Euclidean, mm) <= 50 and
  rotation error <= 5 degrees, the rotation error being the angle of ``R_est^T R_gt``
  after re-orthonormalising both.
"""

from __future__ import annotations

import cv2
import numpy as np

from .bop import orthonormalize
from .keypoints import project

PROJECTION_THRESHOLD_PX = 5.0
ADD_THRESHOLD_DIAMETER = 0.1
TRANSLATION_THRESHOLD_MM = 50.0
ROTATION_THRESHOLD_DEG = 5.0
#: FLANN's single k-d tree (exact search: it ignores ``checks``, and ``eps`` stays 0).
_KDTREE_SINGLE = {"algorithm": 4, "leaf_max_size": 10}


def transform(points: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Points (N, 3) mm in the model frame -> camera frame (N, 3) mm."""
    return np.asarray(points, np.float64) @ np.asarray(R, np.float64).T + np.reshape(t, (1, 3))


def projection_error(points, R_est, t_est, R_gt, t_gt, K) -> float:
    """Mean 2D distance (px) between points projected with the estimated and true pose."""
    diff = project(points, R_est, t_est, K) - project(points, R_gt, t_gt, K)
    return float(np.mean(np.linalg.norm(diff, axis=1)))


def add_error(points, R_est, t_est, R_gt, t_gt) -> float:
    """ADD: mean 3D distance (mm) between corresponding points under both poses."""
    diff = transform(points, R_est, t_est) - transform(points, R_gt, t_gt)
    return float(np.mean(np.linalg.norm(diff, axis=1)))


def nearest_distances(queries: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distance (mm) from each query (M, 3) to its nearest point of ``points`` (N, 3): (M,).

    Exact: FLANN's single k-d tree (OpenCV) finds each nearest point in float32, and the
    distance to it is computed again in float64.
    """
    points = np.ascontiguousarray(points, np.float64)
    queries = np.ascontiguousarray(queries, np.float64)
    index = cv2.flann_Index(points.astype(np.float32), _KDTREE_SINGLE)
    nearest, _ = index.knnSearch(queries.astype(np.float32), 1)
    return np.linalg.norm(queries - points[nearest[:, 0]], axis=1)


def adds_error(points, R_est, t_est, R_gt, t_gt) -> float:
    """ADD-S: mean over true-posed points of the distance (mm) to the nearest estimated-posed point.

    Both point sets are taken relative to ``t_est`` (coordinates of the object's size,
    where float32 search is precise).
    """
    est = transform(points, R_est, np.zeros(3))
    gt = transform(points, R_gt, np.reshape(t_gt, 3) - np.reshape(t_est, 3))
    return float(np.mean(nearest_distances(gt, est)))


def add_s_error(points, R_est, t_est, R_gt, t_gt, symmetric: bool) -> float:
    """ADD(-S): ADD-S when the object is symmetric, ADD otherwise (mm)."""
    error = adds_error if symmetric else add_error
    return error(points, R_est, t_est, R_gt, t_gt)


def rotation_error_deg(R_est: np.ndarray, R_gt: np.ndarray) -> float:
    """Angle (degrees) of the relative rotation, both rotations re-orthonormalised first."""
    relative = orthonormalize(R_est).T @ orthonormalize(R_gt)
    cos = np.clip((np.trace(relative) - 1.0) / 2.0, -1.0, 1.0)
    return float(np.degrees(np.arccos(cos)))


def translation_error_mm(t_est: np.ndarray, t_gt: np.ndarray) -> float:
    """Euclidean distance (mm) between the translations."""
    return float(np.linalg.norm(np.reshape(t_est, 3) - np.reshape(t_gt, 3)))


def depth_error_percent(t_est: np.ndarray, t_gt: np.ndarray) -> float:
    """|z_est - z_gt| / z_gt in percent, z the translations' depth (t: (3,) mm)."""
    z_gt = float(np.reshape(t_gt, 3)[2])
    return 100.0 * abs(float(np.reshape(t_est, 3)[2]) - z_gt) / z_gt


def pose_errors(points, R_est, t_est, R_gt, t_gt, K, symmetric: bool) -> dict[str, float]:
    """All errors of one estimate: ``proj_px``, ``add_s_mm``, ``rot_deg``, ``trans_mm``,
    ``depth_pct``."""
    return {
        "proj_px": projection_error(points, R_est, t_est, R_gt, t_gt, K),
        "add_s_mm": add_s_error(points, R_est, t_est, R_gt, t_gt, symmetric),
        "rot_deg": rotation_error_deg(R_est, R_gt),
        "trans_mm": translation_error_mm(t_est, t_gt),
        "depth_pct": depth_error_percent(t_est, t_gt),
    }


def pose_correct(errors: dict[str, float], diameter: float) -> dict[str, bool]:
    """Pass/fail of ``proj_5px``, ``add_s_01d`` and ``5cm5deg`` given ``pose_errors``."""
    return {
        "proj_5px": errors["proj_px"] <= PROJECTION_THRESHOLD_PX,
        "add_s_01d": errors["add_s_mm"] <= ADD_THRESHOLD_DIAMETER * diameter,
        "5cm5deg": errors["trans_mm"] <= TRANSLATION_THRESHOLD_MM
        and errors["rot_deg"] <= ROTATION_THRESHOLD_DEG,
    }
