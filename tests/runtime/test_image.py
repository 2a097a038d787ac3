"""Images in every accepted form become the same BGR uint8 picture; other inputs are refused."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from bislim6d.runtime.errors import ImageReadError
from bislim6d.runtime.image import read_image, to_bgr8

BGR = np.random.default_rng(0).integers(0, 256, (12, 16, 3)).astype(np.uint8)


@pytest.mark.parametrize(
    "form",
    [
        lambda bgr: bgr,
        lambda bgr: np.dstack([bgr, np.full(bgr.shape[:2], 7, np.uint8)]),  # BGRA
        lambda bgr: bgr.astype(np.uint16) * 257,  # 16-bit
        lambda bgr: bgr.astype(np.float32) / 255,
        lambda bgr: np.asfortranarray(bgr),
    ],
    ids=["bgr", "bgra", "uint16", "float", "fortran-order"],
)
def test_every_form_gives_the_same_bgr8_image(form):
    image = to_bgr8(form(BGR))
    assert image.dtype == np.uint8 and image.flags.c_contiguous
    assert np.array_equal(image, BGR)


def test_grey_images_are_repeated_over_three_channels():
    grey = BGR[:, :, 0]
    for form in (grey, grey[:, :, None]):
        assert np.array_equal(to_bgr8(form), np.repeat(grey[:, :, None], 3, axis=2))


def test_float_images_clip_to_the_unit_range_and_read_nan_as_black():
    image = np.full((4, 4, 3), 0.5, np.float32)
    image[0, 0], image[1, 1], image[2, 2] = np.nan, 1.2, -0.3
    bgr = to_bgr8(image)
    assert bgr[0, 0].tolist() == [0, 0, 0] and bgr[1, 1].tolist() == [255, 255, 255]
    assert bgr[2, 2].tolist() == [0, 0, 0] and bgr[3, 3].tolist() == [128, 128, 128]


@pytest.mark.parametrize(
    ("image", "message"),
    [
        ("image.png", "got str; read image files with"),
        (None, "got NoneType"),
        (BGR.astype(np.float32), r"reaches 255 \(0-255 values: divide by 255"),
        (np.zeros((4, 4, 5), np.uint8), r"got \(4, 4, 5\)"),
        (np.zeros((0, 4, 3), np.uint8), "empty image"),
        (np.zeros((4, 4, 3), np.int32), "unsupported image dtype int32"),
    ],
    ids=["path", "none", "float-0-255", "five-channels", "empty", "int32"],
)
def test_what_is_not_an_image_is_refused_with_the_reason(image, message):
    with pytest.raises(ValueError, match=message):
        to_bgr8(image)


def test_a_float_file_with_0_255_values_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "render.tiff"
    assert cv2.imwrite(str(path), BGR.astype(np.float32))  # 32-bit float TIFF
    with pytest.raises(ImageReadError, match=r"render.tiff: float images hold values in \[0, 1\]"):
        read_image(path)
