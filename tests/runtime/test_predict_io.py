"""predict, eval, show and labels on bad or unusual inputs and outputs (issue 17, 3-4)."""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest

from bislim6d.runtime import evaluation, results
from bislim6d.runtime.outputs import OutputExistsError
from bislim6d.runtime.results import OutputWriteError

from .bop_fixture import write_bop_dataset
from .test_cli import K, R, T, make_spec, one_object_model, run
from .test_image_header import png_claiming

IMAGE = np.random.default_rng(0).integers(0, 255, (240, 320, 3), np.uint8)


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return one_object_model(tmp_path_factory.mktemp("model") / "model.onnx")


def images(folder, *names):
    for name in names:
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(path), IMAGE)
    return folder


def csv_rows(out):
    return (out / "results_bop.csv").read_text().splitlines()[1:]


def no_temporary_files(folder):
    return not [p for p in folder.rglob("*") if ".partial" in p.name]


# ---------------------------------------------------------------- bad inputs


def test_header_bombs_and_broken_files_fail_alone(model, tmp_path):
    source = images(tmp_path / "in", "a.png", "z.png")
    (source / "bomb30k.png").write_bytes(png_claiming(30000, 30000))
    (source / "bomb40k.png").write_bytes(png_claiming(40000, 40000))
    (source / "cut.jpg").write_bytes(cv2.imencode(".jpg", IMAGE)[1].tobytes()[:300])
    (source / "README.txt").write_text("about these images")
    result = run("predict", model, source, "--out", tmp_path / "out")
    assert result.exit_code == 1, result.output
    assert "2 images, 2 detections, 3 failed, 1 skipped" in result.output
    assert result.output.count("over the limit of 50 MP") == 2
    assert "README.txt: not an image" in result.output
    assert len(csv_rows(tmp_path / "out")) == 2  # both good images, before and after
    result = run("predict", model, source / "a.png", "--out", tmp_path / "o2", "--max-pixels", 1000)
    assert result.exit_code == 1 and "over the limit of 0.001 MP" in result.output


def test_non_image_files_alone_do_not_fail_the_run(model, tmp_path):
    source = images(tmp_path / "in", "a.png")
    (source / "README.txt").write_text("x")
    result = run("predict", model, source, "--out", tmp_path / "out")
    assert result.exit_code == 0, result.output
    assert "1 image, 1 detection, 0 failed, 1 skipped" in result.output
    assert "Skipped (1):\n  " in result.output


def test_camera_option_wins_over_scene_camera(model, tmp_path):
    scene_K = K * [[2.0], [2.0], [1.0]]  # another camera, in scene_camera.json
    root = write_bop_dataset(tmp_path / "bop", make_spec(2), [(IMAGE, scene_K, [])])
    camera = tmp_path / "camera.json"
    camera.write_text(json.dumps({"K": K.tolist()}))
    rgb = root / "test" / "000001" / "rgb"
    for out, extra, expected in (("scene", [], scene_K), ("given", ["--camera", camera], K)):
        result = run("predict", model, rgb, "--out", tmp_path / out, *extra)
        assert result.exit_code == 0, result.output
        document = json.loads((tmp_path / out / "json" / "000000.png.json").read_text())
        np.testing.assert_allclose(document["camera_K"], expected)


# ---------------------------------------------------------------- names and ids


def test_same_stems_and_sub_folders_keep_their_own_outputs(model, tmp_path):
    source = images(tmp_path / "in", "a.png", "a.jpg", "a.tif", "a.gif.png", "sub/a.png")
    (source / "a.gif").write_bytes((source / "a.png").read_bytes())  # a PNG named .gif
    result = run("predict", model, source, "--out", tmp_path / "out", "--recursive")
    assert result.exit_code == 0, result.output
    out = tmp_path / "out"
    jsons = sorted(str(p.relative_to(out / "json")) for p in (out / "json").rglob("*.json"))
    assert jsons == [
        "a.gif.json", "a.gif.png.json", "a.jpg.json", "a.png.json", "a.tif.json", "sub/a.png.json"
    ]  # fmt: skip
    for name in ("a.png", "a.jpg", "a.tif", "a.gif.png", "a.gif~2.png", "sub/a.png"):
        assert cv2.imread(str(out / name)).shape == (240, 320, 3), name
    assert json.loads((out / "json" / "sub" / "a.png.json").read_text())["image"] == "sub/a.png"


def test_recursive_folders_with_the_same_image_names_get_unique_ids(model, tmp_path):
    source = images(tmp_path / "in", "left/000003.png", "right/000003.png")
    out = tmp_path / "out"
    assert run("predict", model, source, "--out", out, "-r").exit_code == 0
    ids = [tuple(row.split(",")[:2]) for row in csv_rows(out)]
    assert sorted(ids) == [("0", "3"), ("1", "3")]


def test_long_file_names(model, tmp_path):
    source = images(tmp_path / "in", "x" * 246 + ".png", "y" * 251 + ".png")
    result = run("predict", model, source, "--out", tmp_path / "out")
    assert result.exit_code == 0, result.output
    jsons = list((tmp_path / "out" / "json").iterdir())
    assert len(jsons) == 2 and all(len(p.name) <= 255 for p in jsons)
    assert no_temporary_files(tmp_path / "out")


# ---------------------------------------------------------------- the output folder


