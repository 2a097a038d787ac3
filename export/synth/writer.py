"""BOP dataset layout on disk, written atomically and chunk by chunk so renders can resume.

OUT/camera.json, OUT/models/, OUT/SPLIT/SCENE/{rgb, mask, mask_visib}/ and the three scene
JSON files. While a scene (chunk) is in progress, each finished image leaves a small record
in SCENE/.records/IMAGE.json (written last, after its images); when every image of the
scene has one, they are merged into scene_gt.json, scene_camera.json and scene_gt_info.json
and the records are removed. A scene with scene_gt.json is complete.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from bislim6d.runtime.errors import DatasetError

RECORDS = ".records"
_PNG_MASK = [cv2.IMWRITE_PNG_BILEVEL, 1]  # 1-bit PNG: cv2.imread gives 0/255 uint8


def write_json_atomic(path: Path, data: object) -> None:
    """Write JSON to path via a temporary file and a rename."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    tmp.replace(path)


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Write bytes to path via a temporary file and a rename."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(path)


def encode_image(image: np.ndarray, fmt: str, path: Path) -> bytes:
    """Encode an RGB (H, W, 3) uint8 image as JPEG (quality 95) or PNG."""
    params = [cv2.IMWRITE_JPEG_QUALITY, 95] if fmt == "jpg" else [cv2.IMWRITE_PNG_COMPRESSION, 1]
    ok, buf = cv2.imencode("." + fmt, cv2.cvtColor(image, cv2.COLOR_RGB2BGR), params)
    if not ok:
        raise DatasetError(f"{path}: could not encode the image as {fmt}")
    return buf.tobytes()


def encode_mask(mask: np.ndarray, path: Path) -> bytes:
    """Encode a boolean mask (H, W) as a 1-bit PNG (reads back as 0/255 with OpenCV)."""
    ok, buf = cv2.imencode(".png", mask.astype(np.uint8) * 255, _PNG_MASK)
    if not ok:
        raise DatasetError(f"{path}: could not encode the mask")
    return buf.tobytes()


@dataclass(frozen=True)
class Layout:
    """Where image ``index`` of a synthetic dataset goes.

    Attributes:
        root: the dataset folder.
        split: split folder name (``train_pbr``).
        scene_size: images per scene folder (chunk).
        fmt: ``jpg`` or ``png`` for the colour images.
    """

    root: Path
    split: str
    scene_size: int
    fmt: str

    def scene_dir(self, scene_id: int) -> Path:
        return self.root / self.split / f"{scene_id:06d}"

    def locate(self, index: int) -> tuple[int, int]:
        """(scene_id, im_id) of image ``index``."""
        return index // self.scene_size, index % self.scene_size

    def scene_done(self, scene_id: int) -> bool:
        return (self.scene_dir(scene_id) / "scene_gt.json").is_file()

    def record_path(self, scene_id: int, im_id: int) -> Path:
        return self.scene_dir(scene_id) / RECORDS / f"{im_id:06d}.json"

    def image_done(self, index: int) -> bool:
        scene_id, im_id = self.locate(index)
        return self.scene_done(scene_id) or self.record_path(scene_id, im_id).is_file()

    def write_image(
        self, index: int, rgb: np.ndarray, masks: list, masks_visib: list, record: dict
    ) -> None:
        """Write one image, its instance masks and (last) its record.

        Args:
            index: image index in the whole dataset.
            rgb: (H, W, 3) uint8 RGB.
            masks, masks_visib: per instance, (H, W) bool full and visible masks.
            record: {"gt": [...], "camera": {...}, "gt_info": [...]} for the scene JSONs.
        """
        scene_id, im_id = self.locate(index)
        scene = self.scene_dir(scene_id)
        for sub in ("rgb", "mask", "mask_visib", RECORDS):
            (scene / sub).mkdir(parents=True, exist_ok=True)
        rgb_path = scene / "rgb" / f"{im_id:06d}.{self.fmt}"
        write_bytes_atomic(rgb_path, encode_image(rgb, self.fmt, rgb_path))
        for inst, (full, visib) in enumerate(zip(masks, masks_visib, strict=True)):
            name = f"{im_id:06d}_{inst:06d}.png"
            write_bytes_atomic(scene / "mask" / name, encode_mask(full, scene / "mask" / name))
            write_bytes_atomic(
                scene / "mask_visib" / name, encode_mask(visib, scene / "mask_visib" / name)
            )
        write_json_atomic(self.record_path(scene_id, im_id), record)

    def finish_scene(self, scene_id: int, im_ids: list[int]) -> None:
        """Merge the records of a complete scene into its three BOP JSON files."""
        scene = self.scene_dir(scene_id)
        gt, camera, info = {}, {}, {}
        for im_id in im_ids:
            path = self.record_path(scene_id, im_id)
            try:
                record = json.loads(path.read_text())
            except (OSError, json.JSONDecodeError) as exc:
                raise DatasetError(f"{path}: unreadable image record ({exc})") from None
            key = str(im_id)
            gt[key], camera[key], info[key] = record["gt"], record["camera"], record["gt_info"]
        write_json_atomic(scene / "scene_camera.json", camera)
        write_json_atomic(scene / "scene_gt_info.json", info)
        write_json_atomic(scene / "scene_gt.json", gt)  # last: its presence marks the scene done
        shutil.rmtree(scene / RECORDS, ignore_errors=True)
