import numpy as np
import pytest

from bislim6d.runtime.letterbox import Letterbox


@pytest.mark.parametrize("image_size", [(480, 640), (481, 643), (317, 211), (1, 999), (416, 416)])
@pytest.mark.parametrize("input_size", [(416, 416), (320, 640)])
def test_points_round_trip_exactly(image_size, input_size):
    box = Letterbox.fit(image_size, input_size)
    rng = np.random.default_rng(0)
    points = rng.uniform(-50, max(image_size) + 50, (100, 2))
    np.testing.assert_allclose(box.to_original(box.to_input(points)), points, atol=1e-9)


def test_fit_keeps_aspect_and_centres():
    box = Letterbox.fit((480, 640), (416, 416))
    assert box.resized == (312, 416)
    assert box.offset == (52, 0)


def test_apply_places_pixels_where_to_input_says():
    # A smooth bright blob: its centroid after letterboxing is where to_input maps its centre.
    h, w, centre = 401, 603, np.array([304.3, 104.7])
    ys, xs = np.mgrid[:h, :w]
    blob = 250 * np.exp(-((xs - centre[0]) ** 2 + (ys - centre[1]) ** 2) / (2 * 12.0**2))
    image = np.repeat(blob.astype(np.uint8)[..., None], 3, axis=2)
    box = Letterbox.fit(image.shape[:2], (320, 320))
    canvas = box.apply(image, pad_value=114)
    top, left = box.offset
    assert canvas.shape == (320, 320, 3) and (canvas[:top] == 114).all()
    inside = canvas[top : top + box.resized[0], left : left + box.resized[1], 0].astype(float)
    ys, xs = np.mgrid[: inside.shape[0], : inside.shape[1]]
    found = np.array([(xs * inside).sum(), (ys * inside).sum()]) / inside.sum() + [left, top]
    np.testing.assert_allclose(found, box.to_input(centre), atol=0.02)


@pytest.mark.parametrize("shift", [(4, 4), (-4, -4), (7, -3)])
def test_shifted_letterbox_maps_points_and_pixels_consistently(shift):
    rng = np.random.default_rng(1)
    image = rng.integers(0, 256, (480, 640, 3), np.uint8)
    centred = Letterbox.fit(image.shape[:2], (384, 512))  # scale 0.8, fills the canvas
    box = centred.shifted(*shift)
    points = rng.uniform(0, 640, (50, 2))
    np.testing.assert_allclose(box.to_input(points), centred.to_input(points) + shift, atol=1e-9)
    np.testing.assert_allclose(box.to_original(box.to_input(points)), points, atol=1e-9)
    (dx, dy), (H, W) = shift, centred.input_size
    covered = np.s_[max(dy, 0) : H + min(dy, 0), max(dx, 0) : W + min(dx, 0)]
    source = np.s_[max(-dy, 0) : H - max(dy, 0), max(-dx, 0) : W - max(dx, 0)]
    moved = box.apply(image, pad_value=7)
    np.testing.assert_array_equal(moved[covered], centred.apply(image)[source])
    moved[covered] = 7
    assert (moved == 7).all()  # the strip the shift uncovered is padding


def test_image_shifted_off_the_canvas_leaves_only_padding():
    image = np.full((48, 64, 3), 200, np.uint8)
    canvas = Letterbox.fit(image.shape[:2], (48, 64)).shifted(70, 0).apply(image, pad_value=3)
    assert (canvas == 3).all()
