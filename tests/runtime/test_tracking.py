"""Region refinement and tracking through the commands: ``bislim6d contours`` builds the
sidecar from a BOP mesh, ``--refine region`` uses it, ``--track`` follows a box that moves
away from where a constant model keeps detecting it."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest
from click.testing import CliRunner

from bislim6d.runtime.cli import cli
from bislim6d.runtime.errors import Bislim6dWarning, ModelFormatError, OptionError
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.image import read_image
from bislim6d.runtime.ply import write_ply
from bislim6d.runtime.tracking import Tracker

from .bop_fixture import write_bop_dataset
from .helpers import box_mesh, box_scene, encoded_model, make_spec, rotation

K = np.array([[572.4, 0.0, 325.3], [0.0, 573.6, 242.0], [0.0, 0.0, 1.0]])
SHAPE = (480, 640)
FRAMES = 6
STEP_MM = 8.0  # the box moves this far along x per frame


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    """A BOP scene of a moving box (make_spec's class 0), its mesh, and a constant model
    that detects the box where it is in frame 0, with the contour sidecar beside it."""
    root = tmp_path_factory.mktemp("sequence")
    spec = make_spec(1, input_size=(480, 640), camera=K)
    size = np.ptp(spec.keypoints_3d[0][1:], axis=0)
    rng = np.random.default_rng(0)
    R = rotation(rng)
    poses = [(R, np.array([-40.0 + STEP_MM * i, 10.0, 700.0])) for i in range(FRAMES)]
    frames = [(box_scene(rng, box_mesh(size), R, t, K, SHAPE), K, [(0, R, t)]) for R, t in poses]
    bop = write_bop_dataset(root / "bop", spec, frames)
    write_ply(bop / "models" / "obj_000010.ply", box_mesh(size))
    model = encoded_model(root / "model.onnx", spec, K, SHAPE, [(0, *poses[0])])
    result = CliRunner().invoke(
        cli, ["contours", str(model), str(bop / "models"), "--views", "300"]
    )
    assert result.exit_code == 0, result.output
    assert (root / "model.contours.npz").is_file()
    return root, model, poses


def _error_line(*args) -> str:
    """The one error line of a command run through the console entry point (exit code 2)."""
    code = "from bislim6d.runtime.cli import main; main()"
    command = [sys.executable, "-c", code, *map(str, args)]
    proc = subprocess.run(command, capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    return line


def _eval(model, bop, *options) -> dict:
    args = ["eval", str(model), str(bop), "--json", "-", *options]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)["mean"]


def test_refine_steps_sets_the_region_refinement_of_the_commands(sequence):
    root, model, _ = sequence
    one_step = _eval(model, root / "bop", "--refine", "region", "--refine-steps", "1")
    default = _eval(model, root / "bop", "--refine", "region")
    assert one_step != default  # the constant detection drifts: one step recovers less
    assert one_step["add_s_01d"] <= default["add_s_01d"]
    error = _error_line("eval", model, root / "bop", "--refine-steps", "2")
    assert error.startswith("Error: refine_steps (--refine-steps) sets the steps of region")
    assert "asks for 'none': ask for region too" in error  # a refinement not asked for


@pytest.fixture
def asks_for_region(sequence, tmp_path):
    """The sequence's constant model with ``refine: region`` in its metadata, alone (no
    sidecar yet) in its own folder."""
    _, _, poses = sequence
    spec = make_spec(1, input_size=(480, 640), camera=K)
    spec.refine = "region"
    return encoded_model(tmp_path / "asks.onnx", spec, K, SHAPE, [(0, *poses[0])])


def test_a_model_that_asks_for_region_refinement_refines_by_default(sequence, asks_for_region):
    root, model, _ = sequence
    sidecar = asks_for_region.with_suffix(".contours.npz")
    sidecar.write_bytes(model.with_suffix(".contours.npz").read_bytes())
    assert PoseEstimator(asks_for_region).refine == "region"
    # the constant detection drifts 8 mm a frame: refined by default, as --refine region
    assert _eval(asks_for_region, root / "bop") == _eval(model, root / "bop", "--refine", "region")
    assert _eval(asks_for_region, root / "bop", "--refine", "none") == _eval(model, root / "bop")
    rgb = root / "bop" / "test" / "000001" / "rgb"
    for run, (args, says) in enumerate([
        ([], "(conf 0.25, default; refine region, the model's)"),
        (["--refine-steps", "2"], "(conf 0.25, default; refine region, the model's)"),
        (["--refine", "none"], "(conf 0.25, default); "),
    ]):  # fmt: skip
        out = sidecar.parent / f"out{run}"
        command = ["predict", str(asks_for_region), str(rgb), "--out", str(out), *args]
        result = CliRunner().invoke(cli, command)
        assert result.exit_code == 0 and says in result.output, result.output
    described = json.loads(CliRunner().invoke(cli, ["info", str(asks_for_region), "--json"]).output)
    assert described["refine"] == "region"


def test_without_its_sidecar_a_model_that_asks_for_refinement_runs_unrefined(
    sequence, asks_for_region, tmp_path
):
    """The model's refinement is a recommendation: without the sidecar the run goes on
    unrefined with one warning naming it (one ``Warning:`` line from the console);
    --refine none says so and silences it; --refine region asked for still fails."""
    with pytest.warns(Bislim6dWarning, match="asks.contours.npz.*--refine none"):
        estimator = PoseEstimator(asks_for_region)
    assert estimator.refine == "none" and estimator.region_refiner is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert PoseEstimator(asks_for_region, refine="none").region_refiner is None
    with pytest.raises(ModelFormatError, match="asks.contours.npz: no contour models"):
        PoseEstimator(asks_for_region, refine="region")
    image = sequence[0] / "bop" / "test" / "000001" / "rgb" / "000000.png"
    code = "from bislim6d.runtime.cli import main; main()"
    command = [sys.executable, "-c", code, "predict", str(asks_for_region), str(image),
               "--out", str(tmp_path / "p"), "--no-save-images"]  # fmt: skip
    proc = subprocess.run(command, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    warned = [line for line in proc.stderr.splitlines() if line.startswith("Warning:")]
    assert len(warned) == 1 and "asks.contours.npz" in warned[0], proc.stderr
    assert "1 image, 1 detection" in proc.stdout and "refine" not in proc.stdout


def test_refine_steps_without_a_region_refinement_are_refused(sequence):
    _, model, _ = sequence  # its metadata asks for no refinement
    with pytest.raises(OptionError, match="region refinement; the metadata of .* asks for 'none'"):
        PoseEstimator(model, refine_steps=2)


def test_tracking_follows_what_the_detections_lose(sequence):
    root, model, poses = sequence
    plain = _eval(model, root / "bop")
    tracked = _eval(model, root / "bop", "--track", "--detect-every", str(FRAMES))
    # the constant detection is 8 mm further off each frame: beyond 0.1 d (15.5 mm) from
    # frame 2 on; tracking refines each frame from the last and stays close
    assert plain["add_s_01d"] <= 2 / FRAMES
    assert tracked["add_s_01d"] == 1.0


def test_a_track_that_fits_better_outlives_a_stale_detection(sequence):
    """Detecting every other frame, the constant model's pose is 16 and 32 mm off on the
    detection frames 2 and 4: the followed track fits the image better there and is kept,
    so every frame stays within 0.1 d."""
    root, model, _ = sequence
    tracked = _eval(model, root / "bop", "--track", "--detect-every", "2")
    assert tracked["add_s_01d"] == 1.0


def test_the_tracker_runs_the_network_every_n_frames_and_keeps_the_track_id(sequence):
    root, model, poses = sequence
    tracker = Tracker(PoseEstimator(model, refine="region"), detect_every=3)
    images = sorted((root / "bop" / "test" / "000001" / "rgb").glob("*.png"))
    detected, ids = [], []
    for path in images:
        (detection,) = tracker(read_image(path))
        detected.append(tracker.last_detected)
        ids.append(detection.track_id)
        assert "refine" in tracker.last_timings
    assert detected == [True, False, False, True, False, False]
    assert ids == [0] * FRAMES


def test_predict_track_writes_track_ids(sequence, tmp_path):
    root, model, _ = sequence
    rgb = root / "bop" / "test" / "000001" / "rgb"
    args = ["predict", str(model), str(rgb), "--out", str(tmp_path / "p"), "--track"]
    result = CliRunner().invoke(cli, [*args, "--detect-every", "2", "--no-save-images"])
    assert result.exit_code == 0, result.output
    documents = sorted((tmp_path / "p" / "json").glob("*.json"))
    assert len(documents) == FRAMES
    for document in documents:
        (detection,) = json.loads(document.read_text())["detections"]
        assert detection["track_id"] == 0


def test_without_tracking_detections_have_no_track_id(sequence, tmp_path):
    root, model, _ = sequence
    image = root / "bop" / "test" / "000001" / "rgb" / "000000.png"
    args = ["predict", str(model), str(image), "--out", str(tmp_path / "p"), "--no-save-images"]
    assert CliRunner().invoke(cli, args).exit_code == 0
    (document,) = (tmp_path / "p" / "json").glob("*.json")
    (detection,) = json.loads(document.read_text())["detections"]
    assert "track_id" not in detection


def test_info_describes_the_sidecar(sequence, tmp_path):
    _, model, _ = sequence
    described = json.loads(CliRunner().invoke(cli, ["info", str(model), "--json"]).output)
    assert described["contours"] == "model.contours.npz (1 object, 300 views x 100 points)"
    alone = tmp_path / "alone.onnx"
    alone.write_bytes(model.read_bytes())
    described = json.loads(CliRunner().invoke(cli, ["info", str(alone), "--json"]).output)
    assert described["contours"].startswith("none (--refine region needs alone.contours.npz")


def test_region_refinement_needs_the_sidecar(sequence, tmp_path):
    _, model, _ = sequence
    alone = tmp_path / "alone.onnx"
    alone.write_bytes(model.read_bytes())
    with pytest.raises(ModelFormatError, match="alone.contours.npz: no contour models"):
        PoseEstimator(alone, refine="region")
    image = sequence[0] / "bop" / "test" / "000001" / "rgb" / "000000.png"
    error = _error_line("predict", alone, image, "--out", tmp_path / "p", "--refine", "region")
    assert "alone.contours.npz: no contour models" in error and "bislim6d contours" in error


@pytest.mark.parametrize("refine", [True, "region-based", 1])
def test_unknown_refinements_are_refused(sequence, refine):
    with pytest.raises(OptionError, match="unknown refinement"):
        PoseEstimator(sequence[1], refine=refine)


def test_tracking_needs_region_refinement(sequence):
    with pytest.raises(OptionError, match='refine="region"'):
        Tracker(PoseEstimator(sequence[1]))
    args = ["predict", str(sequence[1]), "x.png", "--track", "--refine", "lm"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 2
    assert "--track follows objects by --refine region" in result.output


def test_contours_refuses_meshes_of_another_size(sequence, tmp_path):
    root, model, _ = sequence
    models = tmp_path / "models"
    models.mkdir()
    info = json.loads((root / "bop" / "models" / "models_info.json").read_text())
    info["10"]["diameter"] *= 2
    (models / "models_info.json").write_text(json.dumps(info))
    write_ply(models / "obj_000010.ply", box_mesh((160.0, 200.0, 180.0)))
    sidecar = root / "model.contours.npz"
    before = sidecar.read_bytes()
    assert "not the meshes it was trained on" in _error_line("contours", model, models)
    assert sidecar.read_bytes() == before


def test_contours_wants_a_models_folder(sequence, tmp_path):
    root, model, _ = sequence
    mesh = root / "bop" / "models" / "obj_000010.ply"
    for wrong in (mesh, tmp_path / "missing"):
        error = _error_line("contours", model, wrong)
        assert f"{wrong.name}: not a folder" in error and "OUT/models" in error


def test_benchmark_track_times_the_sequence_by_its_mean_frame(sequence):
    root, model, _ = sequence
    rgb = root / "bop" / "test" / "000001" / "rgb"
    args = ["benchmark", str(model), "--source", str(rgb), "--track", "--detect-every", "2",
            "--runs", str(FRAMES), "--warmup", "0", "--threads", "1"]  # fmt: skip
    result = CliRunner().invoke(cli, [*args, "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["settings"]["mode"] == "tracking" and report["settings"]["refine"] == "region"
    assert report["settings"]["detected_frames"] == FRAMES // 2
    assert report["fps"] == pytest.approx(1000 / report["stages_ms"]["total"]["mean"])
    assert report["settings"]["refined_per_frame"] == 1.0  # the one box, on followed frames
    assert report["settings"]["refine_ms_per_object"] > 0
    table = CliRunner().invoke(cli, args).output
    assert "FPS (1000 / mean total)" in table and "ran on 3 of 6 frames" in table
    assert "ms per object (median over the followed frames, 1.0 objects per frame)" in table
    refused = CliRunner().invoke(cli, [*args, "--peak"])
    assert refused.exit_code == 2 and "--track skips" in refused.output


def test_benchmark_refine_reports_ms_per_object(sequence):
    """One box per frame: the refine stage's cost per object is its median per frame."""
    root, model, _ = sequence
    rgb = root / "bop" / "test" / "000001" / "rgb"
    args = ["benchmark", str(model), "--source", str(rgb), "--refine", "region", "--runs",
            str(FRAMES), "--warmup", "0", "--threads", "1", "--json"]  # fmt: skip
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["settings"]["refined_per_frame"] == 1.0
    refine = report["stages_ms"]["refine"]["median"]
    assert report["settings"]["refine_ms_per_object"] == pytest.approx(refine)
    plain = CliRunner().invoke(cli, [a for a in args if a not in ("--refine", "region")])
    assert "refine_ms_per_object" not in json.loads(plain.output)["settings"]


def test_a_frame_with_nothing_to_follow_is_followed_by_a_detection(sequence, monkeypatch):
    root, model, _ = sequence
    estimator = PoseEstimator(model, refine="region")
    tracker = Tracker(estimator, detect_every=10)
    images = sorted((root / "bop" / "test" / "000001" / "rgb").glob("*.png"))
    estimate = estimator.estimate
    monkeypatch.setattr(estimator, "estimate", lambda image, camera=None: ([], []))
    assert tracker(read_image(images[0])) == [] and tracker.last_detected
    monkeypatch.setattr(estimator, "estimate", estimate)
    (detection,) = tracker(read_image(images[1]))
    assert tracker.last_detected and detection.track_id is not None
