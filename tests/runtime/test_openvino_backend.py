"""The OpenVINO backend: a clear error without the package; with it, the same model
metadata and the same detections as onnxruntime."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bislim6d.runtime.bop import read_scene
from bislim6d.runtime.errors import ModelFormatError, OptionError
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.image import read_image
from bislim6d.runtime.model import load_model

from .helpers import constant_model, make_spec

REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "models" / "bislim6d_lmo_lite0_dev100.onnx"
EXAMPLES = REPO / "examples" / "lmo_synth" / "test" / "000000"


@pytest.fixture
def model(tmp_path) -> Path:
    spec = make_spec(2, input_size=(64, 96))
    raw = np.zeros((spec.num_predictors, spec.num_channels), np.float32)
    raw[:, 18] = -12
    return constant_model(tmp_path / "m.onnx", spec, raw)


def test_an_unknown_backend_is_refused(model) -> None:
    with pytest.raises(OptionError, match="unknown backend 'tensorrt'"):
        PoseEstimator(model, backend="tensorrt")


def test_without_openvino_the_backend_says_how_to_install_it(model, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "openvino", None)  # import openvino -> ImportError
    with pytest.raises(OptionError, match=r'pip install "bislim6d\[openvino\]"'):
        PoseEstimator(model, backend="openvino")


def test_without_openvino_predict_ends_with_one_error_line(model, tmp_path) -> None:
    code = (
        "import sys; sys.modules['openvino'] = None; from bislim6d.runtime.cli import main; main()"
    )
    args = ["predict", str(model), str(EXAMPLES / "rgb"), "--out", str(tmp_path / "out")]
    proc = subprocess.run(
        [sys.executable, "-c", code, *args, "--backend", "openvino"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        'Error: the openvino backend needs OpenVINO: pip install "bislim6d[openvino]"'
    ]
    assert not (tmp_path / "out").exists()


def test_openvino_reads_the_same_metadata(model) -> None:
    pytest.importorskip("openvino")
    _, by_onnxruntime = load_model(model)
    session, by_openvino = load_model(model, threads=1, backend="openvino")
    assert by_openvino.to_metadata() == by_onnxruntime.to_metadata()
    assert session.threads == 1


def test_an_unknown_precision_is_refused(model) -> None:
    pytest.importorskip("openvino")
    with pytest.raises(OptionError, match="unknown OpenVINO precision 'f8'"):
        PoseEstimator(model, backend="openvino", precision="f8")


def test_auto_precision_is_the_one_openvino_runs(model) -> None:
    pytest.importorskip("openvino")
    session, _ = load_model(model, threads=1, backend="openvino")  # precision "auto"
    assert session.precision in ("f32", "bf16")
    assert load_model(model, threads=1, backend="openvino", precision="f32")[0].precision == "f32"


def test_both_backends_decode_the_same_detections_on_the_example_frames() -> None:
    pytest.importorskip("openvino")
    estimators = [
        PoseEstimator(SHIPPED, threads=2, backend=backend, precision="f32", refine="none")
        for backend in ("onnxruntime", "openvino")
    ]
    frames = read_scene(EXAMPLES)
    found = 0
    for frame in frames:
        image = read_image(frame.rgb_path)
        ours, theirs = (estimator(image, camera=frame.K) for estimator in estimators)
        assert [d.obj_id for d in ours] == [d.obj_id for d in theirs]
        for a, b in zip(ours, theirs, strict=True):
            assert abs(a.score - b.score) < 1e-3
            assert np.abs(a.keypoints - b.keypoints).max() < 0.05  # px
            assert np.abs(a.t - b.t).max() < 0.5  # mm
        found += len(ours)
    assert found >= len(frames), "the example frames hold objects the model finds"


def test_a_file_openvino_cannot_read_is_one_clear_error(tmp_path) -> None:
    pytest.importorskip("openvino")
    fake = tmp_path / "fake.onnx"
    fake.write_text("not a model")
    with pytest.raises(ModelFormatError, match="OpenVINO cannot load this model") as info:
        PoseEstimator(fake, backend="openvino")
    assert str(fake) in str(info.value) and "\n" not in str(info.value)
