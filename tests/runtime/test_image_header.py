"""Image sizes from headers, the pixel cap applied before decoding, guarded decoding."""

from __future__ import annotations

import io
import struct
import warnings
import zlib

import cv2
import numpy as np
import pytest

from bislim6d.runtime.errors import ImageReadError
from bislim6d.runtime.image import read_image, read_mask
from bislim6d.runtime.image_header import image_format, read_header

IMAGE = np.random.default_rng(0).integers(0, 255, (37, 53, 3), np.uint8)


def png_claiming(width: int, height: int) -> bytes:
    """A ~100-byte PNG whose header claims width x height px (a decompression bomb's
    header: the decoder would allocate the full size before finding the data short)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = struct.pack(">I", zlib.crc32(kind + data))
        return struct.pack(">I", len(data)) + kind + data + crc

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    rows = zlib.compress(b"\x00" * 64)
    return (
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", rows) + chunk(b"IEND", b"")
    )


@pytest.mark.parametrize(
    ("suffix", "params"),
    [(".png", []), (".jpg", []), (".jpg", [cv2.IMWRITE_JPEG_PROGRESSIVE, 1]), (".bmp", []),
     (".tif", []), (".webp", [cv2.IMWRITE_WEBP_QUALITY, 80]),
     (".webp", [cv2.IMWRITE_WEBP_QUALITY, 101]), (".ppm", []), (".pgm", []), (".pam", []),
     (".ras", []), (".jp2", []), (".gif", []), (".hdr", []), (".pfm", []), (".avif", [])],
)  # fmt: skip
def test_sizes_of_every_format_opencv_writes(suffix, params):
    image = IMAGE[..., 0] if suffix == ".pgm" else IMAGE
    if suffix in (".hdr", ".pfm"):
        image = image.astype(np.float32) / 255
    try:
        ok, data = cv2.imencode(suffix, image, params)
    except cv2.error:
        ok = False
    if not ok:
        pytest.skip(f"this OpenCV does not write {suffix}")
    header = read_header(io.BytesIO(data.tobytes()))
    assert header is not None and (header.width, header.height) == (53, 37)
    assert image_format(data.tobytes()[:64]) == header.format


def test_jpeg_size_after_large_metadata_segments():
    ok, data = cv2.imencode(".jpg", IMAGE)
    app = b"\xff\xe1" + struct.pack(">H", 60002) + b"x" * 60000  # an EXIF-sized APP1
    data = data.tobytes()
    header = read_header(io.BytesIO(data[:2] + app + app + data[2:]))
    assert (header.format, header.width, header.height) == ("JPEG", 53, 37)


def test_big_endian_tiff_built_by_hand():
    entries = [(256, 4, 1, 70000), (257, 3, 1, 5)]  # ImageWidth LONG, ImageLength SHORT
    ifd = struct.pack(">H", len(entries))
    for tag, kind, count, value in entries:
        value_bytes = struct.pack(
            ">I" if kind == 4 else ">HH", *([value] if kind == 4 else [value, 0])
        )
        ifd += struct.pack(">HHI", tag, kind, count) + value_bytes
    header = read_header(io.BytesIO(b"MM\x00*" + struct.pack(">I", 8) + ifd + b"\x00" * 4))
    assert (header.width, header.height) == (70000, 5)


@pytest.mark.parametrize(
    "data",
    [
        b"",
        b"not an image at all",
        b"\x89PNG\r\n\x1a\n",
        b"\xff\xd8\xff\xe0\x00",
        b"II*\x00\xff\xff",
    ],
)
def test_unknown_or_truncated_headers_give_none(data):
    assert read_header(io.BytesIO(data)) is None


@pytest.mark.parametrize("size", [(30000, 30000), (40000, 40000), (60000, 1000)])
def test_header_bomb_refused_before_decoding(tmp_path, size):
    path = tmp_path / "bomb.png"
    path.write_bytes(png_claiming(*size))
    assert path.stat().st_size < 200
    with pytest.raises(ImageReadError, match=r"bomb.png: .* px .* over the limit of 50 MP"):
        read_image(path)


def test_cap_is_an_argument_and_masks_are_capped_too(tmp_path):
    path = tmp_path / "small.png"
    cv2.imwrite(str(path), IMAGE)
    assert read_image(path).shape == (37, 53, 3)
    with pytest.raises(ImageReadError, match="over the limit of 0.001 MP"):
        read_image(path, max_pixels=1000)
    with pytest.raises(ImageReadError, match="over the limit"):
        read_mask(path, max_pixels=1000)
    assert read_mask(path).shape == (37, 53)


def test_decoder_errors_become_one_line(tmp_path):
    cases = {
        "garbage.png": b"\x89PNG\r\n\x1a\n garbage",
        "empty.jpg": b"",
        "truncated.jpg": cv2.imencode(".jpg", IMAGE)[1].tobytes()[:40],
        "header-only.png": png_claiming(64, 64),
    }
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(ImageReadError, match=name) as info:
            read_image(tmp_path / name)
        assert "\n" not in str(info.value)
    with pytest.raises(ImageReadError, match="not a regular file"):
        read_image(tmp_path)
    (tmp_path / "link.png").symlink_to(tmp_path / "nowhere.png")
    with pytest.raises(ImageReadError, match="broken symbolic link"):
        read_image(tmp_path / "link.png")


def test_pixel_types_normalised_without_warnings(tmp_path):
    cases = {
        "grey16.png": np.full((4, 5), 65535, np.uint16),
        "rgba.png": np.full((4, 5, 4), 7, np.uint8),
        "nan.tif": np.full((4, 5, 3), np.nan, np.float32),
        "float.tif": np.full((4, 5, 3), 0.5, np.float32),
    }
    for name, pixels in cases.items():
        cv2.imwrite(str(tmp_path / name), pixels)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        values = {name: read_image(tmp_path / name)[0, 0].tolist() for name in cases}
    assert values == {
        "grey16.png": [255] * 3, "rgba.png": [7] * 3, "nan.tif": [0] * 3, "float.tif": [128] * 3
    }  # fmt: skip
    cv2.imwrite(str(tmp_path / "signed.tif"), np.zeros((4, 5, 3), np.int16))
    with pytest.raises(ImageReadError, match="signed.tif: unsupported image dtype int16"):
        read_image(tmp_path / "signed.tif")
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(ImageReadError, match="empty.png: empty file"):
        read_image(tmp_path / "empty.png")
