"""A tiny BOP dataset of a colour-faced cube, drawn with OpenCV (no renderer needed)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from bislim6d.export.synth.geometry import random_rotation
from bislim6d.runtime.keypoints import box_keypoints, project

SIZE_MM = 60.0
IMAGE_HW = (160, 160)
K = np.array([[300.0, 0, 80.0], [0, 300.0, 80.0], [0, 0, 1.0]])
# Cube faces as corner indices into box_keypoints(...)[1:], with a colour each (BGR).
FACES = [
    ((0, 1, 3, 2), (40, 40, 220)),
    ((4, 5, 7, 6), (40, 220, 40)),
    ((0, 1, 5, 4), (220, 40, 40)),
    ((2, 3, 7, 6), (40, 220, 220)),
    ((0, 2, 6, 4), (220, 40, 220)),
    ((1, 3, 7, 5), (220, 220, 40)),
]


def draw_cube(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(160, 160, 3) uint8 image of the cube at pose (R, t mm), faces painted far to near."""
    corners = box_keypoints(np.full(3, -SIZE_MM / 2), np.full(3, SIZE_MM))[1:]
    pixels = project(corners, R, t, K)
    depth = (corners @ R.T + t)[:, 2]
    image = np.full((*IMAGE_HW, 3), 90, np.uint8)
    for face, colour in sorted(FACES, key=lambda f: -depth[list(f[0])].mean()):
        cv2.fillConvexPoly(
            image, np.round(pixels[list(face)] * 16).astype(np.int32), colour, cv2.LINE_AA, shift=4
        )
    return image


def write_cube_dataset(
    root: Path, n_images: int, seed: int = 0
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Write ROOT/models/models_info.json and ROOT/train/000000/...; returns the poses."""
    rng = np.random.default_rng(seed)
    scene = root / "train" / "000000"
    (scene / "rgb").mkdir(parents=True)
    (root / "models").mkdir()
    half = SIZE_MM / 2
    info = {
        "1": {
            "diameter": float(np.sqrt(3) * SIZE_MM),
            "min_x": -half,
            "min_y": -half,
            "min_z": -half,
            "size_x": SIZE_MM,
            "size_y": SIZE_MM,
            "size_z": SIZE_MM,
        }
    }
    (root / "models" / "models_info.json").write_text(json.dumps(info))
    poses, gt, cams = [], {}, {}
    for i in range(n_images):
        R = random_rotation(rng)
        t = np.array([rng.uniform(-25, 25), rng.uniform(-25, 25), rng.uniform(330, 420)])
        cv2.imwrite(str(scene / "rgb" / f"{i:06d}.png"), draw_cube(R, t))
        gt[str(i)] = [{"cam_R_m2c": R.ravel().tolist(), "cam_t_m2c": t.tolist(), "obj_id": 1}]
        cams[str(i)] = {"cam_K": K.ravel().tolist(), "depth_scale": 1.0}
        poses.append((R, t))
    (scene / "scene_gt.json").write_text(json.dumps(gt))
    (scene / "scene_camera.json").write_text(json.dumps(cams))
    return poses
