"""Training data: BOP datasets (real or rendered) -> augmented network inputs + keypoints.

Each sample is one image with all its annotated objects of known classes; objects
less visible than ``min_visib`` are left out of the targets. Several datasets mix by
weight through ``mixing_weights`` (a weighted sampler draws frames).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from bislim6d.runtime.bop import BopDataset, Frame, ObjectModel
from bislim6d.runtime.contract import DEFAULT_PAD_VALUE
from bislim6d.runtime.direct import NUM_DIRECT_CHANNELS, encode_direct, focal_length
from bislim6d.runtime.image import read_image
from bislim6d.runtime.keypoints import project
from bislim6d.runtime.letterbox import input_tensor

from .augment import (
    AugmentConfig,
    apply_warp,
    augment_hsv,
    blur_and_noise,
    crop_offset,
    paste_occluders,
    sample_warp,
)

PHOTO_SUFFIXES = (".png", ".jpg", ".jpeg")
#: One training sample: image (3, H, W), keypoints (M, 9, 2) px, classes (M,), direct (M, 7).
Sample = tuple[torch.Tensor, np.ndarray, np.ndarray, np.ndarray]


@dataclass
class DataSource:
    """One BOP dataset to train from.

    Attributes:
        root: dataset folder; split: its split folder (auto when None);
        split_file: optional SCENE/IMAGE_ID list; weight: share of the samples drawn.
    """

    root: str
    split: str | None = None
    split_file: str | None = None
    weight: float = 1.0


def load_photos(folder: str | None, max_side: int = 640) -> list[np.ndarray]:
    """Photos to cut occluders from, downscaled so the longer side is at most max_side."""
    if not folder:
        return []
    photos = []
    for path in sorted(Path(folder).iterdir()):
        if path.suffix.lower() in PHOTO_SUFFIXES:
            image = read_image(path)
            scale = min(1.0, max_side / max(image.shape[:2]))
            photos.append(cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA))
    return photos


class PoseDataset(Dataset):
    """Frames of several BOP datasets, with their targets for the known classes.

    Args:
        sources: the datasets.
        obj_ids: BOP object ids of the classes, in class order.
        input_size: (H, W) network input.
        augment: augmentation settings, or None for the plain letterbox (validation).
        occluder_photos: photos to cut occluders from.
        min_visib: objects with a smaller visible fraction are not targets.
        seed: base of the per-sample random streams (sample i of epoch e is reproducible).
        crop_size: (h, w): augmented samples are windows of the input at its scale,
            around a random object (cheaper training steps); None: the whole input.
    """

    def __init__(
        self,
        sources: list[DataSource],
        obj_ids: list[int],
        input_size: tuple[int, int],
        augment: AugmentConfig | None = None,
        occluder_photos: list[np.ndarray] | None = None,
        min_visib: float = 0.1,
        seed: int = 0,
        crop_size: tuple[int, int] | None = None,
    ) -> None:
        self.sources = sources
        self.crop_size = None if crop_size is None else tuple(crop_size)
        self.datasets = [BopDataset(s.root, s.split, s.split_file) for s in sources]
        self.frames: list[Frame] = [f for d in self.datasets for f in d.frames]
        self.source_of = np.concatenate([np.full(len(d), i) for i, d in enumerate(self.datasets)])
        self.class_of = {obj_id: c for c, obj_id in enumerate(obj_ids)}
        self.objects: dict[int, ObjectModel] = {}
        for d in self.datasets:
            self.objects.update({k: v for k, v in d.objects.items() if k in self.class_of})
        missing = [o for o in obj_ids if o not in self.objects]
        if missing:
            raise ValueError(f"classes {missing} are in no dataset's models_info.json")
        self.keypoints_3d = {o: self.objects[o].keypoints for o in obj_ids}
        self.input_size = tuple(input_size)
        self.augment = augment
        self.photos = occluder_photos or []
        self.min_visib = min_visib
        self.seed = seed

    def __len__(self) -> int:
        return len(self.frames)

    def mixing_weights(self) -> torch.Tensor:
        """(len,) per-frame sampling weights so that each source gets its weight's share."""
        counts = np.bincount(self.source_of, minlength=len(self.sources))
        shares = np.array([s.weight for s in self.sources]) / counts
        return torch.as_tensor(shares[self.source_of], dtype=torch.double)

    def __getitem__(self, index: int) -> Sample:
        """Frame ``index`` as augmented in epoch 0 (see ``sample``; training draws each
        epoch's augmentation through ``EpochSamples``)."""
        return self.sample(index, 0)

    def sample(self, index: int, epoch: int) -> Sample:
        """-> image (3, H, W) float32 RGB in [0, 1], keypoints (M, 9, 2) px, classes (M,),
        direct pose targets (M, 7) (``bislim6d.runtime.direct``, for the warped camera).

        The augmentation is drawn from the stream (seed, epoch, index). (H, W) is the
        input size, or the crop size for augmented samples when cropping.
        """
        frame = self.frames[index]
        rng = None
        if self.augment is not None:
            rng = np.random.default_rng([self.seed, epoch, index])
        image = read_image(frame.rgb_path)
        warp = sample_warp(rng, frame.K, image.shape[:2], self.input_size, self.augment)
        keypoints, classes, direct = self._targets(frame, warp.rotation, warp.K)
        out_size = self.input_size
        if rng is not None and self.crop_size is not None:
            offset = crop_offset(rng, keypoints[:, 0], self.input_size, self.crop_size)
            warp, out_size = warp.shifted(offset), self.crop_size
            keypoints = (keypoints - offset).astype(np.float32)
        image = apply_warp(image, warp, out_size, DEFAULT_PAD_VALUE)
        if rng is not None:
            image = self._photometric(image, keypoints, rng)
        return torch.from_numpy(input_tensor(image)[0]), keypoints, classes, direct

    def _targets(
        self, frame: Frame, camera_rotation: np.ndarray, K: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Keypoints (M, 9, 2) px, classes (M,) and direct targets (M, 7) of the objects
        seen by the camera K (3, 3) turned by ``camera_rotation`` (3, 3)."""
        kps, classes, rotations, centres = [], [], [], []
        for gt in frame.gt:
            if gt.obj_id not in self.class_of:
                continue
            if gt.visib_fract is not None and gt.visib_fract < self.min_visib:
                continue
            R, t = camera_rotation @ gt.R, camera_rotation @ gt.t
            kps.append(project(self.keypoints_3d[gt.obj_id], R, t, K))
            classes.append(self.class_of[gt.obj_id])
            rotations.append(R)
            centres.append(R @ self.keypoints_3d[gt.obj_id][0] + t)
        direct = np.zeros((0, NUM_DIRECT_CHANNELS))
        if kps:
            direct = encode_direct(np.array(rotations), np.array(centres), focal_length(K))
        return (
            np.array(kps, np.float32).reshape(-1, 9, 2),
            np.array(classes, np.int64),
            direct.astype(np.float32),
        )

    def _photometric(
        self, image: np.ndarray, keypoints: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        cfg = self.augment
        if keypoints.size:
            boxes = np.concatenate([keypoints.min(axis=1), keypoints.max(axis=1)], axis=1)
            paste_occluders(image, boxes, self.photos, rng, cfg)
        augment_hsv(image, rng, cfg.hsv)
        return blur_and_noise(image, rng, cfg)


class EpochSamples(Dataset):
    """A PoseDataset indexed by (epoch, frame index) keys.

    The epoch travels with each key, so worker processes that live across epochs
    (persistent workers) draw each epoch's augmentation without shared state.
    """

    def __init__(self, dataset: PoseDataset) -> None:
        self.dataset = dataset

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, key: tuple[int, int]) -> Sample:
        epoch, index = key
        return self.dataset.sample(index, epoch)


def collate(batch: list[Sample]) -> tuple[torch.Tensor, list[np.ndarray], list, list]:
    """Stack images; keep per-image keypoints, classes and direct targets as lists."""
    images, keypoints, classes, direct = zip(*batch, strict=True)
    return torch.stack(images), list(keypoints), list(classes), list(direct)
