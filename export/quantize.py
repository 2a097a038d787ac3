"""Static INT8 quantization (QDQ, uint8 activations, int8 per-channel weights) with onnxruntime.

Calibrated on real images preprocessed exactly as the runtime does. Choices, measured
with onnxruntime 1.32 on an AVX-512 VNNI Xeon (``benchmarks/speed.py``):

* U8S8, not S8S8: on x86 onnxruntime does not fuse int8-activation QDQ convs into
  QLinearConv (it runs DequantizeLinear -> fp32 Conv -> QuantizeLinear, slower than fp32);
  uint8 activations with int8 weights take its VNNI kernels.
* Every operator the quantizer supports is quantized, not only the convs: with fp32
  SiLUs, adds and concats between INT8 convs, each conv is wrapped in Q/DQ passes and
  transposes that cost more than the INT8 convs save. Depthwise convs are quantized too:
  alone they gain little, but keeping them fp32 adds a Q/DQ pair around each.
* Left in fp32: the heads' 1x1 convs and everything after them (the keypoint tail, where
  8-bit steps would cost sub-pixel accuracy). The kept node names go into the metadata.
* ``keep_fp32`` (``export --int8-keep-fp32 PREFIX``) leaves more nodes in fp32, by name
  prefix: on the lite0 backbone the stem and the first blocks, at high resolution with
  few channels, lose most accuracy to 8 bits (``benchmarks/int8_calibration.py``).
* Calibration: MinMax by default (each activation's range over the calibration images);
  percentile (the central 99.999%) clips rare large activations for finer steps
  elsewhere (``benchmarks/int8_calibration.py`` scores the two). onnxruntime's entropy
  calibration is not offered: with onnxruntime 1.32 it gave exactly MinMax's scale for
  every activation of the shipped nano, a lite0 model and the test model.
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np
import onnx
from onnxruntime.quantization import (
    CalibrationDataReader,
    CalibrationMethod,
    QuantFormat,
    QuantType,
    quantize_static,
)
from onnxruntime.quantization.shape_inference import quant_pre_process
from tqdm import tqdm

from bislim6d.runtime.bop import IMAGE_SUFFIXES
from bislim6d.runtime.contract import INPUT_NAME, ModelSpec
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.image import read_image

from .onnx_export import write_onnx

#: ``--calib-method`` name -> (onnxruntime calibrator, its extra options, metadata label)
CALIBRATION_METHODS: dict[str, tuple[CalibrationMethod, dict, str]] = {
    "minmax": (CalibrationMethod.MinMax, {}, "MinMax"),
    "percentile": (CalibrationMethod.Percentile, {"CalibPercentile": 99.999}, "Percentile 99.999"),
}

#: weight format -> (onnxruntime weight type, 7-bit range, metadata label). s8 is what the
#: export writes. On x86 CPUs without VNNI, onnxruntime's U8S8 kernels add pairs of
#: u8 x s8 products in 16 bits, which saturate; 7-bit weights (s8-7bit) or uint8 weights (u8,
#: other kernels) avoid it, but scored lower on the LM-O recipe even on such a CPU
#: (benchmarks/int8_kernels.py, benchmarks/results/int8_kernels.md).
WEIGHT_FORMATS: dict[str, tuple[QuantType, bool, str]] = {
    "s8": (QuantType.QInt8, False, "U8S8 (uint8 activations, int8 per-channel weights)"),
    "s8-7bit": (QuantType.QInt8, True, "U8S8 (uint8 activations, 7-bit int8 per-channel weights)"),
    "u8": (QuantType.QUInt8, False, "U8U8 (uint8 activations, uint8 per-channel weights)"),
}


class _ImageReader(CalibrationDataReader):
    def __init__(self, tensors: Iterator[np.ndarray]) -> None:
        self.tensors = tensors

    def get_next(self) -> dict[str, np.ndarray] | None:
        tensor = next(self.tensors, None)
        return None if tensor is None else {INPUT_NAME: tensor}


def calibration_images(folder: Path, limit: int) -> list[Path]:
    """Up to ``limit`` image files of a folder (recursively), evenly spread, sorted."""
    files = sorted(p for p in Path(folder).rglob("*") if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise ValueError(f"{folder}: no calibration images found")
    step = max(1, len(files) // limit)
    return files[::step][:limit]


def excluded_nodes(model: onnx.ModelProto) -> list[str]:
    """The head convs (the last convs before the output) and every node after them.

    Found by walking back from the output through every node that is not a Conv, and
    stopping at Convs (the head's) and at Shape nodes (the reshapes' sizes, which lead
    back into the network but carry no values to quantise).
    """
    producer = {out: node for node in model.graph.node for out in node.output}
    pending = [producer[o.name] for o in model.graph.output if o.name in producer]
    excluded: dict[str, None] = {}
    while pending:
        node = pending.pop()
        if node.name in excluded:
            continue
        excluded[node.name] = None
        if node.op_type not in ("Conv", "Shape"):
            pending += [producer[name] for name in node.input if name in producer]
    return list(excluded)


def nodes_named(model: onnx.ModelProto, prefixes: tuple[str, ...]) -> list[str]:
    """The names of the nodes that start with one of ``prefixes``; ValueError naming a
    prefix that matches none."""
    names = [node.name for node in model.graph.node]
    for prefix in prefixes:
        if not any(name.startswith(prefix) for name in names):
            raise ValueError(f"no node of the model is named {prefix}...")
    return [name for name in names if prefixes and name.startswith(prefixes)]


def calibration_inputs(
    fp32_path: Path, paths: Iterable[Path]
) -> tuple[ModelSpec, Iterator[np.ndarray]]:
    """The model's spec, and its inputs (1, 3, H, W) float32 for the images at ``paths``,
    preprocessed exactly as the runtime does (made one at a time, as they are taken)."""
    estimator = PoseEstimator(fp32_path, camera=np.eye(3), refine="none")
    return estimator.spec, (estimator.preprocess(read_image(p))[0] for p in paths)


def quantize_int8(
    fp32_path: Path,
    int8_path: Path,
    calib_folder: Path,
    limit: int = 64,
    op_types: list[str] | None = None,
    method: str = "minmax",
    keep_fp32: tuple[str, ...] = (),
    weights: str = "s8",
) -> dict:
    """Write an INT8 QDQ version of a bislim6d fp32 model; returns what was quantized.

    ``op_types``: the operator types to quantise (None: every type onnxruntime can; the
    others stay fp32). ``method``: a key of CALIBRATION_METHODS. ``keep_fp32``: node
    name prefixes (e.g. ``/backbone/body/_blocks.0/``) whose nodes stay fp32 as well; a
    prefix that names no node is a ValueError. ``weights``: a key of WEIGHT_FORMATS. A
    progress bar (on a terminal) counts the calibration images.
    """
    if method not in CALIBRATION_METHODS:
        raise ValueError(
            f"unknown calibration method {method!r} ({', '.join(CALIBRATION_METHODS)})"
        )
    if weights not in WEIGHT_FORMATS:
        raise ValueError(f"unknown weight format {weights!r} ({', '.join(WEIGHT_FORMATS)})")
    weight_type, reduce_range, weights_label = WEIGHT_FORMATS[weights]
    calibrator, calibrator_options, method_label = CALIBRATION_METHODS[method]
    paths = calibration_images(calib_folder, limit)
    bar = tqdm(paths, desc="INT8 calibration", unit="img", disable=None, leave=False)
    spec, tensors = calibration_inputs(fp32_path, bar)
    with tempfile.TemporaryDirectory() as tmp:
        prepared = Path(tmp) / "prepared.onnx"
        quant_pre_process(str(fp32_path), str(prepared), skip_symbolic_shape=True)
        model = onnx.load(str(prepared))
        excluded = excluded_nodes(model) + nodes_named(model, keep_fp32)
        quantized = Path(tmp) / "int8.onnx"
        try:
            quantize_static(
                str(prepared),
                str(quantized),
                _ImageReader(tensors),
                quant_format=QuantFormat.QDQ,
                activation_type=QuantType.QUInt8,
                weight_type=weight_type,
                per_channel=True,
                reduce_range=reduce_range,
                nodes_to_exclude=excluded,
                calibrate_method=calibrator,
                op_types_to_quantize=op_types,
                extra_options=calibrator_options,
            )
        except ValueError as exc:
            if "bins" not in str(exc):
                raise
            raise ValueError(
                f"{fp32_path}: {method} calibration needs every activation to vary over the "
                f"calibration images, and one is constant (onnxruntime: {exc}); use minmax"
            ) from None
        proto = onnx.load(str(quantized))
    convs = {n.name for n in model.graph.node if n.op_type == "Conv"}
    record = {
        "format": f"QDQ {weights_label}, {method_label} calibration",
        "calibration_images": len(paths),
        "quantized_convs": len(convs) - len(convs.intersection(excluded)),
        "fp32_convs": [name for name in excluded if name in convs],
        "fp32_nodes": excluded,
    }
    if op_types is not None:
        record["op_types"] = op_types
    if keep_fp32:
        record["kept_fp32_prefixes"] = list(keep_fp32)
    spec.training = {**spec.training, "quantization": record}
    write_onnx(proto, spec, int8_path)
    return record
