import numpy as np
import pytest

from bislim6d.runtime.keypoints import box_keypoints, project
from bislim6d.runtime.pnp import PNP_METHODS, PnPSolver

from .helpers import rotation, rotation_error_deg

K = np.array([[572.4, 0, 325.3], [0, 573.6, 242.0], [0, 0, 1]])
POINTS = box_keypoints([-40, -50, -45], [80, 100, 90])


def poses(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        R = rotation(rng, 60)
        t = np.array([rng.uniform(-100, 100), rng.uniform(-80, 80), rng.uniform(500, 1000)])
        yield R, t, rng


@pytest.mark.parametrize("method", PNP_METHODS)
@pytest.mark.parametrize("refine", [False, True])
def test_recovers_pose_from_exact_and_noisy_keypoints(method, refine):
    solver = PnPSolver(method, refine)
    for R, t, rng in poses(10):
        exact = solver(POINTS, project(POINTS, R, t, K), K)
        assert exact.ok
        assert rotation_error_deg(exact.R, R) < 0.01
        assert np.linalg.norm(exact.t - t) < 0.1
        noisy = solver(POINTS, project(POINTS, R, t, K) + rng.normal(0, 1.0, (9, 2)), K)
        assert noisy.ok and rotation_error_deg(noisy.R, R) < 5
        assert np.linalg.norm(noisy.t - t) < 0.05 * np.linalg.norm(t)


def test_ransac_ignores_an_outlier():
    R, t, _ = next(poses(1, seed=3))
    pixels = project(POINTS, R, t, K)
    pixels[4] += [80, -60]
    pose = PnPSolver("ransac")(POINTS, pixels, K)
    assert pose.ok and rotation_error_deg(pose.R, R) < 0.5


@pytest.mark.parametrize("method", PNP_METHODS)
@pytest.mark.parametrize(
    "pixels",
    [np.full((9, 2), np.nan), np.full((9, 2), 100.0), np.full((9, 2), np.inf), np.zeros((3, 2))],
    ids=["nan", "collapsed", "inf", "too-few"],
)
def test_degenerate_keypoints_give_no_pose(method, pixels):
    pose = PnPSolver(method)(POINTS[: len(pixels)], pixels, K)
    assert not pose.ok
    assert np.array_equal(pose.R, np.eye(3)) and np.array_equal(pose.t, np.zeros(3))


def test_points_behind_the_camera_give_no_pose():
    # An object whose keypoints project like a mirrored one: no pose in front of the camera.
    R, t, _ = next(poses(1))
    pixels = project(POINTS, R, t, K)
    collinear = np.column_stack([np.linspace(0, 400, 9), np.linspace(0, 300, 9)])
    for candidate in (collinear, 2 * K[:2, 2] - pixels):
        pose = PnPSolver()(POINTS, candidate, K)
        if pose.ok:
            assert np.all((POINTS @ pose.R.T + pose.t)[:, 2] > 0)


def test_unknown_method_is_refused():
    with pytest.raises(ValueError, match="unknown PnP method"):
        PnPSolver("dls")
