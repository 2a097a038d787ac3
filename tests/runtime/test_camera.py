import json

import numpy as np
import pytest

from bislim6d.runtime.camera import ImageCameras, camera_from_dict, check_camera, load_camera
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
        ('{"fx": "a", "fy": 1, "cx": 1, "cy": 1}', "must be numbers"),
        ('{"fx": "572.4", "fy": 573, "cx": 325, "cy": 242}', "must be numbers"),
        ('{"fx": true, "fy": 573, "cx": 325, "cy": 242}', "must be numbers"),
        ('{"fx": null, "fy": 573, "cx": 325, "cy": 242}', "must be numbers"),
        ('{"fx": -5, "fy": 1, "cx": 1, "cy": 1}', "positive"),
        ('{"fx": 0, "fy": 573, "cx": 325, "cy": 242}', "positive"),
        ('{"fx": 1e300, "fy": 573, "cx": 325, "cy": 242}', "to 1e"),
        ('{"fx": 1e-300, "fy": 573, "cx": 325, "cy": 242}', "positive"),
        ('{"fx": 572, "fy": 573, "cx": 1e300, "cy": 242}', "at most"),
        ('{"fx": NaN, "fy": 573, "cx": 325, "cy": 242}', "finite"),
        ('{"fx": Infinity, "fy": 573, "cx": 325, "cy": 242}', "finite"),
        ('{"fx": 572, "fy": 573, "cx": 325, "cy": 1' + "0" * 400 + "}", "float range"),
        ('{"K": [[1, 0, 0], [0, 1, 0], [1, 1, 1]]}', "last row"),
        ('{"K": [[500, 0, 320], [3, 500, 240], [0, 0, 1]]}', r"K\[1\]\[0\]"),
        ('{"K": [[500, 0, 320], [0, 500, 240], [0, 0, 2]]}', "last row"),
        ('{"K": [[[500], 0, 320], [0, 500, 240], [0, 0, 1]]}', "numbers"),
        ('{"K": [["500", 0, 320], [0, 500, 240], [0, 0, 1]]}', "numbers"),
        ('{"cam_K": [500, 0, 320, 0]}', "right shape"),
        ('{"cam_K": "500 0 320 0 500 240 0 0 1"}', "numbers"),
        ("[1, 2]", "expected"),
        ("7", "expected"),
        ('{"K": ' + "[" * 100000 + "]" * 100000 + "}", "nested too deeply"),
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


def test_camera_folder_and_binary_file(tmp_path):
    with pytest.raises(CameraError, match="is a folder"):
        load_camera(tmp_path)
    path = tmp_path / "cam.json"
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(CameraError, match="not UTF-8") as info:
        load_camera(path)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    "K",
    [
        -K,
        K * [[1, 1, 1], [1, -1, 1], [1, 1, 1]],
        np.where(np.eye(3, dtype=bool), np.nan, K),
        K[:2],
        K.ravel(),
        [["a", 0, 0], [0, 1, 0], [0, 0, 1]],
        None,
    ],
    ids=["negative", "negative-fy", "nan", "2x3", "flat", "strings", "none"],
)
def test_check_camera_refuses_bad_matrices(K):
    with pytest.raises(CameraError):
        check_camera(K, "camera")


def test_explicit_camera_wins_over_scene_cameras(tmp_path):
    scene = tmp_path / "000002"
    (scene / "rgb").mkdir(parents=True)
    (scene / "scene_camera.json").write_text(json.dumps({"7": {"cam_K": (2 * K).ravel().tolist()}}))
    explicit = K.copy()
    cameras = ImageCameras(default=None, explicit=explicit)
    assert cameras(scene / "rgb" / "000007.png") is explicit
    assert cameras.available_for([tmp_path / "photo.png"])


@pytest.mark.parametrize(
    ("content", "message"),
    [("[1, 2]", "expected an object"), ('{"7": {"cam_K": [1, 2, 3, 4]}}', "right shape")],
)
def test_malformed_scene_camera_json(tmp_path, content, message):
    scene = tmp_path / "000002"
    (scene / "rgb").mkdir(parents=True)
    (scene / "scene_camera.json").write_text(content)
    with pytest.raises(CameraError, match=message) as info:
        ImageCameras()(scene / "rgb" / "000007.png")
    assert "scene_camera.json" in str(info.value)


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
