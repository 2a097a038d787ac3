"""Region refinement moves a perturbed pose towards the object's pose in the image, and
leaves alone what it cannot refine."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from bislim6d.runtime.contours import build_contour_model
from bislim6d.runtime.detection import Detection
from bislim6d.runtime.errors import OptionError
from bislim6d.runtime.keypoints import project
from bislim6d.runtime.region import RegionRefiner, RegionSettings

from .helpers import box_mesh, box_scene, coverage, rotation, rotation_error_deg

SIZE = (80.0, 100.0, 60.0)
K = np.array([[572.4, 0.0, 325.3], [0.0, 573.6, 242.0], [0.0, 0.0, 1.0]])
SHAPE = (480, 640)
OBJ_ID = 7


@pytest.fixture(scope="module")
def refiner():
    model = build_contour_model(box_mesh(SIZE), float(np.linalg.norm(SIZE)), 300, 100)
    return RegionRefiner({OBJ_ID: model})


def _scene(rng, R, t):
    return box_scene(rng, box_mesh(SIZE), R, t, K, SHAPE)


def _detection(R, t, pose_ok=True, obj_id=OBJ_ID):
    return Detection(0, obj_id, "box", 0.9, np.zeros((9, 2)), R, t, np.zeros(4), pose_ok)


def test_perturbed_poses_are_pulled_back(refiner):
    """Over 8 random box poses, started 6 degrees and 29 mm (4% of depth, 7 mm sideways)
    off, the median errors shrink to under a quarter (translation) and under 40%
    (rotation) of that."""
    start_errors, errors = [], []
    for seed in range(8):
        rng = np.random.default_rng(seed)
        R, t = rotation(rng), np.array([30.0, -20.0, 700.0])
        start_R = cv2.Rodrigues(np.radians(6) * np.array([0.6, 0.0, 0.8]))[0] @ R
        start_t = t * 1.04 + [6.0, -4.0, 0.0]
        (refined,) = refiner(_scene(rng, R, t), K, [_detection(start_R, start_t)])
        start_errors.append((np.linalg.norm(start_t - t), rotation_error_deg(start_R, R)))
        errors.append((np.linalg.norm(refined.t - t), rotation_error_deg(refined.R, R)))
    (start_mm, start_deg), (mm, deg) = np.median(start_errors, 0), np.median(errors, 0)
    assert mm < 0.25 * start_mm
    assert deg < 0.4 * start_deg


def test_more_steps_pull_a_perturbed_pose_back_further(refiner):
    """One Gauss-Newton step of 1 px moves the outline at most about a pixel: from 29 mm
    off, the default five leave a smaller median translation error than one."""
    one_step = RegionRefiner(refiner.models, RegionSettings().with_steps(1))
    errors = {refiner: [], one_step: []}
    for seed in range(6):
        rng = np.random.default_rng(seed)
        R, t = rotation(rng), np.array([30.0, -20.0, 700.0])
        image = _scene(rng, R, t)
        for candidate, found in errors.items():
            (refined,) = candidate(image, K, [_detection(R, t * 1.04 + [6.0, -4.0, 0.0])])
            found.append(np.linalg.norm(refined.t - t))
    assert np.median(errors[refiner]) < 0.7 * np.median(errors[one_step])


def test_with_steps_keeps_the_first_steps_and_their_histogram_retakes():
    settings = RegionSettings(scales=(2.0, 1.0, 1.0, 1.0), histogram_refresh=(1, 3))
    assert settings.with_steps(2) == replace(settings, scales=(2.0, 1.0), histogram_refresh=(1,))
    assert settings.with_steps(6).scales == (2.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    assert settings.with_steps(6).histogram_refresh == (1, 3)
    with pytest.raises(OptionError, match="steps"):
        settings.with_steps(0)


def test_the_true_pose_stays_put(refiner):
    rng = np.random.default_rng(3)
    R, t = rotation(rng), np.array([0.0, 10.0, 650.0])
    (refined,) = refiner(_scene(rng, R, t), K, [_detection(R, t)])
    assert np.linalg.norm(refined.t - t) < 5.0
    assert rotation_error_deg(refined.R, R) < 2.0


def test_a_refined_detection_carries_its_fit(refiner):
    """Over 4 scenes, a box refined from its true pose fits the image (median share of
    outline points within 1.5 px of the image contour above 0.85), one posed 250 mm
    aside, where the image shows only background, fits less (below 0.75). The fit is the
    quality ``refine`` returns and goes into the detection's JSON."""
    true_fits, aside_fits = [], []
    for seed in range(4):
        rng = np.random.default_rng(seed)
        R, t = rotation(rng), np.array([80.0, 10.0, 650.0])
        image = _scene(rng, R, t)
        detections = [_detection(R, t), _detection(R, t - [250.0, 0.0, 0.0])]
        refined, quality = refiner.refine(image, K, detections)
        assert [d.fit for d in refined] == quality
        assert refined[0].to_json()["fit"] == round(quality[0], 4)
        true_fits.append(quality[0])
        aside_fits.append(quality[1])
    assert np.median(true_fits) > 0.85 and np.median(aside_fits) < 0.75
    assert "fit" not in _detection(R, t).to_json()  # not refined: no fit


