import json

import numpy as np
import pytest

from bislim6d.runtime.decode import decode, grid_tables
from bislim6d.runtime.estimator import PoseEstimator

from .helpers import constant_model, encode_objects, make_spec, predictor_row, square_keypoints


def sigmoid(x):
    return 1 / (1 + np.exp(-x))


def test_decode_matches_hand_computation():
    spec = make_spec(2, input_size=(64, 96))
    raw = np.full((spec.num_predictors, spec.num_channels), -20.0, np.float32)
    r = predictor_row(spec, level=1, row=2, col=3)  # stride 16, cell (col 3, row 2)
    raw[r, :18] = np.arange(18) * 0.1 - 0.5
    raw[r, 18], raw[r, 19], raw[r, 20] = 2.0, -1.0, 1.5
    out = decode(raw, grid_tables(spec), conf=0.3)
    assert len(out) == 1 and out.class_ids[0] == 1
    assert np.isclose(out.scores[0], sigmoid(2.0) * sigmoid(1.5))
    v = raw[r, :18].astype(np.float64)
    assert np.isclose(out.keypoints[0, 0, 0], (2 * sigmoid(v[0]) - 0.5 + 3) * 16)
    assert np.isclose(out.keypoints[0, 0, 1], (2 * sigmoid(v[1]) - 0.5 + 2) * 16)
    for k in range(1, 9):
        assert np.isclose(out.keypoints[0, k, 0], (v[2 * k] + 3) * 16)
        assert np.isclose(out.keypoints[0, k, 1], (v[2 * k + 1] + 2) * 16)


def test_anchors_scale_corner_offsets():
    spec = make_spec(1, input_size=(64, 64), anchors=[[(8, 8), (16, 32)], [(32, 32), (48, 64)]])
    spec.strides = [16, 32]
    raw = np.full((spec.num_predictors, spec.num_channels), -20.0, np.float32)
    r = predictor_row(spec, level=1, row=1, col=0, anchor=1)  # stride 32, anchor (48, 64)
    raw[r, :18] = 0.5
    raw[r, 18:] = 5.0
    out = decode(raw, grid_tables(spec), conf=0.5)
    assert len(out) == 1
    np.testing.assert_allclose(out.keypoints[0, 1], [(0.5 * 1.5 + 0) * 32, (0.5 * 2.0 + 1) * 32])


def test_threshold_is_on_class_specific_score():
    spec = make_spec(2, input_size=(32, 32))
    raw = np.full((spec.num_predictors, spec.num_channels), -20.0, np.float32)
    raw[0, 18], raw[0, 19] = 3.0, -3.0  # confident cell, unlikely class: score 0.046
    raw[1, 18], raw[1, 20] = 0.0, 8.0  # score ~0.5
    out = decode(raw, grid_tables(spec), conf=0.25)
    assert len(out) == 1 and out.class_ids[0] == 1


def test_decode_inverts_the_test_encoder():
    spec = make_spec(3)
    rng = np.random.default_rng(1)
    objects = [(i, rng.uniform(30, 380, (9, 2))) for i in range(3)]
    objects = [(c, np.vstack([kp[:1] * 0 + kp.mean(0), kp[1:]])) for c, kp in objects]
    out = decode(encode_objects(spec, objects), grid_tables(spec), conf=0.5)
    order = np.argsort(out.class_ids)
    for (class_id, kp), got, cls in zip(
        objects, out.keypoints[order], out.class_ids[order], strict=True
    ):
        assert cls == class_id
        np.testing.assert_allclose(got, kp, atol=1e-3)


def test_nothing_above_threshold_gives_empty_candidates():
    spec = make_spec(2)
    raw = np.full((spec.num_predictors, spec.num_channels), -20.0, np.float32)
    out = decode(raw, grid_tables(spec), conf=0.25)
    assert len(out) == 0 and out.keypoints.shape == (0, 9, 2)


@pytest.mark.parametrize(
    ("channel", "value"),
    [(0, np.nan), (5, np.inf), (17, -np.inf), (18, np.inf), (18, np.nan), (19, np.nan)],
    ids=["centroid-nan", "corner-inf", "corner-minus-inf", "conf-inf", "conf-nan", "class-nan"],
)
def test_non_finite_predictors_are_dropped(channel, value):
    spec = make_spec(2, input_size=(64, 64))
    kp = square_keypoints(20, 20)
    raw = encode_objects(spec, [(0, kp), (1, kp + 3)])
    bad = predictor_row(spec, 0, 3, 3)  # the stride-8 cell of the first object's centroid
    assert raw[bad, 18] > 0
    raw[bad, channel] = value
    with np.errstate(over="raise", invalid="raise"):  # nor overflow / invalid-value warnings
        out = decode(raw, grid_tables(spec), conf=0.25)
    assert len(out) == 1 and out.class_ids[0] == 1
    assert np.isfinite(out.keypoints).all() and np.isfinite(out.scores).all()


def test_all_nan_output_gives_no_candidates_even_at_conf_zero():
    spec = make_spec(1, input_size=(32, 32))
    raw = np.full((spec.num_predictors, spec.num_channels), np.nan, np.float32)
    assert len(decode(raw, grid_tables(spec), conf=0.0)) == 0


def test_huge_logits_decode_without_warnings():
    spec = make_spec(1, input_size=(32, 32))
    raw = np.full((spec.num_predictors, spec.num_channels), -3e38, np.float32)
    raw[0, 18:] = 3e38
    with np.errstate(over="raise", invalid="raise"):
        out = decode(raw, grid_tables(spec), conf=0.5)
    assert len(out) == 1 and np.isfinite(out.keypoints).all()


def test_a_model_with_nan_and_inf_outputs_writes_valid_json(tmp_path):
    K = np.array([[500.0, 0, 32], [0, 500.0, 32], [0, 0, 1]])
    spec = make_spec(2, input_size=(64, 64), camera=K)
    kp = square_keypoints(18, 24)
    raw = encode_objects(spec, [(1, kp + 0.2 * (np.arange(18).reshape(9, 2) % 3))])
    rows = np.arange(len(raw))
    rows = rows[rows != predictor_row(spec, 0, 3, 3)]  # keep the object's cell intact
    raw[rows[::3]] = np.nan
    raw[rows[1::3], 18] = np.inf  # would score 0.5 if infinities passed
    estimator = PoseEstimator(constant_model(tmp_path / "nan.onnx", spec, raw))
    detections = estimator(np.zeros((64, 64, 3), np.uint8))
    assert [d.class_id for d in detections] == [1]
    json.dumps([d.to_json() for d in detections], allow_nan=False)
