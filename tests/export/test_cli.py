"""The training commands through the console entry point: bad input is one ``Error:`` line
with exit code 2 and leaves nothing behind; a smoke-test run saves; a preview does not
claim the run folder."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from bislim6d.export.checkpoint import save_checkpoint
from bislim6d.export.cli import PREVIEW_FILE
from bislim6d.export.config import load_config
from bislim6d.export.nn.model import PoseNet
from bislim6d.runtime.cli import main

from .cube_dataset import write_cube_dataset

#: A run small enough for a test: 2 steps of 2 images per epoch, one process, one thread.
SMALL = (
    "schedule.epochs=1",
    "schedule.epoch_size=4",
    "schedule.batch_size=2",
    "schedule.workers=0",
    "schedule.threads=1",
    "augment.occluder_p=0",
)


def run_main(*args: object) -> tuple[int, list[str], list[str]]:
    """Exit code, stdout lines and stderr lines of ``bislim6d ARGS``."""
    out, err = io.StringIO(), io.StringIO()
    code = 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main([str(a) for a in args])
        except SystemExit as exc:
            code = exc.code
    return code, out.getvalue().splitlines(), err.getvalue().splitlines()


def assert_one_error_line(
    result: tuple[int, list[str], list[str]], *fragments: str, usage: bool = False
) -> None:
    """Exit code 2 and stderr one ``Error:`` line (after click's usage hint for ``usage``
    errors, those of the command line's syntax) holding every fragment."""
    code, _, err = result
    assert code == 2 and err and err[-1].startswith("Error: "), (code, err)
    assert len(err) == 1 or usage and not [line for line in err[:-1] if "Error" in line], err
    for fragment in fragments:
        assert fragment in err[-1], err[-1]


@pytest.fixture(scope="module")
def cube(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("cube")
    write_cube_dataset(root, 2)
    return root


@pytest.fixture
def config(cube: Path, tmp_path: Path) -> Path:
    path = tmp_path / "cube.yaml"
    path.write_text(
        "name: cube\nnetwork: bislim\nsize: n\ninput_size: [64, 64]\nobj_ids: [1]\n"
        f"data:\n  train: [{{root: {cube}}}]\n"
    )
    return path


@pytest.fixture
def checkpoint(config: Path, tmp_path: Path) -> Path:
    """An untrained checkpoint of the cube config."""
    cfg = load_config(config)
    net = PoseNet(cfg.network_config())
    state = {"config": cfg.to_dict(), "model": net.state_dict(), "ema": net.state_dict()}
    path = tmp_path / "cube.pt"
    save_checkpoint({**state, "epoch": 0}, path)
    return path


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        ("foo: 1\n", ["unknown key 'foo'"]),
        ("schedule: {epochs: 1]]\n", ["not valid YAML", "but got ']' (line 8, column 21)"]),
        ("schedule: {epochs: abc}\n", ["schedule.epochs: expected an integer, got 'abc'"]),
        ("input_size: [100, 128]\n", ["input_size", "multiples of 32"]),
        ("schedule: {lr: .nan}\n", ["schedule.lr: expected a number, got nan"]),
        ("augment: {blur_p: 2}\n", ["augment.blur_p = 2.0", "[0, 1]"]),
        ("class_names: [a, b]\n", ["class_names has 2 names for 1 obj_ids"]),
    ],
    ids=["unknown key", "malformed", "epochs abc", "size", "nan", "probability", "names"],
)
def test_bad_config_files_give_one_line(config, tmp_path, text, fragments) -> None:
    """Each ``text`` is appended to a good config (a repeated key replaces the first)."""
    bad = tmp_path / "bad.yaml"
    bad.write_text(config.read_text() + text)
    result = run_main("train", bad, "--out", tmp_path / "run")
    assert_one_error_line(result, str(bad), *fragments)
    assert not (tmp_path / "run").exists()


def test_a_config_that_is_not_a_mapping_gives_one_line(tmp_path) -> None:
    bad = tmp_path / "list.yaml"
    bad.write_text("- a list\n")
    assert_one_error_line(run_main("train", bad), str(bad), "expected a mapping")


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("schedule.batch_size=0", "schedule.batch_size = 0: must be at least 1"),
        ("schedule.epochs=abc", "schedule.epochs: expected an integer"),
        ("input_size=[64, 60]", "multiples of 32"),
        ("schedule", "expected KEY=VALUE"),
        ("schedule.epochs.x=1", "schedule.epochs: expected an integer"),
        ("network=resnet", "unknown network 'resnet'"),
        ("data.train=[{root: nowhere}]", "no such folder"),
        ("init=missing.onnx", "init:"),
        ("obj_ids=[1, 1]", "distinct positive BOP object ids"),
    ],
)
def test_bad_overrides_give_one_line(config, tmp_path, override, fragment) -> None:
    result = run_main("train", config, "--set", override, "--out", tmp_path / "run")
    assert_one_error_line(result, fragment)
    assert not (tmp_path / "run").exists()


def test_an_existing_run_is_refused_and_resume_needs_one(config, tmp_path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "log.csv").write_text("epoch\n")
    result = run_main("train", config, "--out", run)
    assert_one_error_line(result, "already holds a run", "--resume")
    other = tmp_path / "empty"
    assert_one_error_line(
        run_main("train", config, "--out", other, "--resume"), "nothing to resume"
    )


