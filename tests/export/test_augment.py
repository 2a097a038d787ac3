"""Geometry-consistent augmentation: the warped image, pose and intrinsics agree."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from bislim6d.export.augment import (
    AugmentConfig,
    apply_warp,
    letterbox_matrix,
    rotation_about,
    sample_warp,
)
from bislim6d.runtime.keypoints import box_keypoints, project
from bislim6d.runtime.letterbox import Letterbox

K = np.array([[572.4, 0, 325.3], [0, 573.6, 242.0], [0, 0, 1.0]])
POINTS = box_keypoints(np.array([-40.0, -30.0, -50.0]), np.array([80.0, 60.0, 100.0]))
R = np.array([[0.36, 0.48, -0.8], [-0.8, 0.6, 0.0], [0.48, 0.64, 0.6]])
T = np.array([60.0, -40.0, 800.0])


def _apply_h(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    homogeneous = np.c_[pts, np.ones(len(pts))] @ H.T
    return homogeneous[:, :2] / homogeneous[:, 2:]


@pytest.mark.parametrize("seed", range(5))
def test_warped_projections_equal_projections_of_the_updated_pose(seed: int) -> None:
    rng = np.random.default_rng(seed)
    warp = sample_warp(rng, K, (480, 640), (320, 416), AugmentConfig(rotation_deg=30, tilt_deg=10))
    before = project(POINTS, R, T, K)
    after = project(POINTS, warp.rotation @ R, warp.rotation @ T, warp.K)
    np.testing.assert_allclose(_apply_h(warp.homography, before), after, atol=1e-6)
    assert np.allclose(warp.rotation @ warp.rotation.T, np.eye(3))


@pytest.mark.parametrize("axis", range(3))
def test_rotation_about_an_axis_is_the_right_handed_rotation(axis: int) -> None:
    rotation_vector = np.zeros(3)
    rotation_vector[axis] = 0.3
    np.testing.assert_allclose(rotation_about(axis, 0.3), cv2.Rodrigues(rotation_vector)[0])


def test_tilt_moves_the_optical_axis_and_zero_tilt_keeps_it() -> None:
    rolled = sample_warp(np.random.default_rng(1), K, (480, 640), (480, 640), AugmentConfig())
    tilted = sample_warp(
        np.random.default_rng(1), K, (480, 640), (480, 640), AugmentConfig(tilt_deg=10)
    )
    np.testing.assert_allclose(rolled.rotation[2], [0, 0, 1], atol=1e-12)  # roll only
    tilt = np.degrees(np.arccos(tilted.rotation[2, 2]))
    assert 0.1 < tilt <= np.degrees(np.arccos(np.cos(np.radians(10)) ** 2)) + 1e-9
    np.testing.assert_allclose(tilted.K, rolled.K)  # same zoom and shift draws


def test_letterbox_matrix_is_the_runtime_letterbox() -> None:
    pts = np.random.default_rng(0).uniform(0, 600, (20, 2))
    box = Letterbox.fit((481, 637), (416, 416))
    np.testing.assert_allclose(
        _apply_h(letterbox_matrix((481, 637), (416, 416)), pts), box.to_input(pts), atol=1e-9
    )


def test_apply_warp_moves_a_bright_dot_where_the_homography_says() -> None:
    image = np.zeros((480, 640, 3), np.uint8)
    image[200:203, 300:303] = 255  # dot centred on pixel (301, 201)
    warp = sample_warp(np.random.default_rng(3), K, (480, 640), (320, 416), AugmentConfig())
    out = apply_warp(image, warp, (320, 416), pad=0)
    ys, xs = np.nonzero(out[:, :, 0] > 60)
    expected = _apply_h(warp.homography, np.array([[301.0, 201.0]]))[0]
    assert np.hypot(xs.mean() - expected[0], ys.mean() - expected[1]) < 0.75
