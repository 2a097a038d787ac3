"""YOLO6D's LINEMOD label format (Tekin et al., "Real-Time Seamless Single Shot 6D Object
Pose Prediction", CVPR 2018, and its released LINEMOD labels).

One line per object: ``class x0 y0 x1 y1 ... x8 y8 x_range y_range`` where (xk, yk) are the
9 projected keypoints (order in ``keypoints.py``) divided by the image width and height and
x_range, y_range the width and height of the box they span, likewise normalised. Intrinsics
are not part of the labels.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import DatasetError
from .keypoints import NUM_KEYPOINTS
from .results import write_text_atomic

_VALUES_PER_LINE = 1 + 2 * NUM_KEYPOINTS + 2


@dataclass
class Label:
    """One labelled object.

    Attributes:
        class_id: class index.
        keypoints: (9, 2) float64 px.
    """

    class_id: int
    keypoints: np.ndarray


def format_labels(labels: list[Label], image_size: tuple[int, int]) -> str:
    """The text of a label file for an image of (h, w) px."""
    h, w = image_size
    scale = np.array([w, h], np.float64)
    lines = []
    for label in labels:
        kp = np.asarray(label.keypoints, np.float64).reshape(NUM_KEYPOINTS, 2) / scale
        extent = kp.max(axis=0) - kp.min(axis=0)
        values = " ".join(f"{v:.6f}" for v in np.concatenate([kp.ravel(), extent]))
        lines.append(f"{int(label.class_id)} {values}")
    return "".join(line + "\n" for line in lines)


def write_labels(path: str | Path, labels: list[Label], image_size: tuple[int, int]) -> None:
    """Write a label file atomically (``results.write_text_atomic``: OutputWriteError on
    failure, no temporary file left)."""
    write_text_atomic(Path(path), format_labels(labels, image_size))


def read_labels(path: str | Path, image_size: tuple[int, int]) -> list[Label]:
    """Labels of an (h, w) image; DatasetError naming the file and line when malformed."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise DatasetError(f"{path}: label file not found") from None
    h, w = image_size
    labels = []
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            values = [float(v) for v in line.split()]
        except ValueError:
            raise DatasetError(f"{path}:{n}: not numbers") from None
        if len(values) not in (_VALUES_PER_LINE, _VALUES_PER_LINE - 2):
            raise DatasetError(
                f"{path}:{n}: {len(values)} values, expected {_VALUES_PER_LINE} "
                "(class, 9 x/y pairs, x_range, y_range)"
            )
        kp = np.array(values[1 : 1 + 2 * NUM_KEYPOINTS]).reshape(NUM_KEYPOINTS, 2) * [w, h]
        labels.append(Label(int(values[0]), kp))
    return labels
