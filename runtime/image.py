"""Reading images and normalising them to what the pipeline takes: BGR uint8 (h, w, 3).

Reading is guarded: the pixel size is read from the header first and an image above
``max_pixels`` is refused before it is decoded; every decoder failure becomes an
``ImageReadError`` naming the file.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import cv2
import numpy as np

from .display import one_line, shown
from .errors import ImageReadError
from .image_header import read_header

#: Default cap on an image's width x height (50 MP): larger images are refused unread.
DEFAULT_MAX_PIXELS = 50_000_000
#: File name suffixes of the formats OpenCV reads (lower case).
IMAGE_SUFFIXES = frozenset(
    {".png", ".jpg", ".jpeg", ".jpe", ".jfif", ".bmp", ".dib", ".tif", ".tiff", ".webp", ".gif",
     ".avif", ".jp2", ".j2k", ".j2c", ".jpc", ".pbm", ".pgm", ".ppm", ".pnm", ".pxm", ".pam",
     ".pfm", ".sr", ".ras", ".hdr", ".pic", ".exr"}
)  # fmt: skip
#: Largest plausible file per pixel (float32 RGBA) plus room for metadata, in bytes.
_MAX_BYTES_PER_PIXEL, _METADATA_BYTES = 16, 1 << 24


#: Float images above this are taken for 0-255 values and refused (a [0, 1] image that a
#: colour transform pushed a little past 1 is clipped instead).
FLOAT_IMAGE_LIMIT = 2.0


def to_bgr8(image: np.ndarray) -> np.ndarray:
    """Normalise an OpenCV-style image to contiguous BGR uint8 (h, w, 3).

    Accepts grey (h, w) or (h, w, 1), BGR (h, w, 3) and BGRA (h, w, 4, alpha dropped),
    in uint8, uint16 (scaled by 255/65535) or float in [0, 1] (clipped; NaN as 0).

    Raises:
        ValueError: for what is not an image array (a file name, None), shapes or dtypes
            that are not an image, and float images with values above
            ``FLOAT_IMAGE_LIMIT`` (0-255 values in a float array).
    """
    if not isinstance(image, np.ndarray):
        raise ValueError(
            f"expected an image array (h, w[, 3 or 4]), got {type(image).__name__}; read "
            "image files with cv2.imread or bislim6d.runtime.image.read_image"
        )
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] not in (3, 4)):
        raise ValueError(f"expected an (h, w), (h, w, 3) or (h, w, 4) image, got {image.shape}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise ValueError("empty image")
    if image.dtype == np.uint16:
        image = (image.astype(np.float32) * (255.0 / 65535.0) + 0.5).astype(np.uint8)
    elif image.dtype.kind == "f":
        finite = np.nan_to_num(image, nan=0.0, posinf=1.0, neginf=0.0)
        if finite.max() > FLOAT_IMAGE_LIMIT:
            raise ValueError(
                f"float images hold values in [0, 1]; this one reaches {finite.max():g} "
                "(0-255 values: divide by 255 or pass uint8; an HDR image: tone-map it first)"
            )
        image = (np.clip(finite, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    elif image.dtype != np.uint8:
        raise ValueError(f"unsupported image dtype {image.dtype}")
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    elif image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    return np.ascontiguousarray(image)


def _file_size(path: Path) -> int:
    """Size in bytes of a regular file; ImageReadError for anything else."""
    try:
        status = os.stat(path)
    except FileNotFoundError:
        kind = "broken symbolic link" if os.path.islink(path) else "image file not found"
        raise ImageReadError(f"{shown(path)}: {kind}") from None
    except OSError as exc:
        raise ImageReadError(f"{shown(path)}: cannot read ({exc.strerror or exc})") from None
    if not stat.S_ISREG(status.st_mode):
        raise ImageReadError(f"{shown(path)}: not a regular file")
    return status.st_size


def _check_size(path: Path, data_size: int, max_pixels: int) -> None:
    """Refuse, before decoding, a file whose header or size exceeds the pixel cap."""
    with open(path, "rb") as file:
        header = read_header(file)
    if header is not None and header.pixels > max_pixels:
        raise ImageReadError(
            f"{shown(path)}: {header.width} x {header.height} px ({header.pixels / 1e6:.1f} MP) "
            f"is over the limit of {max_pixels / 1e6:g} MP (--max-pixels)"
        )
    if data_size > _MAX_BYTES_PER_PIXEL * max_pixels + _METADATA_BYTES:
        raise ImageReadError(
            f"{shown(path)}: {data_size} bytes, too large for an image of at most "
            f"{max_pixels / 1e6:g} MP (--max-pixels)"
        )


def decode_file(path: str | Path, flags: int, max_pixels: int = DEFAULT_MAX_PIXELS) -> np.ndarray:
    """``cv2.imdecode`` of a file with ``flags``, guarded by the pixel cap.

    Raises:
        ImageReadError: naming the file, when it is missing, not a regular file,
            unreadable, over ``max_pixels`` (width x height from its header) or not
            decodable (OpenCV errors included).
    """
    path = Path(path)
    size = _file_size(path)
    try:
        _check_size(path, size, max_pixels)
        data = np.fromfile(path, np.uint8)
    except OSError as exc:
        raise ImageReadError(f"{shown(path)}: cannot read ({exc.strerror or exc})") from None
    try:
        image = cv2.imdecode(data, flags) if data.size else None
    except cv2.error as exc:
        raise ImageReadError(f"{shown(path)}: cannot decode ({one_line(exc)})") from None
    except MemoryError:
        raise ImageReadError(f"{shown(path)}: not enough memory to decode it") from None
    if image is None:
        problem = "empty file" if size == 0 else "not a readable image"
        raise ImageReadError(f"{shown(path)}: {problem}")
    return image


def read_image(path: str | Path, max_pixels: int = DEFAULT_MAX_PIXELS) -> np.ndarray:
    """Read an image file as BGR uint8 (h, w, 3).

    Args:
        path: the image file.
        max_pixels: refuse images whose header gives more than this many pixels.

    Raises:
        ImageReadError: naming the file and the problem (see ``decode_file``).
    """
    image = decode_file(path, cv2.IMREAD_UNCHANGED, max_pixels)
    try:
        return to_bgr8(image)
    except ValueError as exc:
        raise ImageReadError(f"{shown(path)}: {exc}") from None


def read_mask(path: str | Path, max_pixels: int = DEFAULT_MAX_PIXELS) -> np.ndarray:
    """Read a mask image as grey uint8 (h, w); ImageReadError like ``read_image``."""
    return decode_file(path, cv2.IMREAD_GRAYSCALE, max_pixels)
