"""INT8 export: U8S8 QDQ everywhere but the head and its tail; the runtime runs the result."""

from __future__ import annotations

import cv2
import numpy as np
import onnx
import torch

from bislim6d.export.nn.model import NetworkConfig, PoseNet
from bislim6d.export.onnx_export import compare_outputs, export_onnx, run_onnx
from bislim6d.export.quantize import quantize_int8
from bislim6d.runtime.contract import ModelSpec
from bislim6d.runtime.estimator import PoseEstimator


def test_int8_keeps_head_fp32_and_runs(tmp_path):
    torch.manual_seed(0)
    model = PoseNet(NetworkConfig("bislim", "n", 2)).eval()
    spec = ModelSpec(
        class_names=["a", "b"],
        obj_ids=[1, 2],
        keypoints_3d=np.zeros((2, 9, 3)),
        diameters=np.ones(2),
        symmetric=[False, False],
        input_size=(64, 64),
        strides=list(model.strides),
    )
    fp32, int8 = tmp_path / "m.onnx", tmp_path / "m_int8.onnx"
    export_onnx(model, spec, fp32)
    calib = tmp_path / "calib"
    calib.mkdir()
    rng = np.random.default_rng(0)
    for i in range(2):
        cv2.imwrite(str(calib / f"{i}.png"), rng.integers(0, 256, (48, 64, 3), np.uint8))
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
