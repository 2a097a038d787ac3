"""The commands on real files through click's CliRunner (and main() for the error line)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from bislim6d.runtime.cli import cli
from bislim6d.runtime.errors import OptionError
from bislim6d.runtime.keypoints import project
from bislim6d.runtime.letterbox import Letterbox

from .bop_fixture import write_bop_dataset
from .helpers import constant_model, encode_objects, make_spec
from .test_direct import K as DIRECT_K
from .test_direct import scene as direct_scene

K = np.array([[500.0, 0, 160.0], [0, 500.0, 120.0], [0, 0, 1]])
R = np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]])
T = np.array([10.0, -5.0, 900.0])


def one_object_model(path, camera=K, image_size=(240, 320)):
    spec = make_spec(2, input_size=(256, 320), camera=camera)
    keypoints = Letterbox.fit(image_size, spec.input_size).to_input(
        project(spec.keypoints_3d[1], R, T, K)
    )
    return constant_model(path, spec, encode_objects(spec, [(1, keypoints)]))


@pytest.fixture
def model(tmp_path):
    return one_object_model(tmp_path / "model.onnx")


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def test_folder_with_bad_files_processes_the_good_ones(model, tmp_path):
    images = tmp_path / "images"
    images.mkdir()
    rng = np.random.default_rng(0)
    colour = rng.integers(0, 255, (240, 320, 3), np.uint8)
    cv2.imwrite(str(images / "colour.jpg"), colour)
    cv2.imwrite(str(images / "grey.png"), colour[..., 0])
    cv2.imwrite(str(images / "rgba.png"), np.dstack([colour, np.full((240, 320), 200, np.uint8)]))
    cv2.imwrite(str(images / "deep.png"), colour[..., 0].astype(np.uint16) * 257)
    (images / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    (images / "notes.txt").write_text("not an image")
    (images / ".hidden.png").write_bytes(b"ignored")
    out = tmp_path / "out"
    result = run("predict", model, images, "--out", out)
    assert result.exit_code == 1
    assert "4 images, 4 detections, 1 failed, 1 skipped" in result.output
    assert "broken.png: not a readable image" in result.output
    assert "notes.txt: not an image" in result.output
    for name in ("colour.jpg", "grey.png", "rgba.png", "deep.png"):
        document = json.loads((out / "json" / f"{name}.json").read_text())
        (det,) = document["detections"]
        assert det["pose_ok"] and np.allclose(det["t"], T, atol=1)
    assert (out / "grey.png").is_file() and (out / "colour.jpg").is_file()
    assert len((out / "results_bop.csv").read_text().splitlines()) == 5


def test_default_output_folders_do_not_overwrite(model, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    image = tmp_path / "000123.png"
    cv2.imwrite(str(image), np.zeros((240, 320, 3), np.uint8))
    for expected in ("exp", "exp2"):
        result = run("predict", model, image)
        assert result.exit_code == 0, result.output
        assert f"runs/predict/{expected}" in result.output
    csv = (tmp_path / "runs/predict/exp2/results_bop.csv").read_text().splitlines()
    assert csv[1].startswith("0,123,11,")  # not BOP layout: scene 0, image id from the name
    result = run("predict", model, image, "--out", tmp_path / "runs/predict/exp")
    assert result.exit_code != 0 and "not empty" in str(result.exception)
    result = run("predict", model, image, "--out", tmp_path / "runs/predict/exp", "--exist-ok")
    assert result.exit_code == 0


def test_glob_source(model, tmp_path):
    for name in ("a.png", "b.png", "c.jpg"):
        cv2.imwrite(str(tmp_path / name), np.zeros((240, 320, 3), np.uint8))
    result = run("predict", model, tmp_path / "*.png", "--out", tmp_path / "out")
    assert result.exit_code == 0 and "2 images, 2 detections" in result.output


def test_video_source(model, tmp_path):
    video = tmp_path / "clip.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 10, (320, 240))
    for i in range(5):
        writer.write(np.full((240, 320, 3), 40 * i, np.uint8))
    writer.release()
    result = run("predict", model, video, "--out", tmp_path / "out")
    assert result.exit_code == 0, result.output
    assert "5 images, 5 detections" in result.output
    assert (tmp_path / "out" / "clip.mp4").stat().st_size > 0
    rows = (tmp_path / "out" / "results_bop.csv").read_text().splitlines()[1:]
    assert [int(r.split(",")[1]) for r in rows] == [0, 1, 2, 3, 4]


@pytest.mark.parametrize(
    ("make_source", "message"),
    [
        (lambda p: p / "empty", "folder has no files"),
        (lambda p: p / "missing.png", "no such file or folder"),
        (lambda p: p / "*.nothing", "no files match"),
    ],
)
def test_bad_sources_give_one_line(model, tmp_path, make_source, message):
    (tmp_path / "empty").mkdir()
    result = run("predict", model, make_source(tmp_path))
    assert result.exit_code != 0
    assert message in str(result.exception)


def test_missing_camera_is_reported_before_any_work(tmp_path):
    model = one_object_model(tmp_path / "nocam.onnx", camera=None)
    image = tmp_path / "x.png"
    cv2.imwrite(str(image), np.zeros((240, 320, 3), np.uint8))
    result = run("predict", model, image, "--out", tmp_path / "out")
    assert result.exit_code != 0 and "no camera intrinsics" in str(result.exception)
    assert not (tmp_path / "out").exists()
    camera = tmp_path / "camera.json"
    camera.write_text(json.dumps({"fx": 500, "fy": 500, "cx": 160, "cy": 120}))
    result = run("predict", model, image, "--out", tmp_path / "out", "--camera", camera)
    assert result.exit_code == 0, result.output


def test_errors_are_one_line_through_main(tmp_path, model):
    """The console entry point turns bad input into 'Error: ...' and exit code 2, with
    nothing of FFmpeg's own logging before it for a damaged video."""
    fake = tmp_path / "fake.onnx"
    fake.write_text("nope")
    video = tmp_path / "damaged.mp4"
    video.write_bytes(b"not a video")
    env = {k: v for k, v in os.environ.items() if k != "OPENCV_FFMPEG_LOGLEVEL"}
    for args in (
        ["predict", str(tmp_path / "missing.onnx"), "."],
        ["info", str(fake)],
        ["predict", str(model), str(video), "--out", str(tmp_path / "out")],
    ):
        code = "from bislim6d.runtime.cli import main; main()"
        command = [sys.executable, "-c", code, *args]
        proc = subprocess.run(command, capture_output=True, text=True, env=env)
        assert proc.returncode == 2
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("Error: "), proc.stderr


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full on this system")
def test_a_full_standard_output_is_one_error_line(model):
    code = "from bislim6d.runtime.cli import main; main()"
    with open("/dev/full", "w") as full:
        proc = subprocess.run(
            [sys.executable, "-c", code, "info", str(model)],
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
        )
    assert proc.returncode == 2
    assert proc.stderr.strip() == "Error: No space left on device"


