"""Every network variant and size builds, runs at two input sizes, exports, and loads."""

from __future__ import annotations

import numpy as np
import onnx
import pytest
import torch

from bislim6d.export.nn.model import NETWORKS, SIZES, NetworkConfig, PoseNet, count_parameters
from bislim6d.export.onnx_export import export_onnx, run_onnx
from bislim6d.runtime.contract import DIRECT_POSE, ModelSpec
from bislim6d.runtime.estimator import PoseEstimator

NUM_CLASSES = 3


def _spec(model: PoseNet, input_size: tuple[int, int], anchors=None) -> ModelSpec:
    return ModelSpec(
        class_names=["a", "b", "c"],
        obj_ids=[1, 2, 3],
        keypoints_3d=np.zeros((NUM_CLASSES, 9, 3)),
        diameters=np.ones(NUM_CLASSES),
        symmetric=[False] * NUM_CLASSES,
        input_size=input_size,
        strides=list(model.strides),
        anchors=anchors,
        direct_pose=DIRECT_POSE if model.config.num_direct else None,
    )


@pytest.mark.parametrize("size", list(SIZES))
@pytest.mark.parametrize("network", NETWORKS)
def test_forward_shapes_at_two_input_sizes(network: str, size: str) -> None:
    model = PoseNet(NetworkConfig(network, size, NUM_CLASSES)).eval()
    for H, W in [(64, 64), (96, 128)]:
        with torch.no_grad():
            raw = model(torch.zeros(2, 3, H, W))
        expected = sum((H // s) * (W // s) for s in model.strides)
        assert raw.shape == (2, expected, 19 + NUM_CLASSES + model.config.num_direct)
        assert torch.isfinite(raw).all()


@pytest.mark.parametrize("network", NETWORKS)
def test_variants_differ_in_structure(network: str) -> None:
    """Sizes grow monotonically in parameters, so n/s/m really are three models."""
    counts = [count_parameters(PoseNet(NetworkConfig(network, s, 1))) for s in SIZES]
    assert counts == sorted(counts) and len(set(counts)) == 3


@pytest.mark.parametrize("size", list(SIZES))
@pytest.mark.parametrize("network", NETWORKS)
def test_exports_to_onnx_that_the_runtime_runs(network: str, size: str, tmp_path) -> None:
    model = PoseNet(NetworkConfig(network, size, NUM_CLASSES)).eval()
    spec = _spec(model, (64, 96))
    path = tmp_path / f"{network}-{size}.onnx"
    export_onnx(model, spec, path)
    estimator = PoseEstimator(path, camera=np.diag([100.0, 100.0, 1.0]))
    image = np.random.default_rng(0).integers(0, 255, (48, 80, 3), dtype=np.uint8)
    estimator(image)  # runs end to end (an untrained model may detect nothing)
    images = np.random.default_rng(1).random((2, 3, 64, 96), dtype=np.float32)
    with torch.no_grad():
        expected = model(torch.from_numpy(images)).numpy()
    np.testing.assert_allclose(run_onnx(path, images), expected, rtol=1e-3, atol=1e-3)


def test_anchors_multiply_the_predictors(tmp_path) -> None:
    anchors = [[(10, 13), (16, 30)], [(30, 61), (62, 45)], [(59, 119), (116, 90)]]
    model = PoseNet(NetworkConfig("bislim", "n", NUM_CLASSES, num_anchors=2)).eval()
    with torch.no_grad():
        raw = model(torch.zeros(1, 3, 64, 64))
    assert raw.shape == (1, 2 * (64 + 16 + 4), 19 + NUM_CLASSES)
    export_onnx(model, _spec(model, (64, 64), anchors), tmp_path / "a.onnx")
    assert PoseEstimator(tmp_path / "a.onnx").spec.num_anchors == 2


@pytest.mark.parametrize(("activation", "op"), [("relu", "Relu"), ("hardswish", "HardSwish")])
def test_activation_option_replaces_every_silu_in_the_exported_graph(
    activation: str, op: str, tmp_path
) -> None:
    model = PoseNet(NetworkConfig("bislim", "n", NUM_CLASSES, activation=activation)).eval()
    assert not any(isinstance(m, torch.nn.SiLU) for m in model.modules())
    path = tmp_path / f"{activation}.onnx"
    export_onnx(model, _spec(model, (64, 96)), path)
    ops = {node.op_type for node in onnx.load(path).graph.node}
    assert op in ops and "Sigmoid" not in ops
    silu = PoseNet(NetworkConfig("bislim", "n", NUM_CLASSES)).eval()
    assert count_parameters(silu) == count_parameters(model)


def test_unknown_activation_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown activation 'gelu'"):
        NetworkConfig("bislim", "n", NUM_CLASSES, activation="gelu")
    with pytest.raises(ValueError, match="LeakyReLU"):
        NetworkConfig("yolo6d", "n", NUM_CLASSES, activation="relu")
