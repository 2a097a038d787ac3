import json

import numpy as np
import pytest

from bislim6d.runtime.bop import BopDataset
from bislim6d.runtime.detection import Detection
from bislim6d.runtime.evaluation import InstanceResult, Summary, evaluate, read_targets
from bislim6d.runtime.keypoints import project

from .bop_fixture import write_bop_dataset
from .helpers import make_spec

K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
I3 = np.eye(3)
LEFT, RIGHT = np.array([-150.0, 0, 1000]), np.array([150.0, 0, 1000])


def detection(spec, class_id, R, t, score, pose_ok=True):
    kp = project(spec.keypoints_3d[class_id], R, t, K)
    box = np.concatenate([kp.min(0), kp.max(0)])
    return Detection(class_id, spec.obj_ids[class_id], "x", score, kp, R, t, box, pose_ok)


def dataset_with_two_instances(tmp_path):
    spec = make_spec(2)
    image = np.zeros((480, 640, 3), np.uint8)
    # two instances of class 0 (left, right) and one of class 1
    objects = [(0, I3, LEFT), (0, I3, RIGHT), (1, I3, LEFT + [0, 100, 0])]
    return spec, BopDataset(write_bop_dataset(tmp_path / "bop", spec, [(image, K, objects)]))


def test_instances_of_one_object_are_matched_by_overlap(tmp_path):
    spec, dataset = dataset_with_two_instances(tmp_path)
    # The best detection lies on the RIGHT instance, a worse one (slightly off) on the LEFT.
    dets = [
        detection(spec, 0, I3, LEFT + [3, 0, 0], 0.6),
        detection(spec, 0, I3, RIGHT, 0.9),
        detection(spec, 1, I3, LEFT + [0, 100, 0], 0.8, pose_ok=False),
    ]
    report = evaluate(dataset, lambda f: dets)
    by_inst = {r.inst: r for r in report.instances}
    assert by_inst[1].score == 0.9 and by_inst[1].errors["trans_mm"] < 1e-9
    assert by_inst[0].score == 0.6 and np.isclose(by_inst[0].errors["trans_mm"], 3)
    assert by_inst[2].detected and by_inst[2].errors is None  # detected, no pose: all fail
    assert report.per_object[10].rates["add_s_01d"] == 1.0
    assert report.per_object[11].recall == 1.0 and report.per_object[11].rates["proj_5px"] == 0.0
    assert report.mean["add_s_01d"] == 0.5 and report.pooled.rates["add_s_01d"] == 2 / 3
    assert "mean" in report.table()
    json.dumps(report.to_json())


def test_missed_instances_fail_and_targets_select(tmp_path):
    spec, dataset = dataset_with_two_instances(tmp_path)
    dets = [detection(spec, 0, I3, LEFT, 0.9)]
    report = evaluate(dataset, lambda f: dets)
    assert report.per_object[10].recall == 0.5 and report.per_object[11].recall == 0.0
    targets_file = tmp_path / "targets.json"
    targets_file.write_text(
        json.dumps([{"scene_id": 1, "im_id": 0, "obj_id": 10, "inst_count": 2}])
    )
    report = evaluate(dataset, lambda f: dets, targets=read_targets(targets_file))
    assert list(report.per_object) == [10] and report.pooled.instances == 2
    targets_file.write_text(
        json.dumps([{"scene_id": 1, "im_id": 5, "obj_id": 10, "inst_count": 1}])
    )
    assert (
        evaluate(dataset, lambda f: dets, targets=read_targets(targets_file)).pooled.instances == 0
    )


def test_a_far_away_detection_still_matches_but_fails(tmp_path):
    spec, dataset = dataset_with_two_instances(tmp_path)
    dets = [detection(spec, 1, I3, np.array([0.0, 0, 3000]), 0.9)]
    result = [r for r in evaluate(dataset, lambda f: dets).instances if r.obj_id == 11][0]
    assert result.detected and not any(result.correct.values())


def test_false_detections_are_absent_objects_and_duplicates_of_any_instance(tmp_path):
    spec, dataset = dataset_with_two_instances(tmp_path)
    three = make_spec(3)  # class 2 (obj 12) is in no frame
    dets = [detection(spec, 0, I3, LEFT, 0.9), detection(spec, 0, I3, RIGHT, 0.8)]
    dets += [detection(spec, 1, I3, LEFT, 0.7), detection(spec, 1, I3, RIGHT, 0.6)]
    dets += [detection(three, 2, I3, RIGHT, 0.5)]
    targets_file = tmp_path / "targets.json"  # only object 10 is a target ...
    targets_file.write_text(
        json.dumps([{"scene_id": 1, "im_id": 0, "obj_id": 10, "inst_count": 1}])
    )
    report = evaluate(dataset, lambda f: dets, targets=read_targets(targets_file))
    # ... but both instances of 10 are in the image: neither detection of it is false.
    assert report.frames == 1 and report.false_detections == {11: 1, 12: 1}
    assert report.false_per_frame == 2.0
    assert "false detections per frame: 2.00" in report.table()
    assert report.to_json()["false_detections"] == {"11": 1, "12": 1}
    assert evaluate(dataset, lambda f: dets[:3]).false_per_frame == 0.0


@pytest.mark.parametrize(
    ("returned", "kind"),
    [(None, "NoneType"), (5, "int"), ([1, 2], "a list with an item of type int")],
)
def test_a_detect_that_returns_no_detections_list_is_named(tmp_path, returned, kind):
    _, dataset = dataset_with_two_instances(tmp_path)
    with pytest.raises(TypeError, match=f"detect returned {kind} for scene 1 image 0"):
        evaluate(dataset, lambda f: returned)


def test_summary_errors_are_medians_over_posed_instances():
    def result(trans_mm: float | None) -> InstanceResult:
        others = ["proj_px", "add_s_mm", "rot_deg", "depth_pct"]
        errors = None if trans_mm is None else dict.fromkeys(others, 0.0)
        if errors is not None:
            errors["trans_mm"] = trans_mm
        return InstanceResult(1, 0, 10, 0, detected=True, errors=errors)

    summary = Summary.of([result(1.0), result(2.0), result(100.0), result(None)])
    assert summary.median_errors["trans_mm"] == 2.0  # one outlier does not move it
    assert summary.recall == 1.0
