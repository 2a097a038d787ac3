import numpy as np
import pytest

from bislim6d.runtime import metrics

K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
I3 = np.eye(3)


def rot_z(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def test_add_of_a_pure_translation_is_its_length():
    points = np.random.default_rng(0).normal(size=(50, 3)) * 30
    t = np.array([0.0, 0.0, 1000.0])
    assert np.isclose(metrics.add_error(points, I3, t + [3, 4, 0], I3, t), 5.0)


def test_add_of_a_rotation_by_hand():
    # Points at distance r from the z axis, rotated by 90 deg about z: each moves r * sqrt(2).
    points = np.array([[10.0, 0, 0], [0, 20.0, 0], [-30.0, 0, 5]])
    t = np.array([0.0, 0, 500])
    expected = np.mean([10, 20, 30]) * np.sqrt(2)
    assert np.isclose(metrics.add_error(points, rot_z(90), t, I3, t), expected)


def test_adds_of_a_symmetric_object_ignores_the_symmetry():
    # A square of 4 points is symmetric under 90 deg about z: ADD-S 0, ADD large.
    points = np.array([[50.0, 0, 0], [0, 50, 0], [-50, 0, 0], [0, -50, 0]])
    t = np.array([0.0, 0, 800])
    assert metrics.adds_error(points, rot_z(90), t, I3, t) < 1e-9
    assert np.isclose(metrics.add_error(points, rot_z(90), t, I3, t), 50 * np.sqrt(2))
    assert metrics.add_s_error(points, rot_z(90), t, I3, t, symmetric=True) < 1e-9


def test_adds_by_hand_nearest_neighbour():
    # Estimated points shifted by 1 mm along x; the nearest of each GT point is at 1 mm
    # except where a neighbour is closer.
    points = np.array([[0.0, 0, 0], [10.0, 0, 0], [1.5, 0, 0]])
    t = np.array([0.0, 0, 100])
    # est = points + (1,0,0) = {1, 11, 2.5}; gt = {0, 10, 1.5}: nearest 1, 1, 0.5
    assert np.isclose(metrics.adds_error(points, I3, t + [1, 0, 0], I3, t), (1 + 1 + 0.5) / 3)


def brute_force_adds(points, R_est, t_est, R_gt, t_gt):
    est = points @ R_est.T + t_est
    gt = points @ R_gt.T + t_gt
    return np.mean([np.min(np.linalg.norm(est - g, axis=1)) for g in gt])


@pytest.mark.parametrize(
    ("count", "seed", "offset_mm"),
    [(1, 0, 5.0), (7, 1, 0.0), (300, 2, 30.0), (2500, 3, 2.0), (2500, 4, 800.0)],
)
def test_adds_kd_tree_equals_brute_force(count, seed, offset_mm):
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(count, 3)) * [40, 20, 60]
    R_est, R_gt = rot_z(rng.uniform(0, 360)), rot_z(rng.uniform(0, 360)) @ rot_z(3).T
    t_gt = np.array([10.0, -20, 700])
    t_est = t_gt + rng.normal(size=3) * offset_mm
    expected = brute_force_adds(points, R_est, t_est, R_gt, t_gt)
    assert np.isclose(metrics.adds_error(points, R_est, t_est, R_gt, t_gt), expected, rtol=1e-6)


def test_nearest_distances_with_duplicate_points():
    points = np.repeat(np.array([[0.0, 0, 0], [10, 0, 0]]), 50, axis=0)
    queries = np.array([[1.0, 0, 0], [6, 0, 0], [10, 3, 4]])
    np.testing.assert_allclose(metrics.nearest_distances(queries, points), [1, 4, 5])


def test_projection_error_by_hand():
    points = np.array([[0.0, 0, 0]])
    # At depth 1000 mm with f = 500 px, 10 mm sideways is 5 px.
    t = np.array([0.0, 0, 1000])
    assert np.isclose(metrics.projection_error(points, I3, t + [10, 0, 0], I3, t, K), 5.0)


def test_rotation_error_orthonormalises():
    R = rot_z(30)
    assert np.isclose(metrics.rotation_error_deg(R, I3), 30)
    noisy = rot_z(3) + 0.005 * np.array([[0, 1, 0], [0, 0, 0], [0, 0, 0]])
    assert abs(metrics.rotation_error_deg(noisy, I3) - 3) < 0.5


@pytest.mark.parametrize(
    ("shift", "angle", "expected"),
    [
        (4.9, 0.0, {"proj_5px": True, "add_s_01d": True, "5cm5deg": True}),
        (49.0, 4.9, {"proj_5px": False, "add_s_01d": False, "5cm5deg": True}),
        (0.0, 5.1, {"5cm5deg": False}),
        (50.1, 0.0, {"5cm5deg": False}),
    ],
)
def test_thresholds(shift, angle, expected):
    points = np.array([[0.0, 0, 0]])  # a point on the rotation axis: only the shift counts
    t = np.array([0.0, 0, 500])
    errors = metrics.pose_errors(points, rot_z(angle), t + [shift, 0, 0], I3, t, K, False)
    correct = metrics.pose_correct(errors, diameter=100.0)  # ADD threshold 10 mm
    for key, value in expected.items():
        assert correct[key] == value, (key, errors)


def test_depth_error_is_relative_to_the_true_depth():
    t_gt = np.array([100.0, -50.0, 800.0])
    assert np.isclose(metrics.depth_error_percent(t_gt + [30.0, 40.0, -80.0], t_gt), 10.0)
    assert metrics.depth_error_percent(t_gt, t_gt) == 0.0
