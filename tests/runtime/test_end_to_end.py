"""The whole pipeline on constant ONNX models that emit the encoded ground truth.

Each model's output holds the 9 projected keypoints of known poses, encoded by inverting
the contract's decoding; the real pipeline (PoseEstimator, `bislim6d predict`,
`bislim6d eval`) must recover those poses and score them 100%.
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from bislim6d.runtime.bop import BopDataset, read_models_info
from bislim6d.runtime.cli import cli
from bislim6d.runtime.contract import ModelSpec
from bislim6d.runtime.estimator import TTA_SHIFTS, PoseEstimator
from bislim6d.runtime.evaluation import evaluate
from bislim6d.runtime.image import read_image
from bislim6d.runtime.keypoints import project

from .bop_fixture import write_bop_dataset
from .helpers import encoded_model, make_spec, rotation, rotation_error_deg

MAX_ROTATION_ERROR_DEG = 0.5
MAX_RELATIVE_TRANSLATION_ERROR = 0.01


def assert_poses_recovered(detections, spec, objects):
    """Every object has exactly one detection of its class with its pose."""
    assert len(detections) == len(objects)
    for class_id, R, t in objects:
        same = [d for d in detections if d.class_id == class_id]
        det = min(same, key=lambda d: np.linalg.norm(d.t - t))
        assert det.pose_ok and det.obj_id == spec.obj_ids[class_id]
        assert rotation_error_deg(det.R, R) < MAX_ROTATION_ERROR_DEG
        assert np.linalg.norm(det.t - t) < MAX_RELATIVE_TRANSLATION_ERROR * np.linalg.norm(t)


def assert_scores_perfect(report, n_instances):
    assert report.pooled.instances == n_instances
    assert report.mean == {"recall": 1.0, "proj_5px": 1.0, "add_s_01d": 1.0, "5cm5deg": 1.0}


# ---------------------------------------------------------------- generated poses


def generated_frames(spec, K, image_size, count=3, seed=0):
    """Per image (noise image, K, [(class_id, R, t)]): 4 objects spread over the view."""
    rng = np.random.default_rng(seed)
    h, w = image_size
    frames = []
    for _ in range(count):
        objects = []
        for i, (u, v) in enumerate([(0.25, 0.3), (0.72, 0.28), (0.3, 0.75), (0.75, 0.7)]):
            depth = rng.uniform(500, 1200)
            pixel = np.array([u * w, v * h, 1.0]) + [*rng.normal(0, 10, 2), 0]
            t = depth * np.linalg.solve(K, pixel)
            objects.append((i % spec.num_classes, rotation(rng), t))  # classes 0, 1, 2, 0
        image = rng.integers(0, 256, (h, w, 3), np.uint8)
        frames.append((image, K, objects))
    return frames


@pytest.fixture(params=["anchor-free", "anchors"], scope="module")
def generated(request, tmp_path_factory):
    """A generated BOP dataset with one constant model per image."""
    anchors = None
    if request.param == "anchors":
        anchors = [[(10, 13), (16, 30)], [(30, 61), (62, 45)], [(116, 90), (156, 198)]]
    K = np.array([[610.0, 0, 330.5], [0, 605.0, 250.2], [0, 0, 1]])
    spec = make_spec(3, input_size=(384, 512), anchors=anchors, camera=K)
    spec.symmetric = [False, True, False]
    image_size = (500, 700)
    root = tmp_path_factory.mktemp(f"generated-{request.param}")
    frames = generated_frames(spec, K, image_size)
    write_bop_dataset(root / "bop", spec, frames)
    models = [
        encoded_model(root / f"model{i}.onnx", spec, K, image_size, objects)
        for i, (_, K, objects) in enumerate(frames)
    ]
    return root, spec, frames, models


def test_generated_poses_recovered_by_pose_estimator(generated):
    root, spec, frames, models = generated
    for (image, K, objects), model in zip(frames, models, strict=True):
        estimator = PoseEstimator(model, conf=0.5)
        np.testing.assert_allclose(estimator.camera, K)  # the model's default camera
        detections = estimator(image)
        assert_poses_recovered(detections, spec, objects)
        assert set(estimator.last_timings) == {"preprocess", "inference", "postprocess", "pnp"}


def test_tta_fuses_its_shifted_passes_back_onto_the_poses(generated):
    # A constant model emits the same input pixels for every pass, so each shifted pass
    # maps to keypoints displaced by -shift / scale in the image; the shifts sum to zero,
    # so NMS must fuse the passes into the keypoints of one plain pass.
    root, spec, frames, models = generated
    image, _, objects = frames[0]
    estimator = PoseEstimator(models[0], conf=0.5, tta=True)
    assert len(estimator.shifts) == len(TTA_SHIFTS) > 1
    fused = estimator(image)
    assert_poses_recovered(fused, spec, objects)
    for det in PoseEstimator(models[0], conf=0.5)(image):
        gaps = [np.abs(f.keypoints - det.keypoints).max() for f in fused]
        assert min(gaps) < 1e-6  # the same keypoints as one unshifted pass


def test_generated_poses_score_100_percent(generated):
    root, spec, frames, models = generated
    dataset = BopDataset(root / "bop")
    estimators = {f.im_id: PoseEstimator(m) for f, m in zip(dataset.frames, models, strict=True)}
    report = evaluate(dataset, lambda f: estimators[f.im_id](read_image(f.rgb_path), f.K))
    assert_scores_perfect(report, 4 * len(frames))


def test_predict_verbose_prints_the_recovered_translations(generated, tmp_path):
    root, _, frames, models = generated
    image = root / "bop" / "test" / "000001" / "rgb" / "000000.png"
    args = ["predict", str(models[0]), str(image), "--out", str(tmp_path / "v"), "--verbose"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    pose_lines = [line for line in result.output.splitlines() if " mm  rot [" in line]
    assert len(pose_lines) == 4
    for _, _, t in frames[0][2]:
        assert any(f"t [{t[0]:.1f}, {t[1]:.1f}, {t[2]:.1f}] mm" in line for line in pose_lines)


def test_generated_poses_through_predict_and_eval_commands(generated, tmp_path):
    root, spec, frames, models = generated
    runner = CliRunner()
    for im_id, ((_, _, objects), model) in enumerate(zip(frames, models, strict=True)):
        image = root / "bop" / "test" / "000001" / "rgb" / f"{im_id:06d}.png"
        out = tmp_path / f"pred{im_id}"
        result = runner.invoke(cli, ["predict", str(model), str(image), "--out", str(out)])
        assert result.exit_code == 0, result.output
        assert "1 image, 4 detections, 0 failed" in result.output
        document = json.loads((out / "json" / f"{im_id:06d}.png.json").read_text())
        assert (document["scene_id"], document["im_id"]) == (1, im_id)
        dets = document["detections"]
        for d in dets:
            d["R"], d["t"] = np.array(d["R"]), np.array(d["t"])
        for class_id, R, t in objects:
            det = min(
                (d for d in dets if d["class_id"] == class_id),
                key=lambda d: np.linalg.norm(d["t"] - t),
            )
            assert rotation_error_deg(det["R"], R) < MAX_ROTATION_ERROR_DEG
            assert np.linalg.norm(det["t"] - t) < MAX_RELATIVE_TRANSLATION_ERROR * np.linalg.norm(t)
        rows = (out / "results_bop.csv").read_text().splitlines()
        assert rows[0] == "scene_id,im_id,obj_id,score,R,t,time" and len(rows) == 5
        assert all(r.startswith(f"1,{im_id},") for r in rows[1:])
        assert (out / f"{im_id:06d}.png").is_file()

        split = tmp_path / f"split{im_id}.txt"
        split.write_text(f"1/{im_id}\n")
        report = tmp_path / f"report{im_id}.json"
        args = [
            "eval",
            str(model),
            str(root / "bop"),
            "--split-file",
            str(split),
            "--json",
            str(report),
            *(["--tta"] if im_id % 2 else []),  # odd images through test-time augmentation
        ]
        result = runner.invoke(cli, args)
        assert result.exit_code == 0, result.output
        assert json.loads(report.read_text())["mean"] == {
            "recall": 1.0, "proj_5px": 1.0, "add_s_01d": 1.0, "5cm5deg": 1.0
        }  # fmt: skip


# ---------------------------------------------------------------- real LM-O images


def lmo_spec(lmo_dir) -> ModelSpec:
    objects = read_models_info(lmo_dir / "models")
    ids = sorted(objects)
    return ModelSpec(
        class_names=[f"obj{i}" for i in ids],
        obj_ids=ids,
        keypoints_3d=np.stack([objects[i].keypoints for i in ids]),
        diameters=np.array([objects[i].diameter for i in ids]),
        symmetric=[objects[i].symmetric for i in ids],
        input_size=(416, 416),
        strides=[8, 16, 32],
    )


@pytest.fixture(scope="module")
def lmo_cases(lmo_dir, tmp_path_factory):
    """Three LM-O val images whose objects' centroids project inside the image, each with
    a constant model holding that image's encoded ground truth."""
    dataset = BopDataset(lmo_dir, "test", lmo_dir / "splits" / "val.txt")
    spec = lmo_spec(lmo_dir)
    root = tmp_path_factory.mktemp("lmo")
    cases = []
    for frame in dataset.frames:
        h, w = cv2.imread(str(frame.rgb_path)).shape[:2]
        objects = [(spec.obj_ids.index(g.obj_id), g.R, g.t) for g in frame.gt]
        centroids = np.array(
            [project(spec.keypoints_3d[c][:1], R, t, frame.K)[0] for c, R, t in objects]
        )
        if np.all((centroids >= 0) & (centroids < [w, h])):
            model = encoded_model(root / f"{frame.im_id}.onnx", spec, frame.K, (h, w), objects)
            cases.append((frame, objects, model))
        if len(cases) == 3:
            break
    assert len(cases) == 3, "expected three LM-O val images with all objects in view"
    return dataset, spec, cases, root


