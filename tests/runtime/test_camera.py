import json

import numpy as np
import pytest

from bislim6d.runtime.camera import ImageCameras, camera_from_dict, load_camera
from bislim6d.runtime.errors import CameraError

K = np.array([[572.4, 0, 325.3], [0, 573.6, 242.0], [0, 0, 1]])


@pytest.mark.parametrize(
    "document",
    [
        {"fx": 572.4, "fy": 573.6, "cx": 325.3, "cy": 242.0},
        {"fx": 572.4, "fy": 573.6, "cx": 325.3, "cy": 242.0, "width": 640, "depth_scale": 1},
        {"K": K.tolist()},
        {"K": K.ravel().tolist()},
        {"cam_K": K.ravel().tolist(), "depth_scale": 1.0},
    ],
    ids=["fx-fy-cx-cy", "bop-camera-json", "K-3x3", "K-9", "cam_K"],
)
def test_camera_json_variants(tmp_path, document):
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(document))
    np.testing.assert_allclose(load_camera(path), K)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{not json", "not valid JSON"),
        ('{"fx": 500}', "expected"),
        ('{"K": [1, 2, 3]}', "right shape"),
        ('{"fx": "a", "fy": 1, "cx": 1, "cy": 1}', "not numbers"),
        ('{"fx": -5, "fy": 1, "cx": 1, "cy": 1}', "positive"),
        ('{"K": [[1, 0, 0], [0, 1, 0], [1, 1, 1]]}', "last row"),
        ("[1, 2]", "expected"),
    ],
)
def test_malformed_camera_json_names_the_file(tmp_path, text, message):
    path = tmp_path / "cam.json"
    path.write_text(text)
    with pytest.raises(CameraError, match=message) as info:
        load_camera(path)
    assert str(path) in str(info.value)


def test_missing_camera_file(tmp_path):
    with pytest.raises(CameraError, match="not found"):
        load_camera(tmp_path / "nope.json")


def test_image_cameras_reads_bop_scene_camera(tmp_path):
    scene = tmp_path / "000002"
    (scene / "rgb").mkdir(parents=True)
    other = K.copy()
    other[0, 0] = 600
    (scene / "scene_camera.json").write_text(json.dumps({"7": {"cam_K": other.ravel().tolist()}}))
    cameras = ImageCameras(default=None)
    np.testing.assert_allclose(cameras(scene / "rgb" / "000007.png"), other)
    assert cameras(scene / "rgb" / "000008.png") is None  # not listed, no default
    assert cameras(tmp_path / "photo.png") is None
    assert ImageCameras(K)(tmp_path / "photo.png") is K
    assert not cameras.available_for([tmp_path / "photo.png"])
    assert cameras.available_for([scene / "rgb" / "000007.png"])


def test_camera_from_dict_rejects_non_dicts():
    with pytest.raises(CameraError):
        camera_from_dict([1, 2, 3], "x")