def test_detections_without_pose_or_contours_are_returned_as_they_are(refiner):
    rng = np.random.default_rng(4)
    R, t = rotation(rng), np.array([0.0, 0.0, 700.0])
    image = _scene(rng, R, t)
    detections = [_detection(R, t * 1.1, pose_ok=False), _detection(R, t * 1.1, obj_id=99)]
    assert refiner(image, K, detections) == detections


def test_keypoints_hold_the_rotation():
    """Started 8 degrees and 4% of depth off, with the network's keypoints where the true
    pose projects the box's control points, weighing them (the default) brings the
    rotation closer than the outline alone, over 6 poses (median), and the depth is still
    fixed by the lines."""
    model = build_contour_model(box_mesh(SIZE), float(np.linalg.norm(SIZE)), 300, 100)
    half = np.array(SIZE) / 2
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
    control_points = np.vstack([np.zeros(3), corners])
    contour_alone = RegionSettings(keypoint_weight=0.0)
    plain = RegionRefiner({OBJ_ID: model}, contour_alone, {OBJ_ID: control_points})
    anchored = RegionRefiner({OBJ_ID: model}, control_points={OBJ_ID: control_points})
    errors = {"plain": [], "anchored": []}
    for seed in range(6):
        rng = np.random.default_rng(10 + seed)
        R, t = rotation(rng), np.array([-20.0, 15.0, 750.0])
        image = _scene(rng, R, t)
        start = _detection(
            cv2.Rodrigues(np.radians(8) * np.array([0.8, 0.6, 0.0]))[0] @ R, t * 1.04
        )
        start = replace(start, keypoints=project(control_points, R, t, K))
        for name, refiner in (("plain", plain), ("anchored", anchored)):
            (refined,) = refiner(image, K, [start])
            errors[name].append((rotation_error_deg(refined.R, R), abs(refined.t[2] / t[2] - 1)))
    plain_deg, _ = np.median(errors["plain"], 0)
    anchored_deg, anchored_depth = np.median(errors["anchored"], 0)
    assert anchored_deg < 0.75 * plain_deg
    assert anchored_depth < 0.015


def _shared_palette_scene(rng, R, t):
    """The box at (R, t) where box and background draw from one palette of 40 colours
    (the box: 80% from its first half), so that each colour's side shows only in counts."""
    palette = rng.integers(0, 256, (40, 3))
    inside = coverage(box_mesh(SIZE), R, t, K, SHAPE)[..., None]
    background = palette[rng.integers(0, 40, SHAPE)]
    favoured = rng.random(SHAPE) < 0.8
    box = palette[np.where(favoured, rng.integers(0, 20, SHAPE), rng.integers(0, 40, SHAPE))]
    noisy = inside * box + (1 - inside) * background + rng.normal(0, 6, (*SHAPE, 3))
    return np.clip(noisy, 0, 255).astype(np.uint8)


def test_histogram_prior_tempers_weak_colour_evidence(refiner):
    """Where the box and the background share their colours, the histograms' prior count
    (the default) keeps chance counts from reading as certain: over 8 poses started 29 mm
    off, the median translation error is under 0.75x that without it."""
    without_prior = RegionRefiner(refiner.models, RegionSettings(histogram_prior=0.0))
    errors = {refiner: [], without_prior: []}
    for seed in range(8):
        rng = np.random.default_rng(seed)
        R, t = rotation(rng), np.array([30.0, -20.0, 700.0])
        start_R = cv2.Rodrigues(np.radians(6) * np.array([0.6, 0.0, 0.8]))[0] @ R
        start_t = t * 1.04 + [6.0, -4.0, 0.0]
        image = _shared_palette_scene(rng, R, t)
        for candidate, found in errors.items():
            (refined,) = candidate(image, K, [_detection(start_R, start_t)])
            found.append(np.linalg.norm(refined.t - t))
    assert np.median(errors[refiner]) < 0.75 * np.median(errors[without_prior])


@pytest.mark.parametrize(
    ("settings", "named"),
    [
        ({"histogram_prior": -1.0}, "histogram_prior"),
        ({"scales": ()}, "scales"),
        ({"scales": [1.0, 1.0]}, "scales"),
        ({"scales": (1.0, 0.0)}, "scales"),
        ({"step_contrast": 0.5}, "step_contrast"),
        ({"histogram_refresh": (0,)}, "histogram_refresh"),
        ({"segments": 1}, "segments"),
        ({"slope": float("nan")}, "slope"),
        ({"keypoint_weight": True}, "keypoint_weight"),
    ],
)
def test_settings_out_of_range_are_refused_by_name(settings, named):
    with pytest.raises(OptionError, match=named):
        RegionSettings(**settings)
