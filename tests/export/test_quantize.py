"""INT8 export: U8S8 QDQ everywhere but the head and its tail; the runtime runs the result."""

from __future__ import annotations

import cv2
import numpy as np
import onnx
import pytest
import torch
from onnx import numpy_helper

from bislim6d.export.cli import export
from bislim6d.export.nn.model import NetworkConfig, PoseNet
from bislim6d.export.onnx_export import compare_outputs, export_onnx, run_onnx
from bislim6d.export.quantize import CALIBRATION_METHODS, WEIGHT_FORMATS, quantize_int8
from bislim6d.runtime.contract import ModelSpec
from bislim6d.runtime.estimator import PoseEstimator


def _tiny_model(tmp_path, images: int = 4, vanishing: bool = False):
    """A bislim n exported at 64x64, a folder of random calibration images, and the spec. Its convs
    get He-initialised weights, unless ``vanishing``: as initialised, the deepest
    activations of this tiny input are 0 on every image (their SiLUs' sigmoids 0.5)."""
    torch.manual_seed(0)
    model = PoseNet(NetworkConfig("bislim", "n", 2)).eval()
    if not vanishing:
        for conv in model.modules():
            if isinstance(conv, torch.nn.Conv2d):
                torch.nn.init.kaiming_normal_(conv.weight)
    spec = ModelSpec(
        class_names=["a", "b"],
        obj_ids=[1, 2],
        keypoints_3d=np.zeros((2, 9, 3)),
        diameters=np.ones(2),
        symmetric=[False, False],
        input_size=(64, 64),
        strides=list(model.strides),
    )
    fp32 = tmp_path / "m.onnx"
    export_onnx(model, spec, fp32)
    calib = tmp_path / "calib"
    calib.mkdir()
    rng = np.random.default_rng(0)
    for i in range(images):
        cv2.imwrite(str(calib / f"{i}.png"), rng.integers(0, 256, (48, 64, 3), np.uint8))
    return fp32, calib, spec


def test_int8_keeps_head_fp32_and_runs(tmp_path):
    fp32, calib, spec = _tiny_model(tmp_path, images=2, vanishing=True)
    int8 = tmp_path / "m_int8.onnx"
    rng = np.random.default_rng(1)
    record = quantize_int8(fp32, int8, calib, limit=2)

    assert sorted(record["fp32_convs"]) == [f"/head/convs.{i}/Conv" for i in range(3)]
    graph = onnx.load(str(int8)).graph
    producers = {out: node for node in graph.node for out in node.output}
    activation_types = {
        init.data_type for init in graph.initializer if init.name.endswith("_zero_point")
    }
    assert onnx.TensorProto.UINT8 in activation_types  # U8S8: uint8 activations
    for node in graph.node:
        if node.op_type == "Conv":
            weight = producers.get(node.input[1])  # None: a plain fp32 initializer
            quantized = weight is not None and weight.op_type == "DequantizeLinear"
            assert quantized != node.name.startswith("/head/"), node.name
    assert producers["raw"].op_type != "DequantizeLinear"  # the tail stays fp32

    estimator = PoseEstimator(int8, camera=np.diag([100.0, 100.0, 1.0]))
    assert estimator.spec.training["quantization"]["quantized_convs"] > 50
    estimator(rng.integers(0, 256, (48, 64, 3), np.uint8))
    images = rng.random((2, 3, 64, 64), dtype=np.float32)
    report = compare_outputs(run_onnx(fp32, images), run_onnx(int8, images), spec)
    assert np.isfinite(report["max_keypoint_diff_px"])


def _activation_scales(path) -> dict[str, float]:
    """Quantisation step of every uint8 activation of a QDQ model, by tensor name."""
    graph = onnx.load(str(path)).graph
    values = {init.name: numpy_helper.to_array(init) for init in graph.initializer}
    return {
        node.input[0]: float(values[node.input[1]])
        for node in graph.node
        if node.op_type == "QuantizeLinear" and values[node.input[2]].dtype == np.uint8
    }


def test_percentile_calibration_clips_ranges_that_minmax_keeps_whole(tmp_path):
    fp32, calib, _ = _tiny_model(tmp_path)
    scales, formats = {}, {}
    for method in ("minmax", "percentile"):
        int8 = tmp_path / f"{method}.onnx"
        formats[method] = quantize_int8(fp32, int8, calib, limit=4, method=method)["format"]
        scales[method] = _activation_scales(int8)
    assert scales["minmax"].keys() == scales["percentile"].keys()
    ratios = np.array([scales["percentile"][k] / scales["minmax"][k] for k in scales["minmax"]])
    assert np.all(ratios < 1)  # every range narrower than the whole one seen
    assert "MinMax calibration" in formats["minmax"]
    assert "Percentile 99.999 calibration" in formats["percentile"]


