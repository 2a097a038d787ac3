import numpy as np

from bislim6d.runtime.decode import Candidates
from bislim6d.runtime.nms import weighted_nms


def square(x, y, size=40.0, jitter=0.0, seed=0):
    corners = np.array([[x, y], [x + size, y], [x, y + size], [x + size, y + size]])
    kp = np.vstack([[x + size / 2, y + size / 2], np.repeat(corners, 2, axis=0)])
    return kp + np.random.default_rng(seed).normal(0, jitter, kp.shape)


def candidates(kps, scores, classes):
    return Candidates(np.stack(kps), np.array(scores, float), np.array(classes))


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
    empty = Candidates(np.zeros((0, 9, 2)), np.zeros(0), np.zeros(0, np.int64))
    assert len(weighted_nms(empty, iou=0.5)) == 0
