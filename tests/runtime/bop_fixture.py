"""Writing small BOP datasets for tests (from generated poses, or a subset of LM-O)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from bislim6d.runtime.contract import ModelSpec


def write_bop_dataset(
    root: Path,
    spec: ModelSpec,
    frames: list[tuple[np.ndarray, np.ndarray, list]],
    scene_id: int = 1,
) -> Path:
    """A BOP dataset ROOT/{models/models_info.json, test/SCENE/...} from generated frames.

    Args:
        frames: per image (image BGR, K (3, 3), [(class_id, R, t), ...]).
    """
    models = root / "models"
    models.mkdir(parents=True)
    info = {}
    for obj_id, kp, diameter, symmetric in zip(
        spec.obj_ids, spec.keypoints_3d, spec.diameters, spec.symmetric, strict=True
    ):
        lo, size = kp[1:].min(axis=0), np.ptp(kp[1:], axis=0)
        entry = {"diameter": float(diameter), "min_x": lo[0], "min_y": lo[1], "min_z": lo[2]}
        entry |= {"size_x": size[0], "size_y": size[1], "size_z": size[2]}
        if symmetric:
            entry["symmetries_discrete"] = [np.diag([-1.0, -1, 1, 1]).ravel().tolist()]
        info[str(obj_id)] = entry
    (models / "models_info.json").write_text(json.dumps(info))
    scene = root / "test" / f"{scene_id:06d}"
    (scene / "rgb").mkdir(parents=True)
    gt, cams = {}, {}
    for im_id, (image, K, objects) in enumerate(frames):
        cv2.imwrite(str(scene / "rgb" / f"{im_id:06d}.png"), image)
        cams[str(im_id)] = {"cam_K": K.ravel().tolist(), "depth_scale": 1.0}
        gt[str(im_id)] = [
            {"obj_id": spec.obj_ids[c], "cam_R_m2c": R.ravel().tolist(), "cam_t_m2c": t.tolist()}
            for c, R, t in objects
        ]
    (scene / "scene_gt.json").write_text(json.dumps(gt))
    (scene / "scene_camera.json").write_text(json.dumps(cams))
    return root