def test_max_steps_saves_and_a_preview_leaves_the_run_folder_free(config, tmp_path) -> None:
    run = tmp_path / "run"
    overrides = [a for o in SMALL for a in ("--set", o)]
    code, out, _ = run_main("train", config, *overrides, "--out", run, "--preview", 2)
    assert code == 0 and (run / PREVIEW_FILE).is_file(), out
    code, out, err = run_main(
        "train", config, *overrides, "--out", run, "--no-val", "--max-steps", 1
    )
    assert code == 0, err
    assert out[-1] == f"done: {run / 'last.pt'}, {run / 'best.pt'}"
    state = torch.load(run / "last.pt", weights_only=False)
    assert state["config"]["name"] == "cube"
    assert (run / "best.pt").is_file()


def test_a_node_prefix_that_names_nothing_is_one_error_line(checkpoint, tmp_path) -> None:
    calib = tmp_path / "calib"
    calib.mkdir()
    cv2.imwrite(str(calib / "0.png"), np.full((48, 64, 3), 128, np.uint8))
    out = tmp_path / "model.onnx"
    args = ("--out", out, "--int8", "--calib", calib, "--int8-keep-fp32", "/nope/")
    assert_one_error_line(run_main("export", checkpoint, *args), "/nope/")
    assert not out.with_name("model_int8.onnx").exists()
    args = ("--out", tmp_path / "other.onnx", "--int8-keep-fp32", "/neck/")
    assert_one_error_line(run_main("export", checkpoint, *args), "add --int8")


def test_export_checks_its_inputs_before_writing(checkpoint, tmp_path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    out = tmp_path / "model.onnx"
    result = run_main("export", checkpoint, "--out", out, "--int8", "--calib", empty)
    assert_one_error_line(result, str(empty), "no calibration images")
    assert_one_error_line(run_main("export", checkpoint, "--out", out, "--int8"), "--calib")
    assert not out.exists()
    out.write_bytes(b"user data")
    assert_one_error_line(run_main("export", checkpoint, "--out", out), "--force")
    assert out.read_bytes() == b"user data"
    assert_one_error_line(run_main("export", checkpoint, "--out", "/proc/x.onnx"), "/proc/x.onnx")
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a checkpoint")
    assert_one_error_line(run_main("export", garbage), "not a readable checkpoint", "zip")
    garbage.write_bytes(Path(checkpoint).read_bytes()[:-100])  # an interrupted copy
    assert_one_error_line(run_main("export", garbage), "not a readable checkpoint", "truncated")


def test_average_checks_its_output_before_the_work(checkpoint, tmp_path) -> None:
    result = run_main("average", checkpoint, checkpoint, "--out", "/proc/x")
    assert_one_error_line(result, "/proc/x", "cannot write there")
    folder = tmp_path / "folder"
    folder.mkdir()
    result = run_main("average", checkpoint, checkpoint, "--out", folder)
    assert_one_error_line(result, "is a directory", usage=True)
    missing = tmp_path / "missing.pt"
    result = run_main("average", checkpoint, missing, "--out", tmp_path / "mean.pt")
    assert_one_error_line(result, str(missing))
    assert not (tmp_path / "mean.pt").exists()


def test_an_exported_average_names_the_runs_it_averages(checkpoint, tmp_path) -> None:
    from bislim6d.runtime.model import load_model

    mean, model = tmp_path / "mean.pt", tmp_path / "mean.onnx"
    assert run_main("average", checkpoint, checkpoint, "--out", mean)[0] == 0
    assert run_main("export", mean, "--out", model)[0] == 0
    training = load_model(model)[1].training
    assert training["averaged_from"] == ["cube", "cube"]
    assert training["checkpoint"] == "mean.pt"


def test_threshold_sets_and_removes_a_models_run_defaults(tmp_path) -> None:
    import onnx

    from bislim6d.runtime.model import load_model

    from ..runtime.helpers import constant_model, make_spec

    spec = make_spec(2, input_size=(64, 64))
    model = constant_model(tmp_path / "m.onnx", spec, np.zeros((spec.num_predictors, 21)))
    graph = onnx.load(str(model)).graph
    code, out, _ = run_main("threshold", model, "0.45")
    assert code == 0 and out == [f"{model}: conf_threshold 0.45, no limit per class, refine none"]
    assert load_model(model, threads=1)[1].default_conf == 0.45
    assert onnx.load(str(model)).graph == graph
    code, out, _ = run_main("threshold", model, "0.45", "--max-per-class", "1")
    assert code == 0 and out == [f"{model}: conf_threshold 0.45, at most 1 per class, refine none"]
    assert run_main("threshold", model, "0.5")[0] == 0  # the limit stays
    assert load_model(model, threads=1)[1].max_per_class == 1
    assert run_main("threshold", model, "0.45", "--max-per-class", "0")[0] == 0
    assert load_model(model, threads=1)[1].max_per_class is None
    code, out, _ = run_main("threshold", model, "0.45", "--refine", "region")
    assert code == 0 and out[0].endswith("refine region")
    assert run_main("threshold", model, "0.45")[0] == 0  # the refinement stays
    assert load_model(model, threads=1)[1].refine == "region"
    assert run_main("threshold", model, "0.45", "--refine", "none")[0] == 0
    assert load_model(model, threads=1)[1].refine is None
    copy = tmp_path / "copy.onnx"
    assert run_main("threshold", model, "none", "--out", copy)[0] == 0
    assert load_model(copy, threads=1)[1].conf_threshold is None
    assert load_model(model, threads=1)[1].conf_threshold == 0.45  # --out leaves MODEL be
    assert_one_error_line(run_main("threshold", model, "0.3", "--out", copy), "--force")
    assert_one_error_line(run_main("threshold", model, "1.5"), "from 0 to 1", usage=True)
    text = tmp_path / "notes.onnx"
    text.write_text("not a model")
    assert_one_error_line(run_main("threshold", text, "0.3"), "notes.onnx", "not a readable")
