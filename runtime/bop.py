"""Reader for datasets in the BOP format (https://bop.felk.cvut.cz), numpy only.

Layout read here::

    ROOT/models/models_info.json, ROOT/models/obj_XXXXXX.ply
    ROOT/camera.json                                  (optional)
    ROOT/SPLIT/SCENE/scene_gt.json, scene_camera.json, scene_gt_info.json (optional)
    ROOT/SPLIT/SCENE/rgb/IMAGE.{png,jpg}, mask/IMAGE_INST.png, mask_visib/IMAGE_INST.png

Poses follow BOP: ``x_cam = R @ x_model + t`` with R row-major and t in mm.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from .errors import DatasetError
from .keypoints import box_keypoints
from .ply import Mesh, read_ply

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")


def read_json(path: Path) -> object:
    """Load a JSON file, raising DatasetError that names the file on any problem."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise DatasetError(f"{path}: file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{path}: not valid JSON ({exc})") from None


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
    info = read_json(models_dir / "models_info.json")
    if not isinstance(info, dict) or not info:
        raise DatasetError(f"{models_dir / 'models_info.json'}: expected a non-empty object")
    objects = {}
    for key, entry in info.items():
        try:
            obj_id = int(key)
            box_min = np.array([entry["min_x"], entry["min_y"], entry["min_z"]], np.float64)
            box_size = np.array([entry["size_x"], entry["size_y"], entry["size_z"]], np.float64)
            diameter = float(entry["diameter"])
        except (KeyError, TypeError, ValueError) as exc:
            raise DatasetError(
                f"{models_dir / 'models_info.json'}: object {key!r} lacks diameter or box ({exc})"
            ) from None
        sym_d = [
            np.array(s, np.float64).reshape(4, 4) for s in entry.get("symmetries_discrete", [])
        ]
        mesh_path = models_dir / f"obj_{obj_id:06d}.ply"
        objects[obj_id] = ObjectModel(
            obj_id, diameter, box_min, box_size, sym_d,
            list(entry.get("symmetries_continuous", [])),
            mesh_path if mesh_path.is_file() else None,
        )  # fmt: skip
    return objects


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


def _gt_instances(gt_list: list, info_list: list | None, where: str) -> list[GroundTruth]:
    instances = []
    for inst, entry in enumerate(gt_list):
        try:
            R = orthonormalize(np.array(entry["cam_R_m2c"], np.float64).reshape(3, 3))
            t = np.array(entry["cam_t_m2c"], np.float64).reshape(3)
            obj_id = int(entry["obj_id"])
        except (KeyError, TypeError, ValueError) as exc:
            raise DatasetError(f"{where}: instance {inst} is malformed ({exc})") from None
        gt = GroundTruth(obj_id, R, t, inst=inst)
        if info_list is not None and inst < len(info_list):
            info = info_list[inst]
            gt.bbox_obj = np.array(info.get("bbox_obj", [0, 0, -1, -1]), np.float64)
            gt.bbox_visib = np.array(info.get("bbox_visib", [0, 0, -1, -1]), np.float64)
            gt.visib_fract = float(info.get("visib_fract", 1.0))
        instances.append(gt)
    return instances


def read_scene(scene_dir: str | Path, default_K: np.ndarray | None = None) -> list[Frame]:
    """All annotated frames of one BOP scene folder, sorted by image id."""
    scene_dir = Path(scene_dir)
    gt_all = read_json(scene_dir / "scene_gt.json")
    cams = (
        read_json(scene_dir / "scene_camera.json")
        if (scene_dir / "scene_camera.json").is_file()
        else {}
    )
    info_path = scene_dir / "scene_gt_info.json"
    infos = read_json(info_path) if info_path.is_file() else {}
    try:
        scene_id = int(scene_dir.name)
    except ValueError:
        raise DatasetError(f"{scene_dir}: a BOP scene folder is named by its number") from None
    frames = []
    for key in sorted(gt_all, key=int):
        im_id = int(key)
        rgb = _find_image(scene_dir / "rgb", im_id)
        if rgb is None:
            raise DatasetError(f"{scene_dir / 'rgb'}: no image for id {im_id}")
        if key in cams:
            K = np.array(cams[key]["cam_K"], np.float64).reshape(3, 3)
        elif default_K is not None:
            K = default_K
        else:
            raise DatasetError(f"{scene_dir}: no camera for image {im_id} and no camera.json")
        gts = _gt_instances(gt_all[key], infos.get(key), f"{scene_dir / 'scene_gt.json'}[{key}]")
        frames.append(Frame(scene_id, im_id, rgb, K, gts, scene_dir))
    return frames


def read_camera_json(path: str | Path) -> np.ndarray:
    """K (3, 3) from a BOP ``camera.json`` (fx, fy, cx, cy)."""
    cam = read_json(Path(path))
    try:
        return np.array(
            [[cam["fx"], 0, cam["cx"]], [0, cam["fy"], cam["cy"]], [0, 0, 1]], np.float64
        )
    except (KeyError, TypeError) as exc:
        raise DatasetError(f"{path}: camera.json lacks fx, fy, cx or cy ({exc})") from None


def read_split_file(path: str | Path) -> list[tuple[int, int]]:
    """(scene_id, im_id) pairs from a split file of ``SCENE/IMAGE_ID`` lines."""
    pairs = []
    for n, line in enumerate(Path(path).read_text().splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        try:
            scene, image = line.split("/")
            pairs.append((int(scene), int(image)))
        except ValueError:
            raise DatasetError(f"{path}:{n}: expected SCENE/IMAGE_ID, got {line!r}") from None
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
        camera_json = self.root / "camera.json"
        default_K = read_camera_json(camera_json) if camera_json.is_file() else None
        scenes = sorted(p for p in self.split_dir.iterdir() if (p / "scene_gt.json").is_file())
        if not scenes:
            raise DatasetError(f"{self.split_dir}: no scene folders with scene_gt.json")
        self.frames = [f for s in scenes for f in read_scene(s, default_K)]
        if split_file is not None:
            self.frames = self._select(read_split_file(split_file), split_file)

    def _find_split(self) -> str:
        candidates = sorted(
            p.name for p in self.root.iterdir()
            if p.is_dir()
            and any((s / "scene_gt.json").is_file() for s in p.iterdir() if s.is_dir())
        )  # fmt: skip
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
