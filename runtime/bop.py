"""Reader for datasets in the BOP format (https://bop.felk.cvut.cz), numpy only.

Layout read here::

    ROOT/models/models_info.json, ROOT/models/obj_XXXXXX.ply
    ROOT/camera.json                                  (optional)
    ROOT/SPLIT/SCENE/scene_gt.json, scene_camera.json, scene_gt_info.json (optional)
    ROOT/SPLIT/SCENE/rgb/IMAGE.{png,jpg}, mask/IMAGE_INST.png, mask_visib/IMAGE_INST.png

Poses follow BOP: ``x_cam = R @ x_model + t`` with R row-major and t in mm.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from .camera import camera_from_dict
from .errors import CameraError, DatasetError
from .jsonio import is_json_number, number_array, read_json_file, read_text_file
from .keypoints import box_keypoints
from .ply import Mesh, read_ply

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
_BOX_KEYS = ("min_x", "min_y", "min_z", "size_x", "size_y", "size_z")
ROTATION_TOLERANCE = 1e-2  # max |R R^T - I| of a ground-truth rotation (BOP stores ~6 digits)


def read_json(path: Path) -> object:
    """Load a JSON file, raising DatasetError that names the file on any problem."""
    return read_json_file(path, DatasetError)


def _numbers(value: object, shape: tuple[int, ...], what: str, where: str) -> np.ndarray:
    """``value`` (JSON numbers, flat or nested) as a finite float64 array of ``shape``."""
    array = number_array(value)
    if array is None or array.size != int(np.prod(shape)) or not np.isfinite(array).all():
        size = int(np.prod(shape))
        raise DatasetError(f"{where}: {what} must be {size} finite number{'s' * (size > 1)}")
    return array.reshape(shape)


def _id_key(key: str, where: str, what: str = "image id") -> int:
    """An id from a JSON key ("0", "17", ...); DatasetError when it is no number."""
    if not (key.isascii() and key.isdigit()):
        raise DatasetError(f"{where}: key {key!r} is not an {what} (a number >= 0)")
    return int(key)


def _mapping(value: object, where: str) -> dict:
    """A JSON object keyed by image id; DatasetError otherwise."""
    if not isinstance(value, dict):
        raise DatasetError(f"{where}: expected an object keyed by image id")
    return value


def orthonormalize(R: np.ndarray) -> np.ndarray:
    """Closest rotation (3, 3) to R in the Frobenius sense (SVD, det = +1)."""
    U, _, Vt = np.linalg.svd(np.asarray(R, dtype=np.float64))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


@dataclass
class ObjectModel:
    """One object of a dataset, as described by ``models_info.json``.

    Attributes:
        obj_id: BOP object id.
        diameter: mm, maximum distance between two model points.
        box_min: (3,) mm, minimum corner of the axis-aligned model box.
        box_size: (3,) mm, its edge lengths.
        symmetries_discrete: list of (4, 4) transforms (mm) mapping the object onto itself.
        symmetries_continuous: list of dicts with ``axis`` and ``offset``.
        mesh_path: the PLY file, or None when the dataset ships no mesh.
    """

    obj_id: int
    diameter: float
    box_min: np.ndarray
    box_size: np.ndarray
    symmetries_discrete: list[np.ndarray] = field(default_factory=list)
    symmetries_continuous: list[dict] = field(default_factory=list)
    mesh_path: Path | None = None

    @property
    def symmetric(self) -> bool:
        """True when the object has a discrete or continuous symmetry (ADD-S applies)."""
        return bool(self.symmetries_discrete or self.symmetries_continuous)

    @property
    def keypoints(self) -> np.ndarray:
        """(9, 3) mm: centroid and box corners (order in ``keypoints.py``)."""
        return box_keypoints(self.box_min, self.box_size)

    @cached_property
    def mesh(self) -> Mesh:
        """The object's mesh, read on first use."""
        if self.mesh_path is None:
            raise DatasetError(f"object {self.obj_id}: no mesh file in the dataset")
        return read_ply(self.mesh_path)


