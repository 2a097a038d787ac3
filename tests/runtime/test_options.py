"""Option values: the API and the CLI refuse NaN, infinities and out-of-range values."""

import math
import threading

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from bislim6d.runtime.cli import cli
from bislim6d.runtime.errors import CameraError, OptionError
from bislim6d.runtime.estimator import PoseEstimator

from .helpers import constant_model, encode_objects, make_spec, square_keypoints

K = np.array([[500.0, 0, 160], [0, 500.0, 120], [0, 0, 1]])


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    spec = make_spec(2, input_size=(64, 64), camera=K)
    kp = square_keypoints(20, 24)
    raw = encode_objects(spec, [(0, kp + 0.3 * (np.arange(18).reshape(9, 2) % 3))])
    return constant_model(tmp_path_factory.mktemp("m") / "m.onnx", spec, raw)


@pytest.mark.parametrize(
    "options",
    [
        {"conf": math.nan},
        {"conf": -1},
        {"conf": 1.5},
        {"conf": math.inf},
        {"conf": "0.5"},
        {"iou": math.nan},
        {"iou": -0.1},
        {"threads": -3},
        {"threads": 0},
        {"threads": 2.5},
        {"threads": True},
        {"threads": 10**6},
        {"max_detections": 0},
        {"max_detections": 1.0},
        {"max_per_class": 1.5},
        {"max_per_class": -1},
        {"tta": "yes"},
        {"refine": 1},
        {"refine_steps": 3},  # without refine="region"
    ],
    ids=lambda o: f"{next(iter(o))}={next(iter(o.values()))!r}",
)
def test_estimator_refuses_bad_options(model, options):
    with pytest.raises(OptionError, match=next(iter(options))) as info:
        PoseEstimator(model, **options)
    assert isinstance(info.value, ValueError) and "\n" not in str(info.value)


def test_unknown_pnp_method_is_refused(model):
    with pytest.raises(OptionError, match="unknown PnP method"):
        PoseEstimator(model, pnp="dls")


@pytest.mark.parametrize(
    "camera",
    [
        -K,
        K * [[1, 1, 1], [1, 0, 1], [1, 1, 1]],
        np.full((3, 3), np.nan),
        K[:2],
        K.ravel(),
        K * [[1, 1, 1], [1, 1, 1e300], [1, 1, 1]],
        "not a matrix",
    ],
    ids=["negative", "zero-fy", "nan", "2x3", "flat", "huge-cy", "text"],
)
def test_per_call_camera_is_checked(model, camera):
    estimator = PoseEstimator(model)
    with pytest.raises(CameraError):
        estimator(np.zeros((240, 320, 3), np.uint8), camera=camera)


def test_estimator_camera_is_checked(model):
    with pytest.raises(CameraError, match="positive"):
        PoseEstimator(model, camera=-K)


def test_last_timings_belong_to_the_calling_thread(model):
    estimator = PoseEstimator(model)
    image = np.zeros((240, 320, 3), np.uint8)
    seen = {}

    def work():
        estimator(image)
        seen["worker"] = estimator.last_timings

    thread = threading.Thread(target=work)
    thread.start()
    thread.join()
    assert set(seen["worker"]) == {"preprocess", "inference", "postprocess", "pnp"}
    assert estimator.last_timings == {}  # this thread has not called it yet
    estimator(image)
    assert estimator.last_timings is not seen["worker"]


@pytest.mark.parametrize(
    "args",
    [
        ["--conf", "nan"],
        ["--conf", "inf"],
        ["--conf", "-0.1"],
        ["--conf", "abc"],
        ["--iou", "nan"],
        ["--iou", "1.01"],
        ["--threads", "0"],
        ["--threads", "100000"],
        ["--max-det", "0"],
        ["--max-per-class", "-1"],
        ["--max-per-class", "x"],
    ],
)
@pytest.mark.parametrize("command", ["predict", "eval"])
def test_cli_refuses_bad_values(model, tmp_path, command, args):
    result = CliRunner().invoke(cli, [command, str(model), str(tmp_path), *args])
    assert result.exit_code == 2, result.output
    assert "Invalid value" in result.output and args[0] in result.output


def test_the_models_per_class_limit_is_the_default_and_0_lifts_it(tmp_path):
    """Two objects of one class: both kept without a limit, the better one alone by a
    model that says max_per_class 1, both again with max_per_class 0; the summary line
    says which limit ran."""
    spec = make_spec(2, input_size=(64, 64), camera=K)
    objects = [(0, square_keypoints(4, 16)), (0, square_keypoints(40, 16))]
    raw = encode_objects(spec, objects)
    plain = constant_model(tmp_path / "plain.onnx", spec, raw)
    spec.max_per_class = 1
    single = constant_model(tmp_path / "single.onnx", spec, raw)
    image = np.zeros((64, 64, 3), np.uint8)
    assert len(PoseEstimator(plain)(image)) == 2
    assert len(PoseEstimator(single)(image)) == 1
    assert len(PoseEstimator(single, max_per_class=0)(image)) == 2
    assert len(PoseEstimator(plain, max_per_class=1)(image)) == 1
    images = tmp_path / "images"
    images.mkdir()
    cv2.imwrite(str(images / "a.png"), image)
    for model, args, says in [
        (single, [], "1 detection, 0 failed, 0 skipped (conf 0.25, default; at most 1 per "
         "class, the model's)"),
        (single, ["--max-per-class", "0"], "2 detections, 0 failed, 0 skipped (conf 0.25, "
         "default)"),
        (plain, ["--max-per-class", "1"], "(conf 0.25, default; at most 1 per class)"),
    ]:  # fmt: skip
        out = tmp_path / f"out{len(args)}{model.stem}"
        result = CliRunner().invoke(
            cli, ["predict", str(model), str(images), "--out", str(out), *args]
        )
        assert result.exit_code == 0 and says in result.output, result.output


def test_the_models_conf_threshold_is_the_default_and_conf_overrides_it(tmp_path):
    """One object scored sigmoid(0) = 0.5: kept at 0.25 (no conf_threshold), dropped by a
    model that says 0.6, kept again by an explicit conf."""
    spec = make_spec(2, input_size=(64, 64), camera=K)
    raw = encode_objects(spec, [(0, square_keypoints(20, 24))])
    raw[raw[:, 18] > 0, 18] = 0.0  # the object's confidence logit
    image = np.zeros((64, 64, 3), np.uint8)
    plain = constant_model(tmp_path / "plain.onnx", spec, raw)
    spec.conf_threshold = 0.6
    strict = constant_model(tmp_path / "strict.onnx", spec, raw)
    assert len(PoseEstimator(plain)(image)) == 1
    assert PoseEstimator(strict)(image) == []
    assert len(PoseEstimator(strict, conf=0.4)(image)) == 1
    result = CliRunner().invoke(cli, ["info", str(strict)])
    assert "conf_threshold: 0.6" in result.output
    images = tmp_path / "images"
    images.mkdir()
    cv2.imwrite(str(images / "a.png"), image)
    for model, args, says in [
        (strict, [], "0 detections, 0 failed, 0 skipped (conf 0.6, the model's)"),
        (strict, ["--conf", "0.4"], "1 detection, 0 failed, 0 skipped (conf 0.4)"),
        (plain, [], "1 detection, 0 failed, 0 skipped (conf 0.25, default)"),
    ]:
        out = tmp_path / f"out{len(args)}{model.stem}"
        result = CliRunner().invoke(
            cli, ["predict", str(model), str(images), "--out", str(out), *args]
        )
        assert result.exit_code == 0 and says in result.output, result.output
