"""Malformed model metadata: every variant is refused with one line naming model and field."""

import json

import numpy as np
import onnx
import pytest

from bislim6d.runtime.contract import DIRECT_POSE, ModelSpec
from bislim6d.runtime.errors import ModelFormatError
from bislim6d.runtime.metadata import FIELDS
from bislim6d.runtime.model import load_model

from .helpers import constant_model, make_spec

DEEP = "[" * 100000 + "]" * 100000
NAN_CAMERA = [[float("nan"), 0, 32], [0, 500, 32], [0, 0, 1]]


def metadata(**changes: str) -> dict[str, str]:
    """The metadata of a small valid model (2 classes, 64x64, strides 8/16/32), changed."""
    values = make_spec(2, input_size=(64, 64)).to_metadata()
    values.update(changes)
    return values


def refused(values: dict[str, str]) -> str:
    with pytest.raises(ModelFormatError) as info:
        ModelSpec.from_metadata(values, "models/broken.onnx")
    message = str(info.value)
    assert "\n" not in message and message.startswith("models/broken.onnx: ")
    return message


@pytest.mark.parametrize(
    ("key", "value", "says"),
    [
        ("strides", "[]", "strides"),
        ("strides", "[0]", "strides"),
        ("strides", '["8", "16", "32"]', "strides"),
        ("strides", "[8.0, 16, 32]", "strides"),
        ("strides", "[-8, 16, 32]", "strides"),
        ("strides", "[true]", "strides"),
        ("strides", "[7]", "multiple"),
        ("input_size", "[64]", "input_size"),
        ("input_size", '[64, "64"]', "input_size"),
        ("input_size", "[0, 64]", "input_size"),
        ("input_size", "[64, 1e400]", "input_size"),
        ("input_size", "[1000000, 64]", "input_size"),
        ("input_size", "[64, 72]", "multiple"),
        ("pad_value", "300", "pad_value"),
        ("pad_value", '"grey"', "pad_value"),
        ("pad_value", "-1", "pad_value"),
        ("pad_value", "114.5", "pad_value"),
        ("pad_value", "true", "pad_value"),
        ("keypoints_3d", json.dumps([[[0, 0, 0]] * 9, [[0, 0]] * 9]), "keypoints_3d"),
        ("keypoints_3d", json.dumps([[["1", 0, 0]] * 9] * 2), "keypoints_3d"),
        ("keypoints_3d", json.dumps([[[0, 0, 0]] * 8] * 2), "keypoints_3d"),
        ("keypoints_3d", "[[[NaN, 0, 0]]]", "keypoints_3d"),
        ("keypoints_3d", json.dumps([[[0, 0, float("nan")]] * 9] * 2), "keypoints_3d"),
        ("anchors", "[[[10, 13]], [[16, 30], [33, 23]], [[30, 61]]]", "anchors"),
        (
            "anchors",
            "[[[10, 13], [1, 1], [2, 2]], [[16, 30], [33, 23]], [[30, 61], [1, 1]]]",
            "anchors",
        ),
        ("anchors", "[[[10, 13]], [[16, 30]]]", "anchors"),
        ("anchors", "[[[10]], [[16]], [[30]]]", "anchors"),
        ("anchors", "[[[-10, 13]], [[16, 30]], [[30, 61]]]", "anchors"),
        ("anchors", "[[[NaN, 13]], [[16, 30]], [[30, 61]]]", "anchors"),
        ("anchors", "[]", "anchors"),
        ("anchors", '"yolo"', "anchors"),
        ("anchors", "[[], [], []]", "anchors"),
        ("bislim6d_format", '"v1"', "bislim6d_format"),
        ("bislim6d_format", "3", "bislim6d_format"),
        ("bislim6d_format", "true", "bislim6d_format"),
        ("bislim6d_format", "v1", "bislim6d_format"),
        ("training", DEEP, "nested too deeply"),
        ("class_names", DEEP, "nested too deeply"),
        ("training", "[1, 2]", "training"),
        ("training", "{not json", "not valid JSON"),
        ("keypoints_3d", json.dumps([[[1e300, 0, 0]] * 9] * 2), "keypoints_3d"),
        ("anchors", "[[[1e300, 13]], [[16, 30]], [[30, 61]]]", "anchors"),
        ("diameters", "[1e300, 100]", "diameters"),
        ("diameters", "[-5, 100]", "diameters"),
        ("diameters", "[NaN, 100]", "diameters"),
        ("diameters", "[0, 100]", "diameters"),
        ("diameters", "[100]", "differ in length"),
        ("diameters", '["100", 100]', "diameters"),
        ("camera_matrix", json.dumps(NAN_CAMERA), "camera_matrix"),
        ("camera_matrix", "[[0, 0, 32], [0, 0, 32], [0, 0, 1]]", "camera_matrix"),
        ("camera_matrix", "[[-500, 0, 32], [0, 500, 32], [0, 0, 1]]", "camera_matrix"),
        ("camera_matrix", "[[500, 0], [0, 500]]", "camera_matrix"),
        ("camera_matrix", "[[1e300, 0, 32], [0, 500, 32], [0, 0, 1]]", "camera_matrix"),
        ("class_names", "[]", "class_names"),
        ("class_names", '["a", 1]', "class_names"),
        ("class_names", '["a", ""]', "class_names"),
        ("obj_ids", "[1, 1]", "obj_ids"),
        ("obj_ids", '["1", "2"]', "obj_ids"),
        ("obj_ids", "[-1, 2]", "obj_ids"),
        ("symmetric", "[1, 0]", "symmetric"),
        ("keypoint_order", json.dumps("centroid, then box corners"), "keypoint_order"),
        ("keypoint_order", "7", "keypoint_order"),
        ("conf_threshold", '"0.5"', "conf_threshold"),
        ("conf_threshold", "true", "conf_threshold"),
        ("conf_threshold", "1.5", "conf_threshold"),
        ("conf_threshold", "NaN", "conf_threshold"),
        ("max_per_class", "0", "max_per_class"),
        ("max_per_class", "1.5", "max_per_class"),
        ("max_per_class", "true", "max_per_class"),
        ("refine", '"pnp"', "refine"),
        ("refine", "1", "refine"),
    ],
)
def test_malformed_field_is_refused_naming_it(key, value, says):
    assert says in refused(metadata(**{key: value}))