def test_out_may_not_overwrite_or_mix_with_the_source(model, tmp_path):
    source = images(tmp_path / "in", "a.png", "sub/b.png")
    before = (source / "a.png").read_bytes()
    cases = [
        (source, ["--exist-ok"], "is the input folder"),
        (tmp_path, ["--exist-ok"], "contains the input folder"),
        (source / "sub", ["--exist-ok"], "is inside the input folder"),
        (source / "new", ["--recursive"], "is inside the input folder"),
    ]
    for out, extra, message in cases:
        result = run("predict", model, source, "--out", out, *extra)
        assert isinstance(result.exception, OutputExistsError), result.output
        assert message in str(result.exception)
    assert (source / "a.png").read_bytes() == before and not (source / "new").exists()
    result = run("predict", model, source / "a.png", "--out", source, "--exist-ok")
    assert "is the input folder" in str(result.exception)
    assert run("predict", model, source, "--out", source / "new").exit_code == 0


def test_exist_ok_removes_the_stale_results_of_an_earlier_run(model, tmp_path):
    out = tmp_path / "out"
    assert run("predict", model, images(tmp_path / "one", "old.png"), "--out", out).exit_code == 0
    result = run("predict", model, images(tmp_path / "two", "new.png"), "--out", out, "--exist-ok")
    assert result.exit_code == 0, result.output
    assert "removed 2 result files of an earlier run" in result.output
    assert [p.name for p in (out / "json").iterdir()] == ["new.png.json"]
    assert (out / "old.png").is_file()  # annotated images of the earlier run are kept
    assert len(csv_rows(out)) == 1


# ---------------------------------------------------------------- write failures


def _unwritable_folder(tmp_path):
    """A folder this process cannot write: read-only by mode, or /proc/self when the
    mode does not stop this user (root)."""
    folder = tmp_path / "read-only"
    folder.mkdir()
    folder.chmod(0o555)
    if not os.access(folder, os.W_OK):
        return folder
    return "/proc/self"


def test_write_failures_are_one_error_before_any_work(model, tmp_path):
    source = images(tmp_path / "in", "a.png")
    regular = tmp_path / "file"
    regular.write_text("x")
    for out in (regular / "sub", "/proc/bislim6d-test", _unwritable_folder(tmp_path)):
        result = run("predict", model, source, "--out", out, "--exist-ok")
        assert isinstance(result.exception, OutputWriteError), (out, result.output)
        assert "cannot " in str(result.exception) and "\n" not in str(result.exception)
    code = "from bislim6d.runtime.cli import main; main()"
    args = ["predict", str(model), str(source), "--out", str(regular / "sub")]
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stdout == ""
    expected = f"Error: {regular}/sub: cannot create this folder (Not a directory)"
    assert proc.stderr.strip().splitlines() == [expected]


def test_disk_full_mid_run_keeps_the_finished_images(model, tmp_path, monkeypatch):
    source = images(tmp_path / "in", "1.png", "2.png", "3.png")
    replace = os.replace

    def full_after_first_image(src, dst):
        if str(dst).endswith("2.png"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        replace(src, dst)

    monkeypatch.setattr(results.os, "replace", full_after_first_image)
    out = tmp_path / "out"
    result = run("predict", model, source, "--out", out)
    assert isinstance(result.exception, OutputWriteError)
    assert "2.png: cannot write (No space left on device)" in str(result.exception)
    assert [row.split(",")[1] for row in csv_rows(out)] == ["1"]
    assert no_temporary_files(out)


# ---------------------------------------------------------------- eval, show, labels


@pytest.fixture
def bop(tmp_path):
    """A BOP dataset of two frames with the model's object; the second image is broken."""
    root = write_bop_dataset(
        tmp_path / "bop", make_spec(2), [(IMAGE, K, [(1, R, T)]), (IMAGE, K, [(1, R, T)])]
    )
    (root / "test" / "000001" / "rgb" / "000001.png").write_bytes(png_claiming(40000, 40000))
    return root


def test_eval_json_path_is_checked_before_evaluating(model, bop, tmp_path, monkeypatch):
    def never(*args, **kwargs):
        raise AssertionError("evaluated before checking --json")

    monkeypatch.setattr(evaluation, "evaluate", never)
    for path in ("/proc/bislim6d/report.json", tmp_path):
        result = run("eval", model, bop, "--json", path)
        assert isinstance(result.exception, OutputWriteError), result.output


def test_eval_json_to_stdout_is_json_alone(model, bop):
    result = run("eval", model, bop, "--json", "-")
    assert result.exit_code == 1  # the broken image is listed and scored as missed
    report = json.loads(result.stdout)
    assert report["mean"]["recall"] == 0.5
    assert "over the limit" in result.stderr and "recall" in result.stderr


def test_show_and_labels_go_on_past_unreadable_images(bop, tmp_path):
    result = run("show", bop, "--out", tmp_path / "show")
    assert result.exit_code == 1 and "000001.png: " in result.output
    assert "1 image drawn" in result.output
    assert [p.name for p in (tmp_path / "show").iterdir()] == ["000001_000000.jpg"]
    result = run("labels", bop, tmp_path / "labels")
    assert result.exit_code == 1 and "over the limit" in result.output
    assert "1 label for 1 image written" in result.output
    assert (tmp_path / "labels" / "000001" / "000000.txt").is_file()
    assert not (tmp_path / "labels" / "000001" / "000001.txt").exists()
    for command in (["labels", bop, bop], ["show", bop, "--out", bop.parent, "--exist-ok"]):
        result = run(*command)
        assert isinstance(result.exception, OutputExistsError), result.output


def test_verbose_lines_and_no_progress_bar_when_not_a_terminal(model, tmp_path):
    source = images(tmp_path / "in", "a.png", "b.png")
    result = run("predict", model, source, "--out", tmp_path / "out", "--verbose")
    assert result.exit_code == 0
    assert "\r" not in result.output and "it/s" not in result.output
    assert sum(" mm  rot [" in line for line in result.stdout.splitlines()) == 2
