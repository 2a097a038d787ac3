"""Pose sampling geometry: look-at rotations, ray alignment, view-sphere coverage."""

from __future__ import annotations

import numpy as np

from bislim6d.export.synth.geometry import (
    backproject,
    look_at_rotation,
    random_rotation,
    rotation_between,
)
from bislim6d.export.synth.scene import SceneConfig, sample_view_rotation
from bislim6d.runtime.keypoints import project

K = np.array([[572.0, 0.0, 325.0], [0.0, 573.0, 242.0], [0.0, 0.0, 1.0]])


def is_rotation(R: np.ndarray) -> bool:
    return np.allclose(R @ R.T, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(R), 1.0)


def test_look_at_keeps_model_up_pointing_up_in_the_image() -> None:
    for view in ([1.0, 0.2, -0.3], [0.0, -1.0, -0.9], [0.3, 0.3, 0.0]):
        R = look_at_rotation(np.array(view), np.array([0.0, 0.0, 1.0]))
        assert is_rotation(R)
        assert np.allclose(R @ (np.array(view) / np.linalg.norm(view)), [0, 0, 1])
        t = np.array([0.0, 0.0, 1000.0])
        base, top = project(np.array([[0, 0, 0], [0, 0, 50.0]]), R, t, K)
        assert top[1] < base[1]  # image v grows downwards
    assert is_rotation(look_at_rotation(np.array([0, 0, -1.0]), np.array([0, 0, 1.0])))


def test_rotation_between_and_backproject() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=3)
        R = rotation_between(a, b)
        assert is_rotation(R) and np.allclose(R @ (a / np.linalg.norm(a)), b / np.linalg.norm(b))
    assert np.allclose(
        rotation_between(np.array([0, 0, 1.0]), np.array([0, 0, -1.0])) @ [0, 0, 1], [0, 0, -1]
    )
    point = backproject(100.0, 400.0, 800.0, K)
    assert np.allclose(project(point[None], np.eye(3), np.zeros(3), K), [[100.0, 400.0]])
    assert is_rotation(random_rotation(rng))


def test_views_cover_the_sphere_with_an_upper_hemisphere_bias() -> None:
    rng = np.random.default_rng(1)
    cfg = SceneConfig()
    # Direction from the object to the camera, in the model frame: R^T (0, 0, -1).
    to_camera = np.array([sample_view_rotation(rng, cfg).T @ [0, 0, -1.0] for _ in range(3000)])
    elevation = np.degrees(np.arcsin(to_camera[:, 2]))
    assert (elevation > 0).mean() > 0.65  # mostly from above, as LM-O's table-top views
    assert (elevation < -30).mean() > 0.03  # yet every direction occurs
    azimuth = np.degrees(np.arctan2(to_camera[:, 1], to_camera[:, 0]))
    assert np.histogram(azimuth, bins=8, range=(-180, 180))[0].min() > 250
