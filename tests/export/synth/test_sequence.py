"""Camera sequences: smooth paths inside the configured ranges, a still scene re-expressed."""

from __future__ import annotations

import cv2
import numpy as np

from bislim6d.export.synth.renderer import DrawItem, RoomLighting
from bislim6d.export.synth.scene import Placed
from bislim6d.export.synth.sequence import sample_camera_path, seen_from
from bislim6d.export.synth.tabletop import TabletopConfig, TabletopScene, orbit_camera

CONFIG = TabletopConfig(distance_mm=(600.0, 1300.0), elevation_deg=(20.0, 70.0))
TARGET = np.array([40.0, -25.0, 30.0])


def rotation_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    return float(np.degrees(np.linalg.norm(cv2.Rodrigues(Ra @ Rb.T)[0])))


def test_path_looks_at_its_target_within_the_ranges_and_moves_smoothly() -> None:
    for seed in range(20):
        path = sample_camera_path(np.random.default_rng(seed), CONFIG, TARGET)
        cameras = [path.camera(frame) for frame in range(400)]
        for R, t in cameras:
            target = R @ TARGET + t  # in the camera frame: on the optical axis
            assert np.allclose(target[:2], 0.0, atol=1e-6)
            centre = -R.T @ t
            offset = centre - TARGET
            distance = np.linalg.norm(offset)
            elevation = np.degrees(np.arcsin(offset[2] / distance))
            assert 600.0 - 1e-6 <= distance <= 1300.0 + 1e-6
            assert 20.0 - 1e-6 <= elevation <= 70.0 + 1e-6
        for (Ra, ta), (Rb, tb) in zip(cameras, cameras[1:], strict=False):
            assert rotation_deg(Ra, Rb) < 2.0
            assert np.linalg.norm(Ra.T @ ta - Rb.T @ tb) < 40.0  # camera centres, mm
        assert rotation_deg(cameras[0][0], cameras[100][0]) > 20.0  # it goes round: 30-120 deg


def random_scene(rng: np.random.Generator) -> tuple[TabletopScene, RoomLighting]:
    R_wc, t_wc = orbit_camera(TARGET, 0.3, 0.8, 900.0, 0.1)
    placed = []
    for label in (1, 2, 3):
        R = cv2.Rodrigues(rng.normal(size=3))[0]
        t = rng.normal(size=3) * 50 + [0, 0, 900]
        placed.append(Placed(DrawItem("box", R, t, label), t + [5.0, 0, 0], 40.0, label))
    directions = rng.normal(size=(2, 3))
    light = RoomLighting(
        directions / np.linalg.norm(directions, axis=1, keepdims=True),
        np.ones((2, 3)),
        np.full(3, 0.3),
        np.full(3, 0.1),
        R_wc[:, 2].copy(),
    )
    return TabletopScene(placed, R_wc, t_wc, TARGET), light


def test_seen_from_moves_the_camera_not_the_scene() -> None:
    scene, light = random_scene(np.random.default_rng(3))
    R_new, t_new = orbit_camera(TARGET, 1.4, 0.5, 1100.0, -0.2)
    placed, moved = seen_from(scene, light, R_new, t_new)
    for before, after in zip(scene.placed, placed, strict=True):
        # The same table-frame pose and bounding-sphere centre, seen from either camera.
        assert np.allclose(scene.R_wc.T @ before.item.R, R_new.T @ after.item.R, atol=1e-9)
        table_t = scene.R_wc.T @ (before.item.t - scene.t_wc)
        assert np.allclose(table_t, R_new.T @ (after.item.t - t_new), atol=1e-6)
        table_centre = scene.R_wc.T @ (before.centre - scene.t_wc)
        assert np.allclose(table_centre, R_new.T @ (after.centre - t_new), atol=1e-6)
        assert after.item.label == before.item.label and after.obj_id == before.obj_id
    assert np.allclose(light.directions @ scene.R_wc, moved.directions @ R_new, atol=1e-9)
    assert np.allclose(moved.up, R_new[:, 2], atol=1e-9)  # the table's z, in the new camera
