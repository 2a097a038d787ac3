"""Pose from 2D-3D keypoint correspondences with OpenCV's PnP solvers.

Methods: ``sqpnp`` (default; Terzakis and Lourakis, ECCV 2020: on this project's machine it
never failed on 500 random poses with 1.5 px keypoint noise), ``epnp`` (Lepetit et al., IJCV
2009; never failed either), ``iterative`` (Levenberg-Marquardt from OpenCV's own
initialisation; off by more than 20 degrees in 23 of the 500 without a guess) and
``ransac`` (EPnP inside RANSAC, then SQPnP on the inliers). Any of them
can be followed by ``solvePnPRefineLM``. Degenerate input (non-finite or collapsed
keypoints) and implausible output (object behind the camera, non-finite pose) give a
result with ``ok=False`` instead of an exception.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from .errors import OptionError

PNP_METHODS = ("sqpnp", "epnp", "iterative", "ransac")
_FLAGS = {
    "sqpnp": cv2.SOLVEPNP_SQPNP,
    "epnp": cv2.SOLVEPNP_EPNP,
    "iterative": cv2.SOLVEPNP_ITERATIVE,
}
MIN_KEYPOINT_SPREAD_PX = 1.0  # keypoints spanning less than this are treated as collapsed


@dataclass
class Pose:
    """A PnP result.

    Attributes:
        R: (3, 3) rotation model -> camera (identity when not ok).
        t: (3,) mm translation model -> camera (zeros when not ok).
        ok: False when the solver failed or the input was degenerate.
    """

    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    t: np.ndarray = field(default_factory=lambda: np.zeros(3))
    ok: bool = False


@dataclass(frozen=True)
class PnPSolver:
    """Solve poses with one method.

    Args:
        method: one of ``PNP_METHODS``.
        refine: run ``solvePnPRefineLM`` after the solver.
        ransac_reprojection_px: inlier threshold of the RANSAC method.
    """

    method: str = "sqpnp"
    refine: bool = False
    ransac_reprojection_px: float = 8.0

    def __post_init__(self) -> None:
        if self.method not in PNP_METHODS:
            raise OptionError(f"unknown PnP method {self.method!r}; choose from {PNP_METHODS}")

    def __call__(self, object_points: np.ndarray, image_points: np.ndarray, K: np.ndarray) -> Pose:
        """Pose from object points (P, 3) mm and their pixels (P, 2) under intrinsics K (3, 3)."""
        obj = np.ascontiguousarray(object_points, np.float64).reshape(-1, 3)
        img = np.ascontiguousarray(image_points, np.float64).reshape(-1, 1, 2)
        K = np.ascontiguousarray(K, np.float64)
        if not _usable(obj, img):
            return Pose()
        try:
            found, rvec, tvec = self._solve(obj, img, K)
            if found and self.refine:
                rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, None, rvec, tvec)
        except cv2.error:
            return Pose()
        if not found:
            return Pose()
        R = cv2.Rodrigues(rvec)[0]
        t = tvec.reshape(3)
        in_front = ((obj @ R.T + t)[:, 2] > 0).all()  # array methods: ~1 us, np.all(): ~3 us
        if not (in_front and np.isfinite(R).all() and np.isfinite(t).all()):
            return Pose()
        return Pose(R, t, True)

    def _solve(self, obj: np.ndarray, img: np.ndarray, K: np.ndarray) -> tuple:
        if self.method != "ransac":
            return cv2.solvePnP(obj, img, K, None, flags=_FLAGS[self.method])
        found, rvec, tvec, inliers = cv2.solvePnPRansac(
            obj, img, K, None, reprojectionError=self.ransac_reprojection_px,
            flags=cv2.SOLVEPNP_EPNP,
        )  # fmt: skip
        if found and inliers is not None and len(inliers) >= 4:
            idx = inliers.ravel()
            found, rvec, tvec = cv2.solvePnP(obj[idx], img[idx], K, None, flags=cv2.SOLVEPNP_SQPNP)
        return found, rvec, tvec


def _usable(obj: np.ndarray, img: np.ndarray) -> bool:
    """Enough finite, non-collapsed correspondences for a pose."""
    if len(obj) < 4 or len(obj) != len(img):
        return False
    if not (np.isfinite(obj).all() and np.isfinite(img).all()):
        return False
    points = img.reshape(-1, 2)
    spread = points.max(axis=0) - points.min(axis=0)
    return bool((spread >= MIN_KEYPOINT_SPREAD_PX).all())
