"""Reading images and normalising them to what the pipeline takes: BGR uint8 (h, w, 3)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from .errors import ImageReadError


def to_bgr8(image: np.ndarray) -> np.ndarray:
    """Normalise an OpenCV-style image to contiguous BGR uint8 (h, w, 3).

    Accepts grey (h, w) or (h, w, 1), BGR (h, w, 3) and BGRA (h, w, 4, alpha dropped),
    in uint8, uint16 (scaled by 255/65535) or float (assumed in [0, 1]).

    Raises:
        ValueError: for shapes or dtypes that are not an image.
    """
    image = np.asarray(image)
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] not in (3, 4)):
        raise ValueError(f"expected an (h, w), (h, w, 3) or (h, w, 4) image, got {image.shape}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise ValueError("empty image")
    if image.dtype == np.uint16:
        image = (image.astype(np.float32) * (255.0 / 65535.0) + 0.5).astype(np.uint8)
    elif image.dtype.kind == "f":
        image = (np.clip(image, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    elif image.dtype != np.uint8:
        raise ValueError(f"unsupported image dtype {image.dtype}")
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    elif image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    return np.ascontiguousarray(image)


def read_image(path: str | Path) -> np.ndarray:
    """Read an image file as BGR uint8 (h, w, 3); ImageReadError naming the file if unreadable."""
    path = Path(path)
    if not path.is_file():
        raise ImageReadError(f"{path}: image file not found")
    data = np.fromfile(path, np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if image is None:
        raise ImageReadError(f"{path}: not a readable image")
    try:
        return to_bgr8(image)
    except ValueError as exc:
        raise ImageReadError(f"{path}: {exc}") from None
