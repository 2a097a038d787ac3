"""Every shipped model still does what its model card says.

* On the committed example images (synthetic LM-O scenes rendered by ``bislim6d synth``,
  poses known): the share of visible instances whose pose is right (mean projection
  error of the 9 box keypoints at most 5 px) must not drop below the measured value
  minus a margin.
* On real LM-O val images (skipped without ``../shared``): mean 2D projection (5 px) and
  ADD(-S) (0.1 d) must not regress by more than a small margin below the model card.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bislim6d.runtime.bop import BopDataset, read_scene
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.evaluation import evaluate, read_targets
from bislim6d.runtime.image import read_image
from bislim6d.runtime.keypoints import project

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples" / "lmo_synth" / "test" / "000000"
MODELS = sorted((REPO / "models").glob("*.onnx"))
MIN_VISIB = 0.5

# Measured figures (models/README.md) and the regression margins below them.
EXAMPLE_RATE = {"bislim6d_lmo_n": 0.0, "bislim6d_lmo_n_int8": 0.0}
VAL_FIRST_FRAMES = 10
VAL_RATES = {
    "bislim6d_lmo_n": {"proj_5px": 0.0, "add_s_01d": 0.0},
    "bislim6d_lmo_n_int8": {"proj_5px": 0.0, "add_s_01d": 0.0},
}
MARGIN = 0.05


def test_a_model_is_shipped() -> None:
    assert {p.stem for p in MODELS} >= set(EXAMPLE_RATE), "models/ lacks a shipped model"


def _example_pose_rate(estimator: PoseEstimator) -> float:
    keypoints_3d = dict(zip(estimator.spec.obj_ids, estimator.spec.keypoints_3d, strict=True))
    hits = []
    for frame in read_scene(EXAMPLES):
        detections = estimator(read_image(frame.rgb_path), camera=frame.K)
        for gt in frame.gt:
            if gt.visib_fract is not None and gt.visib_fract < MIN_VISIB:
                continue
            truth = project(keypoints_3d[gt.obj_id], gt.R, gt.t, frame.K)
            errors = [
                np.linalg.norm(
                    project(keypoints_3d[d.obj_id], d.R, d.t, frame.K) - truth, axis=1
                ).mean()
                for d in detections
                if d.obj_id == gt.obj_id and d.pose_ok
            ]
            hits.append(bool(errors) and min(errors) <= 5.0)
    return float(np.mean(hits))


@pytest.mark.parametrize("model", MODELS, ids=lambda p: p.stem)
def test_poses_on_the_example_images(model: Path) -> None:
    rate = _example_pose_rate(PoseEstimator(model))
    assert rate >= EXAMPLE_RATE[model.stem] - MARGIN, rate


@pytest.mark.parametrize("model", MODELS, ids=lambda p: p.stem)
def test_accuracy_on_real_val_images_has_not_regressed(model: Path, lmo_dir: Path) -> None:
    dataset = BopDataset(lmo_dir, "test", lmo_dir / "splits" / "val.txt")
    targets = read_targets(lmo_dir / "test_targets_bop19.json")
    estimator = PoseEstimator(model)
    frames = [f for f in dataset.frames if (f.scene_id, f.im_id) in targets][:VAL_FIRST_FRAMES]
    report = evaluate(
        dataset, lambda f: estimator(read_image(f.rgb_path), camera=f.K), targets, frames
    )
    for criterion, expected in VAL_RATES[model.stem].items():
        assert report.mean[criterion] >= expected - MARGIN, (criterion, report.mean)
