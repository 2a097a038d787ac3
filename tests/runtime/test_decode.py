import numpy as np

from bislim6d.runtime.decode import decode, grid_tables

from .helpers import encode_objects, make_spec, predictor_row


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