def test_too_many_predictors_are_refused():
    message = refused(metadata(input_size="[16384, 16384]", strides="[1]"))
    assert "predictors" in message


def test_format_version_as_number_or_string_is_read():
    assert ModelSpec.from_metadata(metadata(bislim6d_format="1")).num_classes == 2
    assert ModelSpec.from_metadata(metadata(bislim6d_format='"1"')).num_classes == 2


def test_format_message_says_what_is_read():
    message = refused(metadata(bislim6d_format='"v1"'))
    assert '"v1"' in message and "formats 1, 2" in message


def test_a_keypoints_only_model_is_written_as_format_1():
    values = make_spec(2, input_size=(64, 64)).to_metadata()
    assert values["bislim6d_format"] == "1" and "direct_pose" not in values
    assert not {"conf_threshold", "max_per_class", "refine"} & set(values)  # unless chosen


def test_a_conf_threshold_is_read_back():
    spec = make_spec(2, input_size=(64, 64))
    assert spec.default_conf == 0.25
    spec.conf_threshold = 0.45
    assert ModelSpec.from_metadata(spec.to_metadata()).default_conf == 0.45


def test_a_per_class_limit_is_read_back():
    spec = make_spec(2, input_size=(64, 64))
    spec.max_per_class = 1
    assert ModelSpec.from_metadata(spec.to_metadata()).max_per_class == 1


def test_a_model_with_direct_channels_is_format_2_with_7_more_channels():
    spec = make_spec(2, input_size=(64, 64))
    spec.direct_pose = DIRECT_POSE
    values = spec.to_metadata()
    assert values["bislim6d_format"] == "2"
    read = ModelSpec.from_metadata(values)
    assert read.direct_pose == DIRECT_POSE and read.num_channels == 19 + 2 + 7


def test_direct_channels_in_a_format_1_file_are_refused():
    message = refused(metadata(bislim6d_format="1", direct_pose=json.dumps(DIRECT_POSE)))
    assert "direct_pose needs bislim6d_format 2" in message


def test_an_unknown_direct_pose_encoding_is_refused():
    message = refused(metadata(bislim6d_format="2", direct_pose='"quaternion"'))
    assert "direct_pose 'quaternion'" in message


def test_same_anchor_count_per_stride_is_accepted():
    anchors = "[[[10, 13], [16, 30]], [[30, 61], [62, 45]], [[59, 119], [116, 90]]]"
    spec = ModelSpec.from_metadata(metadata(anchors=anchors))
    assert spec.num_anchors == 2 and spec.anchors[2][1] == (116.0, 90.0)


def test_unknown_keys_are_ignored():
    assert ModelSpec.from_metadata(metadata(future_key='"x"')).class_names == ["thing0", "thing1"]


def test_loading_a_model_with_bad_metadata_names_the_file(tmp_path):
    spec = make_spec(1, input_size=(32, 32))
    raw = np.zeros((spec.num_predictors, spec.num_channels), np.float32)
    path = constant_model(tmp_path / "bad.onnx", spec, raw)
    model = onnx.load(str(path))
    for prop in model.metadata_props:
        if prop.key == "strides":
            prop.value = "[0]"
    onnx.save(model, str(path))
    with pytest.raises(ModelFormatError, match=r"bad\.onnx: invalid bislim6d metadata: strides"):
        load_model(path)


def test_validate_checks_a_directly_built_spec():
    spec = make_spec(1)
    spec.diameters = np.array([-1.0])
    with pytest.raises(ModelFormatError, match="diameters"):
        spec.validate("export")


def test_every_spec_field_has_a_parser():
    assert set(FIELDS) == set(ModelSpec.__dataclass_fields__)


def test_metadata_round_trip_keeps_anchors():
    anchors = [[(10.0, 13.0)], [(30.0, 61.0)], [(116.0, 90.0)]]
    spec = make_spec(1, input_size=(64, 64), anchors=anchors)
    assert ModelSpec.from_metadata(spec.to_metadata()).anchors == anchors


def test_a_refinement_is_read_back():
    spec = make_spec(2, input_size=(64, 64))
    spec.refine = "region"
    assert ModelSpec.from_metadata(spec.to_metadata()).refine == "region"
