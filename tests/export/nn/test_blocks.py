"""GSConv's channel shuffle: what it computes, and a graph every ONNX backend reads right."""

from __future__ import annotations

import io

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch
from onnx import numpy_helper

from bislim6d.export.nn.blocks import channel_shuffle
from bislim6d.export.nn.model import NetworkConfig, PoseNet


def test_channel_shuffle_interleaves_the_two_halves() -> None:
    x = torch.arange(2 * 6 * 2 * 3, dtype=torch.float32).view(2, 6, 2, 3)
    out = channel_shuffle(x)
    assert [int(i) for i in out[1, :, 0, 0] // 6 % 6] == [0, 3, 1, 4, 2, 5]
    assert torch.equal(out[:, 0::2], x[:, :3]) and torch.equal(out[:, 1::2], x[:, 3:])


def _exported_bislim(input_hw: tuple[int, int] = (96, 128)) -> tuple[bytes, np.ndarray]:
    torch.manual_seed(0)
    net = PoseNet(NetworkConfig("bislim", "n", 3, 1, "cspdarknet")).eval()
    for module in net.modules():  # trained-like BatchNorms: channels that differ
        if isinstance(module, torch.nn.BatchNorm2d):
            module.weight.data.uniform_(0.2, 2.0)
            module.bias.data.normal_(0, 0.5)
    image = torch.rand(1, 3, *input_hw)
    buffer = io.BytesIO()
    torch.onnx.export(
        net, (image,), buffer, dynamo=False, opset_version=17,
        input_names=["images"], output_names=["raw"],
    )  # fmt: skip
    return buffer.getvalue(), image.numpy()


def _constant_indices(graph: onnx.GraphProto) -> dict[str, np.ndarray]:
    values = {i.name: numpy_helper.to_array(i) for i in graph.initializer}
    for node in graph.node:
        if node.op_type == "Constant":
            values[node.output[0]] = numpy_helper.to_array(node.attribute[0].t)
    return values


def test_the_exported_network_permutes_no_channels_with_a_gather() -> None:
    # OpenVINO 2026.5 computes a channel-permuting Gather between convolutions with the
    # inverse permutation (docs/openvino.md): the shuffle must not export as one.
    data, _ = _exported_bislim()
    graph = onnx.load_from_string(data).graph
    constants = _constant_indices(graph)
    for node in graph.node:
        axis = next((a.i for a in node.attribute if a.name == "axis"), 0)
        indices = constants.get(node.input[1]) if node.op_type == "Gather" else None
        if indices is not None and axis == 1 and indices.ndim == 1 and indices.size > 1:
            pytest.fail(f"{node.name} gathers channels {indices[:6]}...")


def test_openvino_and_onnxruntime_agree_on_an_exported_network() -> None:
    ov = pytest.importorskip("openvino")
    data, image = _exported_bislim()
    expected = ort.InferenceSession(data, providers=["CPUExecutionProvider"]).run(
        None, {"images": image}
    )[0]
    core = ov.Core()
    got = core.compile_model(core.read_model(data, b""), "CPU")([image])[0]
    assert np.abs(got - expected).max() < 1e-3 * np.abs(expected).max()
