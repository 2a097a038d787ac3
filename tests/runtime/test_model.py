import json

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper

from bislim6d.runtime.errors import ModelFormatError
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.model import load_model, onnx_versions

from .helpers import constant_model, make_spec


def background(spec):
    raw = np.zeros((spec.num_predictors, spec.num_channels), np.float32)
    raw[:, 18] = -12
    return raw


def test_valid_model_loads(tmp_path):
    spec = make_spec(2, input_size=(64, 96))
    path = constant_model(tmp_path / "m.onnx", spec, background(spec))
    _, loaded = load_model(path)
    assert loaded.class_names == spec.class_names and loaded.input_size == (64, 96)
    np.testing.assert_allclose(loaded.keypoints_3d, spec.keypoints_3d)
    assert onnx_versions(path) == {"ir_version": 8, "opset": 17}


def test_missing_file(tmp_path):
    with pytest.raises(ModelFormatError, match="model file not found"):
        PoseEstimator(tmp_path / "missing.onnx")


def test_not_onnx(tmp_path):
    path = tmp_path / "fake.onnx"
    path.write_text("this is not a model")
    with pytest.raises(ModelFormatError, match="not an ONNX model") as info:
        PoseEstimator(path)
    assert "\n" not in str(info.value)


def test_onnx_without_metadata(tmp_path):
    spec = make_spec(1, input_size=(32, 32))
    path = constant_model(tmp_path / "m.onnx", spec, background(spec))
    model = onnx.load(str(path))
    del model.metadata_props[:]
    onnx.save(model, str(path))
    with pytest.raises(ModelFormatError, match="not a bislim6d model, metadata lacks"):
        PoseEstimator(path)


def test_metadata_that_does_not_fit_the_output(tmp_path):
    spec = make_spec(2, input_size=(64, 64))
    path = constant_model(tmp_path / "m.onnx", spec, background(spec))
    model = onnx.load(str(path))
    for prop in model.metadata_props:
        if prop.key == "input_size":
            prop.value = json.dumps([128, 128])
    onnx.save(model, str(path))
    with pytest.raises(ModelFormatError, match="want"):
        PoseEstimator(path)


def test_wrong_input_name(tmp_path):
    spec = make_spec(1, input_size=(32, 32))
    raw = background(spec)[None]
    node = helper.make_node("Identity", ["x"], ["raw"])
    graph = helper.make_graph(
        [node], "g",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, list(raw.shape))],
        [helper.make_tensor_value_info("raw", TensorProto.FLOAT, list(raw.shape))],
    )  # fmt: skip
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    helper.set_model_props(model, spec.to_metadata())
    path = tmp_path / "m.onnx"
    onnx.save(model, str(path))
    with pytest.raises(ModelFormatError, match="expected one input named 'images'"):
        PoseEstimator(path)


def _graph_model(path, spec, nodes, initializers, output_type=TensorProto.FLOAT):
    """A model of the given nodes from ``images`` (B, 3, H, W) to ``raw`` (B, N, 19 + C)."""
    H, W = spec.input_size
    graph = helper.make_graph(
        nodes, "g",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, ["B", 3, H, W])],
        [helper.make_tensor_value_info("raw", output_type, ["B", spec.num_predictors,
                                                              spec.num_channels])],
        initializer=initializers,
    )  # fmt: skip
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    helper.set_model_props(model, spec.to_metadata())
    onnx.save(model, str(path))
    return path


def test_non_float_output_is_refused_at_load(tmp_path):
    spec = make_spec(1, input_size=(32, 32))
    nodes = [helper.make_node("Cast", ["images"], ["raw"], to=TensorProto.INT64)]
    path = _graph_model(tmp_path / "int.onnx", spec, nodes, [], TensorProto.INT64)
    with pytest.raises(ModelFormatError, match="must be float32"):
        load_model(path)


def test_a_model_that_fails_to_run_is_one_error(tmp_path):
    spec = make_spec(1, input_size=(32, 32))
    shape = onnx.numpy_helper.from_array(
        np.array([1, spec.num_predictors, spec.num_channels], np.int64), "shape"
    )
    nodes = [helper.make_node("Reshape", ["images", "shape"], ["raw"])]  # 3072 != N (19 + C)
    estimator = PoseEstimator(
        _graph_model(tmp_path / "bad.onnx", spec, nodes, [shape]), camera=np.diag([50, 50, 1.0])
    )
    with pytest.raises(ModelFormatError, match="onnxruntime failed") as info:
        estimator(np.zeros((32, 32, 3), np.uint8))
    assert "\n" not in str(info.value)
