"""Camera intrinsics from a JSON file.

Accepted forms (all numbers in pixels):

* ``{"fx": ..., "fy": ..., "cx": ..., "cy": ...}`` (this is also a BOP ``camera.json``),
* ``{"K": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]}`` (a 3x3 list, or 9 numbers row-major),
* ``{"cam_K": [9 numbers, row-major]}`` (one entry of a BOP ``scene_camera.json``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .errors import CameraError

_FORMS = 'expected {"fx","fy","cx","cy"}, {"K": 3x3} or {"cam_K": 9 numbers}'


def camera_from_dict(values: object, source: str = "camera") -> np.ndarray:
    """K (3, 3) float64 from one of the accepted JSON forms; CameraError otherwise."""
    if not isinstance(values, dict):
        raise CameraError(f"{source}: {_FORMS}, got {type(values).__name__}")
    try:
        if all(k in values for k in ("fx", "fy", "cx", "cy")):
            fx, fy, cx, cy = (float(values[k]) for k in ("fx", "fy", "cx", "cy"))
            K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        elif "K" in values or "cam_K" in values:
            K = np.asarray(values.get("K", values.get("cam_K")), np.float64).reshape(3, 3)
        else:
            raise CameraError(f"{source}: {_FORMS}")
    except (TypeError, ValueError):
        raise CameraError(f"{source}: camera values are not numbers of the right shape") from None
    return check_camera(K, source)


def check_camera(K: np.ndarray, source: str = "camera") -> np.ndarray:
    """Validate a (3, 3) pinhole matrix (finite, positive focal lengths, last row 0 0 1)."""
    K = np.asarray(K, np.float64)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)):
        raise CameraError(f"{source}: camera matrix must be 3x3 finite numbers")
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise CameraError(f"{source}: focal lengths fx, fy must be positive")
    if not np.allclose(K[2], [0.0, 0.0, 1.0]):
        raise CameraError(f"{source}: the last row of K must be 0 0 1")
    return K


def load_camera(path: str | Path) -> np.ndarray:
    """K (3, 3) from a camera JSON file; CameraError naming the file on any problem."""
    path = Path(path)
    try:
        values = json.loads(path.read_text())
    except FileNotFoundError:
        raise CameraError(f"{path}: camera file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CameraError(f"{path}: not valid JSON ({exc})") from None
    except IsADirectoryError:
        raise CameraError(f"{path}: is a folder, expected a camera JSON file") from None
    return camera_from_dict(values, str(path))


class ImageCameras:
    """Intrinsics per image: a BOP ``SCENE/scene_camera.json`` for ``SCENE/rgb/IMAGE`` files,
    else a default.

    Args:
        default: K (3, 3) used for images outside a BOP layout, or None.
    """

    def __init__(self, default: np.ndarray | None = None) -> None:
        self.default = default
        self._scenes: dict[Path, dict] = {}

    @staticmethod
    def scene_camera_file(image_path: Path) -> Path | None:
        """The ``scene_camera.json`` that describes an image in BOP layout, or None."""
        image_path = Path(image_path)
        if image_path.parent.name not in ("rgb", "gray") or not image_path.stem.isdigit():
            return None
        candidate = image_path.parent.parent / "scene_camera.json"
        return candidate if candidate.is_file() else None

    def available_for(self, image_paths: list[Path]) -> bool:
        """Whether every image gets a camera (checked before any work is done)."""
        return self.default is not None or all(self.scene_camera_file(p) for p in image_paths)

    def __call__(self, image_path: Path) -> np.ndarray | None:
        """K (3, 3) of an image, or None when neither its scene nor a default gives one."""
        scene_file = self.scene_camera_file(image_path)
        if scene_file is None:
            return self.default
        if scene_file not in self._scenes:
            try:
                self._scenes[scene_file] = json.loads(scene_file.read_text())
            except (json.JSONDecodeError, UnicodeDecodeError) as exc:
                raise CameraError(f"{scene_file}: not valid JSON ({exc})") from None
        entry = self._scenes[scene_file].get(str(int(Path(image_path).stem)))
        if entry is None:
            return self.default
        return camera_from_dict(entry, f"{scene_file}[{int(Path(image_path).stem)}]")