def read_models_info(models_dir: str | Path) -> dict[int, ObjectModel]:
    """Objects of a BOP ``models/`` folder keyed by obj_id."""
    models_dir = Path(models_dir)
    info_path = models_dir / "models_info.json"
    info = read_json(info_path)
    if not isinstance(info, dict) or not info:
        raise DatasetError(f"{info_path}: expected a non-empty object")
    objects = {}
    for key, entry in info.items():
        obj_id = _id_key(key, str(info_path), "object id")
        objects[obj_id] = _object_model(obj_id, entry, f"{info_path}[{key}]")
        mesh_path = models_dir / f"obj_{obj_id:06d}.ply"
        objects[obj_id].mesh_path = mesh_path if mesh_path.is_file() else None
    return objects


def _object_model(obj_id: int, entry: object, where: str) -> ObjectModel:
    """One ``models_info.json`` entry: diameter, box and symmetries, each checked."""
    if not isinstance(entry, dict):
        raise DatasetError(f"{where}: expected an object with diameter, min_x, ..., size_z")
    try:
        box = [entry[k] for k in _BOX_KEYS]
        diameter = entry["diameter"]
    except KeyError as exc:
        raise DatasetError(f"{where}: lacks {exc.args[0]}") from None
    box = _numbers(box, (6,), ", ".join(_BOX_KEYS), where)
    diameter = _numbers(diameter, (1,), "diameter", where)[0]
    if diameter <= 0 or (box[3:] < 0).any():
        raise DatasetError(f"{where}: diameter must be positive and sizes >= 0 (mm)")
    discrete = entry.get("symmetries_discrete", [])
    continuous = entry.get("symmetries_continuous", [])
    if not isinstance(discrete, list) or not isinstance(continuous, list):
        raise DatasetError(f"{where}: symmetries_discrete/continuous must be lists")
    sym_d = [_numbers(s, (4, 4), "a discrete symmetry", where) for s in discrete]
    return ObjectModel(
        obj_id, float(diameter), box[:3], box[3:], sym_d,
        [_continuous_symmetry(s, where) for s in continuous],
    )  # fmt: skip


def _continuous_symmetry(value: object, where: str) -> dict:
    """A continuous symmetry ``{"axis": 3 numbers, "offset": 3 numbers}``."""
    if not isinstance(value, dict) or not {"axis", "offset"} <= value.keys():
        raise DatasetError(f"{where}: a continuous symmetry needs axis and offset")
    return {
        "axis": _numbers(value["axis"], (3,), "a symmetry axis", where).tolist(),
        "offset": _numbers(value["offset"], (3,), "a symmetry offset", where).tolist(),
    }


@dataclass
class GroundTruth:
    """One annotated object instance in an image.

    Attributes:
        obj_id: BOP object id.
        R: (3, 3) rotation model -> camera (re-orthonormalised).
        t: (3,) mm translation model -> camera.
        bbox_obj: (4,) x, y, w, h px of the whole projected object, or None.
        bbox_visib: (4,) x, y, w, h px of its visible part, or None.
        visib_fract: visible fraction in [0, 1], or None when unknown.
        inst: index of the instance within the image (for mask file names).
    """

    obj_id: int
    R: np.ndarray
    t: np.ndarray
    bbox_obj: np.ndarray | None = None
    bbox_visib: np.ndarray | None = None
    visib_fract: float | None = None
    inst: int = 0


@dataclass
class Frame:
    """One image of a BOP scene with its camera and ground truth.

    Attributes:
        scene_id, im_id: BOP ids.
        rgb_path: the colour image.
        K: (3, 3) intrinsics of this image.
        gt: annotated instances (empty for unannotated images).
        scene_dir: the scene folder (for masks).
    """

    scene_id: int
    im_id: int
    rgb_path: Path
    K: np.ndarray
    gt: list[GroundTruth]
    scene_dir: Path

    def mask_path(self, inst: int, visible: bool = True) -> Path:
        """Path of an instance mask (``mask_visib`` when visible else ``mask``)."""
        folder = "mask_visib" if visible else "mask"
        return self.scene_dir / folder / f"{self.im_id:06d}_{inst:06d}.png"


def _find_image(folder: Path, im_id: int) -> Path | None:
    for suffix in IMAGE_SUFFIXES:
        path = folder / f"{im_id:06d}{suffix}"
        if path.is_file():
            return path
    return None


