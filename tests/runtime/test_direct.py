"""Direct pose channels (format 2): poses decoded from them, and the three pose modes.

The encoder here is written from the format's description (docs/model_format.md) with
OpenCV's Rodrigues, independently of ``runtime.direct`` (it is the oracle).
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from bislim6d.runtime.contract import DIRECT_POSE
from bislim6d.runtime.direct import ray_rotation, rotation_from_6d, with_depth
from bislim6d.runtime.errors import OptionError
from bislim6d.runtime.keypoints import project
from bislim6d.runtime.letterbox import Letterbox
from bislim6d.runtime.postprocess import PostProcessor

from .helpers import encode_at, make_spec, rotation, rotation_error_deg

K = np.array([[600.0, 0.0, 330.0], [0.0, 590.0, 236.0], [0.0, 0.0, 1.0]])
IMAGE_HW = (480, 640)


def direct_channels(R: np.ndarray, centre_cam: np.ndarray, focal_input: float) -> np.ndarray:
    """(7,): the allocentric rotation's first two columns and log(z / f)."""
    ray = centre_cam / np.linalg.norm(centre_cam)
    axis = np.cross([0.0, 0.0, 1.0], ray)
    angle = np.arccos(ray[2])
    R_ray = cv2.Rodrigues(axis / np.linalg.norm(axis) * angle)[0]
    R_allo = R_ray.T @ R
    return np.concatenate([R_allo[:, 0], R_allo[:, 1], [np.log(centre_cam[2] / focal_input)]])


def scene(seed: int = 0, keypoint_scale: float = 1.0):
    """A direct model's spec, raw output for one object, letterbox, and the true R, t.

    ``keypoint_scale`` != 1 spreads the encoded keypoints about their centroid by that
    factor (what a depth error of a keypoint network looks like); the direct channels stay
    exact.
    """
    rng = np.random.default_rng(seed)
    spec = make_spec(2, input_size=(320, 416))
    spec.direct_pose = DIRECT_POSE
    R = rotation(rng)
    t = np.array([rng.uniform(-80, 80), rng.uniform(-60, 60), rng.uniform(700, 1100)])
    letterbox = Letterbox.fit(IMAGE_HW, spec.input_size)
    keypoints = letterbox.to_input(project(spec.keypoints_3d[1], R, t, K))
    keypoints[1:] = keypoints[0] + keypoint_scale * (keypoints[1:] - keypoints[0])
    focal_input = 0.5 * (K[0, 0] + K[1, 1]) * np.mean(letterbox.scale_xy)
    direct = direct_channels(R, R @ spec.keypoints_3d[1][0] + t, focal_input)
    raw = np.zeros((spec.num_predictors, spec.num_channels))
    raw[:, 18] = -12.0
    col, row = (int(v) for v in keypoints[0] // 16)
    encode_at(spec, raw, 1, row, col, keypoints, 1, direct=direct)
    return spec, raw.astype(np.float32), letterbox, R, t


@pytest.mark.parametrize("seed", range(5))
def test_direct_pose_is_the_encoded_pose(seed):
    spec, raw, letterbox, R, t = scene(seed)
    (det,) = PostProcessor(spec, pose="direct")(raw, letterbox, K)
    assert det.pose_ok and rotation_error_deg(det.R, R) < 1e-3
    np.testing.assert_allclose(det.t, t, atol=1e-2)


def test_fused_pose_takes_the_depth_from_the_direct_channels():
    spec, raw, letterbox, R, t = scene(3, keypoint_scale=1.1)  # keypoints 10 % too spread
    (pnp,) = PostProcessor(spec, pose="pnp")(raw, letterbox, K)
    (fused,) = PostProcessor(spec, pose="fused")(raw, letterbox, K)
    centre = spec.keypoints_3d[1][0]
    true_depth = (R @ centre + t)[2]
    assert abs((pnp.R @ centre + pnp.t)[2] - true_depth) > 50  # PnP: the object 10 % closer
    assert abs((fused.R @ centre + fused.t)[2] - true_depth) < 1e-2
    assert np.array_equal(fused.R, pnp.R)
    image_centre = project(centre[None], fused.R, fused.t, K)
    np.testing.assert_allclose(image_centre, project(centre[None], pnp.R, pnp.t, K), atol=1e-9)


def test_pnp_pose_ignores_the_direct_channels():
    spec, raw, letterbox, R, t = scene(1)
    raw[:, 19 + spec.num_classes :] = 0.0
    (det,) = PostProcessor(spec, pose="pnp")(raw, letterbox, K)
    assert rotation_error_deg(det.R, R) < 0.01
    np.testing.assert_allclose(det.t, t, atol=0.5)


def test_the_default_pose_mode_follows_the_model():
    spec = make_spec(2, input_size=(64, 64))
    assert PostProcessor(spec).pose == "pnp"
    spec.direct_pose = DIRECT_POSE
    assert PostProcessor(spec).pose != "pnp"


def test_direct_modes_need_a_model_with_direct_channels():
    spec = make_spec(2, input_size=(64, 64))
    with pytest.raises(OptionError, match="needs a model with direct pose channels"):
        PostProcessor(spec, pose="fused")
    with pytest.raises(OptionError, match="unknown pose mode 'euler'"):
        PostProcessor(spec, pose="euler")


def test_six_numbers_give_a_rotation_whose_first_column_they_point_along():
    columns = np.random.default_rng(4).normal(size=(50, 6))
    R = rotation_from_6d(columns)
    np.testing.assert_allclose(
        R.transpose(0, 2, 1) @ R, np.broadcast_to(np.eye(3), R.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(R), 1.0)
    first = columns[:, :3] / np.linalg.norm(columns[:, :3], axis=1, keepdims=True)
    np.testing.assert_allclose(R[:, :, 0], first)


def test_ray_rotation_turns_the_optical_axis_onto_the_ray():
    points = np.random.default_rng(5).uniform([-500, -400, 200], [500, 400, 2000], (20, 3))
    R = ray_rotation(points)
    rays = points / np.linalg.norm(points, axis=1, keepdims=True)
    np.testing.assert_allclose(R[:, :, 2], rays, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0)


def test_with_depth_moves_the_object_along_its_ray():
    R = rotation(np.random.default_rng(6))
    t, centre = np.array([40.0, -30.0, 800.0]), np.array([5.0, 10.0, -20.0])
    moved = with_depth(R, t, centre, 1000.0)
    before, after = R @ centre + t, R @ centre + moved
    assert np.isclose(after[2], 1000.0)
    np.testing.assert_allclose(after / after[2], before / before[2])
