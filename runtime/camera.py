"""Camera intrinsics: the one parser of camera JSON and the one check of a pinhole K.

Accepted JSON forms (all numbers in pixels, JSON numbers only):

* ``{"fx": ..., "fy": ..., "cx": ..., "cy": ...}`` (this is also a BOP ``camera.json``),
* ``{"K": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]}`` (a 3x3 list, or 9 numbers row-major),
* ``{"cam_K": [9 numbers, row-major]}`` (one entry of a BOP ``scene_camera.json``).

A valid K is ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` with finite entries, focal lengths
``fx, fy`` of ``MIN_FOCAL_PX`` to ``MAX_CAMERA_VALUE`` px and ``|s|, |cx|, |cy|`` at most
``MAX_CAMERA_VALUE`` px (cx is the principal point's column, cy its row).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import CameraError
from .jsonio import is_json_number, number_array, read_json_file

_FORMS = 'expected {"fx","fy","cx","cy"}, {"K": 3x3} or {"cam_K": 9 numbers}'
MIN_FOCAL_PX = 1.0
MAX_CAMERA_VALUE = 1e6  # px; larger focal lengths or principal points are not a camera


def camera_from_dict(values: object, source: str = "camera") -> np.ndarray:
    """K (3, 3) float64 from one of the accepted JSON forms; CameraError otherwise."""
    if not isinstance(values, dict):
        raise CameraError(f"{source}: {_FORMS}, got {type(values).__name__}")
    if all(k in values for k in ("fx", "fy", "cx", "cy")):
        numbers = [values[k] for k in ("fx", "fy", "cx", "cy")]
        values = number_array(numbers) if all(is_json_number(v) for v in numbers) else None
        if values is None:
            raise CameraError(f"{source}: fx, fy, cx and cy must be numbers in float range")
        fx, fy, cx, cy = values
        K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    elif "K" in values or "cam_K" in values:
        K = number_array(values["K"] if "K" in values else values["cam_K"])
        if K is None:
            raise CameraError(f"{source}: K's entries must be numbers in float range")
        if K.shape not in ((3, 3), (9,)):
            raise CameraError(f"{source}: K must be 3x3 or 9 numbers (not the right shape)")
        K = K.reshape(3, 3)
    else:
        raise CameraError(f"{source}: {_FORMS}")
    return check_camera(K, source)


def camera_problem(K: np.ndarray) -> str | None:
    """What makes K (3, 3) float64 no pinhole camera matrix (module docstring), or None."""
    if K.shape != (3, 3) or not np.isfinite(K).all():
        return "camera matrix must be 3x3 finite numbers"
    fx, fy = K[0, 0], K[1, 1]
    if not (MIN_FOCAL_PX <= fx <= MAX_CAMERA_VALUE and MIN_FOCAL_PX <= fy <= MAX_CAMERA_VALUE):
        return (
            f"focal lengths fx, fy must be positive, {MIN_FOCAL_PX:g} to {MAX_CAMERA_VALUE:g} px "
            f"(got fx={fx:g}, fy={fy:g})"
        )
    if np.abs(K[:2, :]).max() > MAX_CAMERA_VALUE:
        return f"K's entries must be at most {MAX_CAMERA_VALUE:g} px in magnitude"
    if K[1, 0] != 0.0:
        return "K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] (K[1][0] is not 0)"
    if not np.array_equal(K[2], [0.0, 0.0, 1.0]):
        return "the last row of K must be 0 0 1"
    return None


def check_camera(K: object, source: str = "camera") -> np.ndarray:
    """K as a (3, 3) float64 array when it is a valid pinhole matrix; CameraError otherwise."""
    try:
        K = np.asarray(K, np.float64)
    except (TypeError, ValueError, OverflowError):
        raise CameraError(f"{source}: camera matrix must be 3x3 finite numbers") from None
    problem = camera_problem(K)
    if problem is not None:
        raise CameraError(f"{source}: {problem}")
    return K


def load_camera(path: str | Path) -> np.ndarray:
    """K (3, 3) from a camera JSON file; CameraError naming the file on any problem."""
    return camera_from_dict(read_json_file(path, CameraError), str(path))


class ImageCameras:
    """Intrinsics per image: ``explicit`` for every image when given, else a BOP
    ``SCENE/scene_camera.json`` for ``SCENE/rgb/IMAGE`` files, else ``default``.

    Args:
        default: K (3, 3) for images outside a BOP layout (e.g. the model's camera), or None.
        explicit: K (3, 3) the user named (``--camera``): it wins over scene cameras.
    """

    def __init__(self, default: np.ndarray | None = None, explicit: np.ndarray | None = None):
        self.default = default
        self.explicit = explicit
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
        if self.explicit is not None or self.default is not None:
            return True
        return all(self.scene_camera_file(p) for p in image_paths)

    def __call__(self, image_path: Path) -> np.ndarray | None:
        """K (3, 3) of an image, or None when no source gives one."""
        if self.explicit is not None:
            return self.explicit
        scene_file = self.scene_camera_file(image_path)
        if scene_file is None:
            return self.default
        entry = self._scene(scene_file).get(str(int(Path(image_path).stem)))
        if entry is None:
            return self.default
        return camera_from_dict(entry, f"{scene_file}[{int(Path(image_path).stem)}]")

    def _scene(self, scene_file: Path) -> dict:
        """The (cached) content of a ``scene_camera.json``: image id -> camera entry."""
        if scene_file not in self._scenes:
            cameras = read_json_file(scene_file, CameraError)
            if not isinstance(cameras, dict):
                raise CameraError(f"{scene_file}: expected an object of image id -> camera")
            self._scenes[scene_file] = cameras
        return self._scenes[scene_file]