def test_a_constant_activation_under_percentile_calibration_is_one_clear_error(tmp_path):
    fp32, calib, _ = _tiny_model(tmp_path, vanishing=True)
    with pytest.raises(ValueError, match="m.onnx: percentile calibration needs every activation"):
        quantize_int8(fp32, tmp_path / "x.onnx", calib, limit=4, method="percentile")


def test_nodes_named_to_stay_fp32_keep_float_weights(tmp_path):
    fp32, calib, _ = _tiny_model(tmp_path, images=1)
    int8 = tmp_path / "kept.onnx"
    record = quantize_int8(fp32, int8, calib, limit=1, keep_fp32=("/neck/",))
    graph = onnx.load(str(int8)).graph
    producers = {out: node for node in graph.node for out in node.output}
    convs = [node for node in graph.node if node.op_type == "Conv"]
    quantized = {
        node.name: getattr(producers.get(node.input[1]), "op_type", None) == "DequantizeLinear"
        for node in convs
    }
    assert any(quantized[n] for n in quantized if n.startswith("/backbone/"))
    assert not any(quantized[n] for n in quantized if n.startswith(("/neck/", "/head/")))
    assert record["kept_fp32_prefixes"] == ["/neck/"]
    with pytest.raises(ValueError, match="no node of the model is named /nope/"):
        quantize_int8(fp32, tmp_path / "x.onnx", calib, limit=1, keep_fp32=("/nope/",))


def test_an_unknown_calibration_method_is_refused_by_name(tmp_path):
    fp32, calib, _ = _tiny_model(tmp_path, images=1)
    with pytest.raises(ValueError, match="unknown calibration method 'histogram'"):
        quantize_int8(fp32, tmp_path / "x.onnx", calib, limit=1, method="histogram")


def _conv_weights(path) -> list[np.ndarray]:
    """The quantized conv weights of a QDQ model (the inputs of weight DequantizeLinears)."""
    graph = onnx.load(str(path)).graph
    values = {init.name: numpy_helper.to_array(init) for init in graph.initializer}
    return [
        values[node.input[0]]
        for node in graph.node
        if node.op_type == "DequantizeLinear" and values.get(node.input[0], np.zeros(0)).ndim == 4
    ]


@pytest.mark.parametrize(
    ("weights", "dtype", "low", "high", "kernel"),
    [("s8", np.int8, -127, 127, "U8S8"), ("s8-7bit", np.int8, -64, 64, "U8S8"),
     ("u8", np.uint8, 0, 255, "U8U8")],
)  # fmt: skip
def test_each_weight_format_stores_its_integer_range(tmp_path, weights, dtype, low, high, kernel):
    fp32, calib, _ = _tiny_model(tmp_path, images=1)
    int8 = tmp_path / f"{weights}.onnx"
    record = quantize_int8(fp32, int8, calib, limit=1, weights=weights)
    tensors = _conv_weights(int8)
    assert len(tensors) > 50 and all(t.dtype == dtype for t in tensors)
    assert min(int(t.min()) for t in tensors) >= low and max(int(t.max()) for t in tensors) <= high
    # per channel: the largest weight of some channel reaches the top of the range
    assert max(int(np.abs(t.astype(int)).max()) for t in tensors) >= (high if low < 0 else 200)
    assert record["format"].startswith(f"QDQ {kernel} ")
    PoseEstimator(int8, camera=np.diag([100.0, 100.0, 1.0]))(np.zeros((48, 64, 3), np.uint8))


def test_an_unknown_weight_format_is_refused_by_name(tmp_path):
    fp32, calib, _ = _tiny_model(tmp_path, images=1)
    with pytest.raises(ValueError, match="unknown weight format 's4'"):
        quantize_int8(fp32, tmp_path / "x.onnx", calib, limit=1, weights="s4")
    assert "s8" in WEIGHT_FORMATS


def test_the_export_command_offers_every_calibration_method():
    option = next(p for p in export.params if p.name == "calib_method")
    assert tuple(option.type.choices) == tuple(CALIBRATION_METHODS)
