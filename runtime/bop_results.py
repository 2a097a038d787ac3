"""Reading BOP results CSV files, the counterpart of ``results.bop_csv_rows``.

The format (https://bop.felk.cvut.cz/challenges, "results format"): an optional header
``scene_id,im_id,obj_id,score,R,t,time``, then one line per estimate with R 9
space-separated numbers row-major, t 3 numbers in mm and time the seconds the image took
(-1 when unknown). Poses map model to camera: ``x_cam = R @ x + t``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import DatasetError
from .jsonio import read_text_file
from .results import BOP_CSV_HEADER

_COLUMNS = BOP_CSV_HEADER.split(",")


@dataclass
class BopResult:
    """One estimate of a BOP results file.

    Attributes:
        scene_id, im_id, obj_id: BOP ids.
        score: the estimate's confidence.
        R: (3, 3) rotation model -> camera.
        t: (3,) mm translation model -> camera.
        time: seconds spent on the image, -1 when unknown.
    """

    scene_id: int
    im_id: int
    obj_id: int
    score: float
    R: np.ndarray
    t: np.ndarray
    time: float


def read_bop_results(path: str | Path) -> list[BopResult]:
    """The estimates of a BOP results CSV; DatasetError naming the file and line otherwise."""
    lines = read_text_file(path, DatasetError).splitlines()
    if lines and lines[0].replace(" ", "") == BOP_CSV_HEADER:
        numbered = list(enumerate(lines[1:], 2))
    else:
        numbered = list(enumerate(lines, 1))
    return [_result(line, f"{path}:{n}") for n, line in numbered if line.strip()]


def _result(line: str, where: str) -> BopResult:
    """One CSV line as a BopResult."""
    fields = line.split(",")
    if len(fields) != len(_COLUMNS):
        raise DatasetError(f"{where}: expected {len(_COLUMNS)} fields {BOP_CSV_HEADER}")
    ids = [field.strip() for field in fields[:3]]
    if not all(v.isascii() and v.isdigit() for v in ids):
        raise DatasetError(f"{where}: scene_id, im_id and obj_id must be integers >= 0")
    score, time = _floats(fields[3], 1, "score", where)[0], _floats(fields[6], 1, "time", where)[0]
    R = _floats(fields[4], 9, "R", where).reshape(3, 3)
    t = _floats(fields[5], 3, "t", where)
    return BopResult(*(int(v) for v in ids), float(score), R, t, float(time))


def _floats(text: str, count: int, name: str, where: str) -> np.ndarray:
    """``count`` finite numbers separated by spaces."""
    try:
        values = np.array([float(v) for v in text.split()], np.float64)
    except ValueError:
        values = np.zeros(0)
    if len(values) != count or not np.isfinite(values).all():
        raise DatasetError(f"{where}: {name} must be {count} finite number{'s' * (count > 1)}")
    return values