def test_info(model):
    result = run("info", model)
    assert result.exit_code == 0
    assert "opset: 17" in result.output and "thing1 (obj 11" in result.output
    described = json.loads(run("info", model, "--json").output)
    assert described["input_size"] == [256, 320] and described["classes"][1]["obj_id"] == 11


def test_benchmark_pipeline_and_postprocess(model, tmp_path):
    result = run("benchmark", model, "--runs", 3, "--warmup", 1, "--json")
    assert result.exit_code == 0, result.output
    stats = json.loads(result.output)
    assert set(stats["stages_ms"]) == {"preprocess", "inference", "postprocess", "pnp", "total"}
    assert stats["fps"] > 0 and stats["runs"] == 3
    result = run("benchmark", "--postprocess-only", "--runs", 20, "--objects", 10, "--json")
    stats = json.loads(result.output)
    assert stats["settings"]["mean_detections"] == 10.0
    assert stats["settings"]["predictors"] == 52 * 52 + 26 * 26 + 13 * 13
    assert "median" in run("benchmark", "--postprocess-only", "--runs", 5).output
    assert run("benchmark").exit_code != 0  # MODEL needed for the full pipeline


def test_labels_and_show_on_a_bop_dataset(tmp_path):
    spec = make_spec(2)
    image = np.zeros((240, 320, 3), np.uint8)
    root = write_bop_dataset(
        tmp_path / "bop", spec, [(image, K, [(0, R, T), (1, R, T + [60, 0, 0])])]
    )
    masks = root / "test" / "000001" / "mask_visib"
    masks.mkdir()
    cv2.imwrite(str(masks / "000000_000000.png"), np.full((240, 320), 255, np.uint8))
    result = run("labels", root, tmp_path / "labels")
    assert result.exit_code == 0, result.output
    lines = (tmp_path / "labels" / "000001" / "000000.txt").read_text().splitlines()
    assert [line.split()[0] for line in lines] == ["0", "1"] and len(lines[0].split()) == 21
    assert (tmp_path / "labels" / "classes.txt").read_text().split() == ["10", "11"]
    result = run("show", root, "--out", tmp_path / "show")
    assert result.exit_code == 0, result.output
    drawn = cv2.imread(str(tmp_path / "show" / "000001_000000.jpg"))
    assert drawn.shape == (240, 320, 3) and drawn.mean() > 10  # mask overlay and boxes drawn


def test_labels_exist_ok_removes_an_earlier_runs_label_files_only(tmp_path):
    spec = make_spec(2)
    image = np.zeros((240, 320, 3), np.uint8)
    root = write_bop_dataset(tmp_path / "bop", spec, [(image, K, [(0, R, T)])])
    out = tmp_path / "labels"
    (out / "000007").mkdir(parents=True)
    stale = out / "000007" / "000003.txt"  # a frame of another dataset's earlier run
    stale.write_text("0 0.5 0.5\n")
    notes = out / "notes.txt"
    notes.write_text("mine")
    assert run("labels", root, out).exit_code != 0  # not empty, no --exist-ok
    result = run("labels", root, out, "--exist-ok")
    assert result.exit_code == 0, result.output
    assert "removed 1 label file of an earlier run" in result.output
    assert not stale.exists() and notes.read_text() == "mine"
    assert (out / "000001" / "000000.txt").is_file()


def test_pose_modes_on_the_command_line(tmp_path):
    spec, raw, _, R_true, t_true = direct_scene(2)
    spec.camera_matrix = DIRECT_K
    model = constant_model(tmp_path / "direct.onnx", spec, raw)
    image = tmp_path / "frame.png"
    cv2.imwrite(str(image), np.zeros((480, 640, 3), np.uint8))
    for pose in ("pnp", "direct", "fused"):
        out = tmp_path / pose
        result = run("predict", model, image, "--out", out, "--pose", pose, "--no-save-images")
        assert result.exit_code == 0, result.output
        (detection,) = json.loads((out / "json" / "frame.png.json").read_text())["detections"]
        np.testing.assert_allclose(detection["t"], t_true, atol=0.5)
    assert json.loads(run("info", model, "--json").output)["format"] == 2
    result = run("predict", one_object_model(tmp_path / "v1.onnx"), image, "--pose", "direct")
    assert isinstance(result.exception, OptionError)  # main() prints it as one "Error:" line
    assert "needs a model with direct pose channels" in str(result.exception)
