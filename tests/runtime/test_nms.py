import numpy as np
import pytest

from bislim6d.runtime.decode import Candidates
from bislim6d.runtime.nms import weighted_nms


def square(x, y, size=40.0, jitter=0.0, seed=0):
    corners = np.array([[x, y], [x + size, y], [x, y + size], [x + size, y + size]])
    kp = np.vstack([[x + size / 2, y + size / 2], np.repeat(corners, 2, axis=0)])
    return kp + np.random.default_rng(seed).normal(0, jitter, kp.shape)


def candidates(kps, scores, classes):
    return Candidates(
        np.stack(kps), np.array(scores, float), np.array(classes), np.zeros((len(scores), 0))
    )


def test_lone_candidate_passes_unchanged():
    kp = square(10.3, 20.7, jitter=1.0)
    out = weighted_nms(candidates([kp], [0.8], [2]), iou=0.5)
    assert len(out) == 1 and out.class_ids[0] == 2 and out.scores[0] == 0.8
    assert np.array_equal(out.keypoints[0], kp)


def test_overlapping_candidates_fuse_as_confidence_weighted_mean():
    kps = [square(100, 100, jitter=2, seed=s) for s in range(3)]
    scores = [0.9, 0.6, 0.3]
    out = weighted_nms(candidates(kps, scores, [0, 0, 0]), iou=0.5)
    assert len(out) == 1 and np.isclose(out.scores[0], 0.9)
    expected = sum(s * k for s, k in zip(scores, kps, strict=True)) / sum(scores)
    np.testing.assert_allclose(out.keypoints[0], expected)


def test_direct_channels_fuse_with_the_keypoints_weights():
    kps = [square(100, 100, jitter=2, seed=s) for s in range(2)]
    direct = np.array([[1.0, 0, 0, 0, 1, 0, 0.4], [0.0, 1, 0, 1, 0, 0, 0.7]])
    fused = Candidates(np.stack(kps), np.array([0.75, 0.25]), np.array([0, 0]), direct)
    out = weighted_nms(fused, iou=0.5)
    np.testing.assert_allclose(out.direct[0], 0.75 * direct[0] + 0.25 * direct[1])


def test_separated_objects_stay_separate():
    kps = [square(0, 0), square(1, 1), square(200, 200), square(201, 199)]
    out = weighted_nms(candidates(kps, [0.9, 0.8, 0.7, 0.95], [0] * 4), iou=0.5)
    assert len(out) == 2
    np.testing.assert_allclose(out.scores, [0.95, 0.9])
    centres = out.keypoints[:, 0]
    assert np.linalg.norm(centres[0] - centres[1]) > 150


def test_classes_never_merge():
    kp = square(50, 50)
    out = weighted_nms(candidates([kp, kp, kp], [0.9, 0.8, 0.7], [0, 1, 0]), iou=0.1)
    assert sorted(out.class_ids.tolist()) == [0, 1]
    np.testing.assert_allclose(out.keypoints[0], kp)


def test_max_detections_and_empty_input():
    kps = [square(100 * i, 0) for i in range(5)]
    out = weighted_nms(
        candidates(kps, [0.5, 0.6, 0.7, 0.8, 0.9], [0] * 5), iou=0.5, max_detections=2
    )
    np.testing.assert_allclose(out.scores, [0.9, 0.8])
    empty = Candidates(np.zeros((0, 9, 2)), np.zeros(0), np.zeros(0, np.int64), np.zeros((0, 0)))
    assert len(weighted_nms(empty, iou=0.5)) == 0


def test_zero_area_boxes_stay_single_and_finite():
    point = np.full((9, 2), 50.0)  # all keypoints on one pixel: a zero-area box
    line = np.column_stack([np.linspace(0, 40, 9), np.full(9, 10.0)])  # zero height
    kps = [point, point, line, square(200, 200)]
    out = weighted_nms(candidates(kps, [0.9, 0.8, 0.7, 0.6], [0] * 4), iou=0.5)
    assert len(out) == 4  # nothing overlaps a zero-area box, and nothing is repeated
    np.testing.assert_allclose(out.scores, [0.9, 0.8, 0.7, 0.6])
    assert np.isfinite(out.keypoints).all()


def test_iou_zero_merges_every_candidate_of_a_class():
    kps = [square(0, 0), square(300, 300), square(100, 0)]
    out = weighted_nms(candidates(kps, [0.9, 0.8, 0.7], [0, 0, 1]), iou=0.0)
    assert sorted(out.class_ids.tolist()) == [0, 1] and len(out) == 2


def many_candidates(rng, num_classes=4, per_class=6):
    """Separate objects: ``per_class`` of each class, random scores."""
    kps, scores, classes = [], [], []
    for c in range(num_classes):
        for i in range(per_class):
            kps.append(square(100 * i, 100 * c, size=50))
            scores.append(rng.uniform(0.3, 1.0))
            classes.append(c)
    return candidates(kps, scores, classes)


@pytest.mark.parametrize("limit", [1, 2, 5])
def test_max_per_class_keeps_the_best_of_each_class(limit):
    found = many_candidates(np.random.default_rng(limit))
    out = weighted_nms(found, iou=0.5, max_per_class=limit)
    for c in range(4):
        expected = np.sort(found.scores[found.class_ids == c])[::-1][:limit]
        np.testing.assert_allclose(out.scores[out.class_ids == c], expected)
    assert np.all(np.diff(out.scores) <= 0)  # still best first


def test_max_per_class_applies_after_fusion():
    kps = [square(100, 100, jitter=1, seed=s) for s in range(3)] + [square(400, 100)]
    out = weighted_nms(candidates(kps, [0.9, 0.8, 0.7, 0.6], [0] * 4), iou=0.5, max_per_class=1)
    assert len(out) == 1 and out.scores[0] == 0.9
    expected = sum(s * k for s, k in zip([0.9, 0.8, 0.7], kps[:3], strict=True)) / 2.4
    np.testing.assert_allclose(out.keypoints[0], expected)


def test_max_per_class_with_max_detections():
    found = many_candidates(np.random.default_rng(0))
    out = weighted_nms(found, iou=0.5, max_detections=3, max_per_class=1)
    best = [found.scores[found.class_ids == c].max() for c in range(4)]
    np.testing.assert_allclose(out.scores, np.sort(best)[::-1][:3])
    assert len(set(out.class_ids.tolist())) == 3
