"""The models that ``speed.py`` times: untrained networks exported like trained ones, and
the shipped models.

Untrained networks get realistic activations: their batch-norm statistics are estimated
on real images (``recalibrate_batchnorm``), since with PyTorch's initial weights and
identity batch norm the activations shrink by ~10x per stage towards zero, which is not
what a trained network computes and would calibrate INT8 on meaningless ranges. Their
head weights are then scaled down so that they detect nothing (random heads on unit
activations would "detect" up to 100 random objects per image and time PnP on garbage);
post-processing is timed separately on generated outputs with 8 objects. They are
exported with ``bislim6d.export.onnx_export.export_onnx`` and quantized with
``bislim6d.export.quantize.quantize_int8``, exactly as ``bislim6d export`` does.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from bislim6d.export.nn.flops import count_flops
from bislim6d.export.nn.model import NetworkConfig, PoseNet
from bislim6d.export.onnx_export import export_onnx
from bislim6d.export.quantize import calibration_images, quantize_int8
from bislim6d.runtime.bop import read_camera_json, read_models_info
from bislim6d.runtime.contract import ModelSpec
from bislim6d.runtime.errors import Bislim6dError
from bislim6d.runtime.image import read_image
from bislim6d.runtime.letterbox import Letterbox, input_tensor
from bislim6d.runtime.model import load_model
from bislim6d.runtime.synthetic import SYNTHETIC_K, synthetic_spec

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("BISLIM6D_SHARED", REPO / ".." / "shared")).resolve()
LMO = SHARED / "data" / "lmo"
NUM_CLASSES = 8


@dataclass(frozen=True)
class BenchModel:
    """One model in fp32 and INT8, and what it costs.

    Attributes:
        network, size: the variant (``NETWORKS``, ``SIZES``).
        input_size: (H, W) px.
        weights: "untrained" or the shipped file's name.
        fp32, int8: the ONNX files.
        params: trainable parameters.
        gflops: conv GFLOPs of one image (``count_flops``).
        backbone: a backbone other than the network's default (a shipped model's), or None.
    """

    network: str
    size: str
    input_size: tuple[int, int]
    weights: str
    fp32: Path
    int8: Path
    params: int
    gflops: float
    backbone: str | None = None

    @property
    def name(self) -> str:
        variant = f"{self.network}-{self.size}"
        return variant if self.backbone is None else f"{variant} ({self.backbone})"


def camera_matrix() -> np.ndarray:
    """K (3, 3) of LM-O when the shared data is present, else the synthetic camera."""
    path = LMO / "camera.json"
    return read_camera_json(path) if path.is_file() else SYNTHETIC_K


def lmo_spec(input_size: tuple[int, int], strides: list[int]) -> ModelSpec:
    """Metadata for the 8 LM-O objects (generated boxes when the shared data is absent)."""
    info = LMO / "models" / "models_info.json"
    if not info.is_file():
        spec = synthetic_spec(NUM_CLASSES, input_size)
        spec.strides = strides
        return spec
    objects = read_models_info(LMO / "models")
    ids = sorted(objects)[:NUM_CLASSES]
    return ModelSpec(
        class_names=[f"obj_{i:06d}" for i in ids],
        obj_ids=ids,
        keypoints_3d=np.stack([objects[i].keypoints for i in ids]),
        diameters=np.array([objects[i].diameter for i in ids]),
        symmetric=[objects[i].symmetric for i in ids],
        input_size=input_size,
        strides=strides,
        camera_matrix=camera_matrix(),
        training={"weights": "untrained (benchmarks/speed.py), batch norm recalibrated"},
    )


def image_tensors(folder: Path, input_size: tuple[int, int], count: int) -> torch.Tensor:
    """(count, 3, H, W) inputs made from a folder's images exactly as the runtime makes them."""
    tensors = []
    for path in calibration_images(folder, count):
        image = read_image(path)
        tensors.append(input_tensor(Letterbox.fit(image.shape[:2], input_size).apply(image)))
    return torch.from_numpy(np.concatenate(tensors))


def recalibrate_batchnorm(model: nn.Module, images: torch.Tensor, batch: int = 4) -> None:
    """Set every batch norm's running mean/var to its statistics over ``images`` (B, 3, H, W)."""
    for module in model.modules():
        if isinstance(module, nn.BatchNorm2d):
            module.reset_running_stats()
            module.momentum = None  # cumulative average over all batches
    model.train()
    with torch.no_grad():
        for start in range(0, len(images), batch):
            model(images[start : start + batch])
    model.eval()


def silence_heads(model: PoseNet, factor: float = 1e-3) -> None:
    """Scale the head's output convs' weights so that every output stays near its prior
    (no detections). Output convs are the head's convs with a bias (its Conv-BN blocks
    have none), in every head kind."""
    with torch.no_grad():
        for conv in model.head.modules():
            if isinstance(conv, nn.Conv2d) and conv.bias is not None:
                conv.weight.mul_(factor)


def untrained_model(
    network: str, size: str, input_size: tuple[int, int], calib: Path, cache: Path
) -> BenchModel:
    """Export (or reuse from ``cache``) an untrained network in fp32 and INT8."""
    stem = f"{network}-{size}-{input_size[0]}x{input_size[1]}"
    fp32, int8 = cache / f"{stem}.onnx", cache / f"{stem}_int8.onnx"
    torch.manual_seed(0)
    model = PoseNet(NetworkConfig(network, size, NUM_CLASSES))
    cost = count_flops(model, input_size)
    if not fp32.is_file():
        recalibrate_batchnorm(model, image_tensors(calib, input_size, 16))
        silence_heads(model)
        export_onnx(model, lmo_spec(input_size, list(model.strides)), fp32)
    if not int8.is_file():
        quantize_int8(fp32, int8, calib, limit=16)
    return BenchModel(network, size, input_size, "untrained", fp32, int8, cost.params, cost.gflops)


def shipped_models(folder: Path, calib: Path, cache: Path) -> list[BenchModel]:
    """The fp32 models in ``folder`` (``*.onnx`` but ``*_int8.onnx``), with their INT8
    sibling ``NAME_int8.onnx`` if shipped, else one quantized into ``cache``."""
    found = []
    for fp32 in sorted(folder.glob("*.onnx")):
        if fp32.stem.endswith("_int8"):
            continue
        spec = load_model(fp32, threads=1)[1]
        network, size = spec.training.get("network"), spec.training.get("size")
        if network is None or size is None:
            raise Bislim6dError(f"{fp32}: metadata 'training' lacks network/size")
        int8 = fp32.with_name(f"{fp32.stem}_int8.onnx")
        if not int8.is_file():
            int8 = cache / int8.name
            if not int8.is_file():
                quantize_int8(fp32, int8, calib, limit=16)
        backbone = spec.training.get("backbone")
        config = NetworkConfig(
            network,
            size,
            spec.num_classes,
            spec.num_anchors,
            backbone=backbone,
            direct=spec.direct_pose is not None,
        )
        cost = count_flops(PoseNet(config), spec.input_size)
        found.append(
            BenchModel(
                network,
                size,
                spec.input_size,
                fp32.name,
                fp32,
                int8,
                cost.params,
                cost.gflops,
                backbone=backbone,
            )
        )
    return found
