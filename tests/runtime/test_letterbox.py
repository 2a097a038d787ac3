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
