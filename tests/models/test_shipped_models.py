"""Every shipped model still does what its model card says.

* On the committed example images (synthetic LM-O scenes rendered by ``bislim6d synth``
  with procedural backgrounds, poses known): the share of visible instances that are
  detected with the right class and their projected centroid within 10 px must not drop
  below the measured value minus a margin. (These procedural scenes are far from the
  shipped model's training renders, so a pose-level criterion would not catch a
  regression there.)
* On real LM-O val images (skipped without ``../shared``): mean 2D projection (5 px) and
  ADD(-S) (0.1 d), plain (``refine="none"``), with test-time augmentation and with region
  refinement (each model's default, its contour sidecar shipped beside it), must not
  regress by more than a small margin below the measured figures (wider for INT8 on CPUs
  unlike the one that measured them); region refinement must raise ADD(-S) on this CPU.
  The shipped model was trained on these frames (its last stage on all 100 dev frames): a
  regression guard, not an accuracy figure.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bislim6d.runtime.benchmark import machine_info
from bislim6d.runtime.bop import BopDataset, read_scene
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.evaluation import evaluate, read_targets
from bislim6d.runtime.image import read_image
from bislim6d.runtime.keypoints import project

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples" / "lmo_synth" / "test" / "000000"
MODELS = sorted((REPO / "models").glob("*.onnx"))
MIN_VISIB = 0.5

CENTROID_PX = 10.0

# Figures measured with the helpers below on the shipped files, and the margins below them.
EXAMPLE_RATE = {  # of 16
    "bislim6d_lmo_lite0_dev100": 0.6875,
    "bislim6d_lmo_lite0_dev100_int8": 0.5625,
}
EXAMPLE_MARGIN = 0.1
VAL_FIRST_FRAMES = 10  # the first 10 val frames with BOP19 targets (74 instances)
VAL_RATES = {  # (model, tta) -> measured rates
    ("bislim6d_lmo_lite0_dev100", False): {"proj_5px": 0.874, "add_s_01d": 0.588},
    ("bislim6d_lmo_lite0_dev100", True): {"proj_5px": 0.927, "add_s_01d": 0.603},
    ("bislim6d_lmo_lite0_dev100_int8", False): {"proj_5px": 0.876, "add_s_01d": 0.439},
    ("bislim6d_lmo_lite0_dev100_int8", True): {"proj_5px": 0.913, "add_s_01d": 0.515},
}
REFINED_RATES = {  # measured with refine="region" (the models' default) on the same frames
    "bislim6d_lmo_lite0_dev100": {"proj_5px": 0.899, "add_s_01d": 0.728},
    "bislim6d_lmo_lite0_dev100_int8": {"proj_5px": 0.888, "add_s_01d": 0.674},
}
MARGIN = 0.05
#: INT8 arithmetic depends on the CPU: without VNNI (AVX2 alone) onnxruntime's u8s8 dot
#: products saturate (benchmarks/results/int8_kernels.md). The figures above were measured
#: on 2026-12-25 on a 2-core AMD EPYC of family 25 without VNNI; on CPUs with VNNI the INT8
#: file's margin is wider.
INT8_AS_MEASURED = not any(isa in machine_info()["isa"] for isa in ("avx512_vnni", "avx_vnni"))
INT8_OTHER_CPU_MARGIN = 0.15


def _margin(model: Path, margin: float) -> float:
    """``margin`` below a measured figure of ``model``, widened for INT8 on CPUs unlike the
    one that measured it."""
    if model.stem.endswith("_int8") and not INT8_AS_MEASURED:
        return max(margin, INT8_OTHER_CPU_MARGIN)
    return margin


def test_a_model_is_shipped() -> None:
    assert {p.stem for p in MODELS} >= set(EXAMPLE_RATE), "models/ lacks a shipped model"


def _example_localisation_rate(estimator: PoseEstimator) -> float:
    keypoints_3d = dict(zip(estimator.spec.obj_ids, estimator.spec.keypoints_3d, strict=True))
    hits = []
    for frame in read_scene(EXAMPLES):
        detections = estimator(read_image(frame.rgb_path), camera=frame.K)
        for gt in frame.gt:
            if gt.visib_fract is not None and gt.visib_fract < MIN_VISIB:
                continue
            centroid = project(keypoints_3d[gt.obj_id][:1], gt.R, gt.t, frame.K)[0]
            errors = [
                np.linalg.norm(d.keypoints[0] - centroid)
                for d in detections
                if d.obj_id == gt.obj_id
            ]
            hits.append(bool(errors) and min(errors) <= CENTROID_PX)
    return float(np.mean(hits))


@pytest.mark.parametrize("model", MODELS, ids=lambda p: p.stem)
def test_objects_located_on_the_example_images(model: Path) -> None:
    rate = _example_localisation_rate(PoseEstimator(model))
    assert rate >= EXAMPLE_RATE[model.stem] - _margin(model, EXAMPLE_MARGIN), rate


def _val_rates(lmo_dir: Path, estimator: PoseEstimator) -> dict[str, float]:
    """Mean rates over the first VAL_FIRST_FRAMES val.txt frames with BOP19 targets."""
    dataset = BopDataset(lmo_dir, "test", lmo_dir / "splits" / "val.txt")
    targets = read_targets(lmo_dir / "test_targets_bop19.json")
    frames = [f for f in dataset.frames if (f.scene_id, f.im_id) in targets][:VAL_FIRST_FRAMES]
    report = evaluate(
        dataset, lambda f: estimator(read_image(f.rgb_path), camera=f.K), targets, frames
    )
    return report.mean


@pytest.mark.parametrize("tta", [False, True], ids=["plain", "tta"])
@pytest.mark.parametrize("model", MODELS, ids=lambda p: p.stem)
def test_accuracy_on_real_val_images_has_not_regressed(
    model: Path, tta: bool, lmo_dir: Path
) -> None:
    rates = _val_rates(lmo_dir, PoseEstimator(model, tta=tta, refine="none"))
    for criterion, expected in VAL_RATES[model.stem, tta].items():
        assert rates[criterion] >= expected - _margin(model, MARGIN), (criterion, rates)


@pytest.mark.parametrize("model", MODELS, ids=lambda p: p.stem)
def test_region_refinement_on_real_val_images(model: Path, lmo_dir: Path) -> None:
    estimator = PoseEstimator(model)
    assert estimator.refine == "region"  # the model's metadata asks for it
    refined = _val_rates(lmo_dir, estimator)
    for criterion, expected in REFINED_RATES[model.stem].items():
        assert refined[criterion] >= expected - _margin(model, MARGIN), (criterion, refined)
    plain = _val_rates(lmo_dir, PoseEstimator(model, refine="none"))
    assert refined["add_s_01d"] > plain["add_s_01d"]