def test_lmo_poses_recovered_and_scored_100_percent(lmo_cases):
    dataset, spec, cases, _ = lmo_cases
    detections = {}
    for frame, objects, model in cases:
        estimator = PoseEstimator(model, camera=frame.K, conf=0.5)
        detections[frame.im_id] = estimator(read_image(frame.rgb_path))
        assert_poses_recovered(detections[frame.im_id], spec, objects)
    report = evaluate(dataset, lambda f: detections[f.im_id], frames=[c[0] for c in cases])
    assert_scores_perfect(report, sum(len(c[1]) for c in cases))


def test_lmo_poses_through_predict_command(lmo_cases, tmp_path):
    dataset, spec, cases, _ = lmo_cases
    for frame, objects, model in cases:
        out = tmp_path / str(frame.im_id)
        # the camera comes from the scene's scene_camera.json (BOP layout)
        result = CliRunner().invoke(
            cli, ["predict", str(model), str(frame.rgb_path), "--out", str(out)]
        )
        assert result.exit_code == 0, result.output
        document = json.loads((out / "json" / f"{frame.rgb_path.name}.json").read_text())
        assert (document["scene_id"], document["im_id"]) == (frame.scene_id, frame.im_id)
        np.testing.assert_allclose(document["camera_K"], frame.K)
        assert len(document["detections"]) == len(objects)
        for det, (class_id, R, t) in zip(
            sorted(document["detections"], key=lambda d: d["class_id"]),
            sorted(objects, key=lambda o: o[0]),
            strict=True,
        ):
            assert det["class_id"] == class_id and det["pose_ok"]
            assert rotation_error_deg(np.array(det["R"]), R) < MAX_ROTATION_ERROR_DEG
            assert np.linalg.norm(
                np.array(det["t"]) - t
            ) < MAX_RELATIVE_TRANSLATION_ERROR * np.linalg.norm(t)