def _gt_instance(entry: object, inst: int, where: str) -> GroundTruth:
    """One ``scene_gt.json`` instance: obj_id, cam_R_m2c (9), cam_t_m2c (3 mm)."""
    where = f"{where} instance {inst}"
    if not isinstance(entry, dict) or not {"obj_id", "cam_R_m2c", "cam_t_m2c"} <= entry.keys():
        raise DatasetError(f"{where}: expected an object with obj_id, cam_R_m2c, cam_t_m2c")
    obj_id = entry["obj_id"]
    if isinstance(obj_id, bool) or not isinstance(obj_id, int) or obj_id < 0:
        raise DatasetError(f"{where}: obj_id must be an integer >= 0")
    R = _numbers(entry["cam_R_m2c"], (3, 3), "cam_R_m2c", where)
    if not np.allclose(R @ R.T, np.eye(3), atol=ROTATION_TOLERANCE):
        raise DatasetError(f"{where}: cam_R_m2c is not a rotation matrix")
    t = _numbers(entry["cam_t_m2c"], (3,), "cam_t_m2c", where)
    return GroundTruth(obj_id, orthonormalize(R), t, inst=inst)


def _add_info(gt: GroundTruth, info: object, where: str) -> None:
    """Set boxes and visible fraction from one ``scene_gt_info.json`` instance."""
    where = f"{where} instance {gt.inst}"
    if not isinstance(info, dict):
        raise DatasetError(f"{where}: expected an object with bbox_obj, bbox_visib, visib_fract")
    gt.bbox_obj = _numbers(info.get("bbox_obj", [0, 0, -1, -1]), (4,), "bbox_obj", where)
    gt.bbox_visib = _numbers(info.get("bbox_visib", [0, 0, -1, -1]), (4,), "bbox_visib", where)
    visib = info.get("visib_fract", 1.0)
    if not is_json_number(visib) or not 0.0 <= visib <= 1.0:
        raise DatasetError(f"{where}: visib_fract must be a number from 0 to 1")
    gt.visib_fract = float(visib)


def _gt_instances(
    gt_list: object, info_list: object, where: str, info_where: str
) -> list[GroundTruth]:
    """The instances of one image (``scene_gt`` list, optional ``scene_gt_info`` list)."""
    if not isinstance(gt_list, list):
        raise DatasetError(f"{where}: expected a list of instances")
    if info_list is not None and not isinstance(info_list, list):
        raise DatasetError(f"{info_where}: expected a list of instances")
    instances = [_gt_instance(entry, inst, where) for inst, entry in enumerate(gt_list)]
    for gt, info in zip(instances, info_list or [], strict=False):
        _add_info(gt, info, info_where)
    return instances


def _scene_camera(cams: dict, key: str, default_K: np.ndarray | None, where: str) -> np.ndarray:
    """K of one image: its ``scene_camera.json`` entry, else the dataset's camera.json."""
    if key in cams:
        try:
            return camera_from_dict(cams[key], f"{where}[{key}]")
        except CameraError as exc:
            raise DatasetError(str(exc)) from None
    if default_K is not None:
        return default_K
    raise DatasetError(f"{where}: no camera for image {key} and no camera.json")


def read_scene(scene_dir: str | Path, default_K: np.ndarray | None = None) -> list[Frame]:
    """All annotated frames of one BOP scene folder, sorted by image id."""
    scene_dir = Path(scene_dir)
    if not (scene_dir.name.isascii() and scene_dir.name.isdigit()):
        raise DatasetError(f"{scene_dir}: a BOP scene folder is named by its number")
    gt_path = scene_dir / "scene_gt.json"
    cam_path, info_path = scene_dir / "scene_camera.json", scene_dir / "scene_gt_info.json"
    gt_all = _mapping(read_json(gt_path), str(gt_path))
    cams = _mapping(read_json(cam_path), str(cam_path)) if cam_path.is_file() else {}
    infos = _mapping(read_json(info_path), str(info_path)) if info_path.is_file() else {}
    frames = []
    for im_id, key in sorted((_id_key(k, str(gt_path)), k) for k in gt_all):
        rgb = _find_image(scene_dir / "rgb", im_id)
        if rgb is None:
            raise DatasetError(f"{scene_dir / 'rgb'}: no image for id {im_id}")
        K = _scene_camera(cams, key, default_K, str(cam_path))
        gts = _gt_instances(gt_all[key], infos.get(key), f"{gt_path}[{key}]", f"{info_path}[{key}]")
        frames.append(Frame(int(scene_dir.name), im_id, rgb, K, gts, scene_dir))
    return frames


