"""The Kinect-like camera model of table-top renders."""

from __future__ import annotations

import numpy as np

from bislim6d.export.synth.sensor import Sensor, _bayer_round_trip, _motion_kernel

SIZE = (160, 120)


def test_same_seed_same_image_and_input_untouched() -> None:
    sensor = Sensor(SIZE, seed=0)
    image = np.random.default_rng(0).integers(0, 256, (120, 160, 3), dtype=np.uint8)
    before = image.copy()
    a = sensor(np.random.default_rng([1, 2]), image)
    b = sensor(np.random.default_rng([1, 2]), image)
    c = sensor(np.random.default_rng([1, 3]), image)
    assert a.dtype == np.uint8 and a.shape == image.shape
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.array_equal(image, before)


def test_flat_grey_gets_vignetting_and_mild_noise() -> None:
    sensor = Sensor(SIZE, seed=0)
    grey = np.full((120, 160, 3), 128, np.uint8)
    outs = np.array([sensor(np.random.default_rng(i), grey) for i in range(20)], np.float64)
    centre, corners = outs[:, 50:70, 70:90].mean(), outs[:, :15, :15].mean()
    assert corners < centre  # vignetting darkens the corners on average
    assert 0.55 * 128 < centre < 1.15 * 128  # exposure stays in the real frames' range
    flat_noise = outs[:, 50:70, 70:90].std(axis=(1, 2, 3))
    assert 0.1 < flat_noise.mean() < 6.0


def test_bayer_round_trip_keeps_flat_colours_and_kernel_is_a_unit_line() -> None:
    colour = np.zeros((40, 60, 3), np.uint8) + np.array([200, 90, 30], np.uint8)
    assert np.abs(_bayer_round_trip(colour).astype(int) - colour).max() <= 1
    kernel = _motion_kernel(5.0, 0.0)
    assert abs(kernel.sum() - 1.0) < 1e-6
    assert kernel.shape == (5, 5) and np.count_nonzero(kernel.sum(axis=1)) == 1