def read_camera_json(path: str | Path) -> np.ndarray:
    """K (3, 3) from a BOP ``camera.json`` (fx, fy, cx, cy; any form ``camera`` reads)."""
    try:
        return camera_from_dict(read_json(Path(path)), str(path))
    except CameraError as exc:
        raise DatasetError(str(exc)) from None


def _folders(folder: Path) -> list[Path]:
    """The sub-folders of a folder, sorted; DatasetError when it cannot be listed."""
    try:
        return sorted(p for p in folder.iterdir() if p.is_dir())
    except OSError as exc:
        raise DatasetError(f"{folder}: cannot list ({exc.strerror or exc})") from None


def read_split_file(path: str | Path) -> list[tuple[int, int]]:
    """(scene_id, im_id) pairs from a split file of ``SCENE/IMAGE_ID`` lines."""
    pairs = []
    for n, line in enumerate(read_text_file(path, DatasetError).splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        scene, _, image = (part.strip() for part in line.partition("/"))
        if not all(v.isascii() and v.isdigit() for v in (scene, image)):
            raise DatasetError(f"{path}:{n}: expected SCENE/IMAGE_ID, got {line[:60]!r}")
        pairs.append((int(scene), int(image)))
    return pairs


class BopDataset:
    """A BOP dataset: its objects and the annotated frames of one split.

    Args:
        root: dataset folder holding ``models/`` and the split folder.
        split: split folder name (``test``, ``train_pbr``, ...); found automatically
            when the root holds exactly one folder of scenes.
        split_file: optional file of ``SCENE/IMAGE_ID`` lines selecting frames.
        models_dir: the models folder, default ``ROOT/models``.
    """

    def __init__(
        self,
        root: str | Path,
        split: str | None = None,
        split_file: str | Path | None = None,
        models_dir: str | Path | None = None,
    ) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            raise DatasetError(f"{self.root}: dataset folder not found")
        self.objects = read_models_info(Path(models_dir) if models_dir else self.root / "models")
        self.split_dir = self.root / (split or self._find_split())
        if not self.split_dir.is_dir():
            raise DatasetError(
                f"{self.split_dir}: split folder not found (splits here: "
                f"{', '.join(self._splits()) or 'none'})"
            )
        camera_json = self.root / "camera.json"
        default_K = read_camera_json(camera_json) if camera_json.is_file() else None
        scenes = [p for p in _folders(self.split_dir) if (p / "scene_gt.json").is_file()]
        if not scenes:
            raise DatasetError(f"{self.split_dir}: no scene folders with scene_gt.json")
        self.frames = [f for s in scenes for f in read_scene(s, default_K)]
        if split_file is not None:
            self.frames = self._select(read_split_file(split_file), split_file)

    def _splits(self) -> list[str]:
        """Names of the root's folders that hold scene folders with ``scene_gt.json``."""
        return [
            p.name for p in _folders(self.root)
            if any((s / "scene_gt.json").is_file() for s in _folders(p))
        ]  # fmt: skip

    def _find_split(self) -> str:
        candidates = self._splits()
        if len(candidates) != 1:
            raise DatasetError(
                f"{self.root}: cannot tell which split to read (found {candidates or 'none'}); "
                "name one"
            )
        return candidates[0]

    def _select(self, pairs: list[tuple[int, int]], split_file: str | Path) -> list[Frame]:
        by_id = {(f.scene_id, f.im_id): f for f in self.frames}
        missing = [p for p in pairs if p not in by_id]
        if missing:
            raise DatasetError(
                f"{split_file}: {len(missing)} frames not in {self.split_dir}, e.g. "
                f"{missing[0][0]:06d}/{missing[0][1]:06d}"
            )
        return [by_id[p] for p in pairs]

    def __len__(self) -> int:
        return len(self.frames)

    def __getitem__(self, index: int) -> Frame:
        return self.frames[index]
