"""Grid decoding of the raw head output into keypoint candidates (formulas in ``contract``).

Only predictors whose class-specific score passes the threshold are decoded: the score is
at most the objectness, so a comparison of the objectness logit with ``logit(conf)``
discards nearly all predictors before any sigmoid is taken. Of the rest, a predictor with
any non-finite value (a NaN or an infinity from a broken model) is dropped.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .contract import CLASS_CHANNEL, CONF_CHANNEL, NUM_KEYPOINT_CHANNELS, ModelSpec
from .keypoints import NUM_KEYPOINTS


@dataclass(frozen=True)
class GridTables:
    """Per-predictor constants of a model, in ``raw`` row order.

    Attributes:
        cells: (N, 2) float64 grid cell (column, row).
        strides: (N,) float64 px.
        anchors: (N, 2) float64 anchor (w, h) in units of the stride (1, 1 without anchors).
    """

    cells: np.ndarray
    strides: np.ndarray
    anchors: np.ndarray

    @property
    def num_predictors(self) -> int:
        return len(self.strides)


@lru_cache(maxsize=16)
def _tables(
    input_size: tuple[int, int],
    strides: tuple[int, ...],
    anchors: tuple[tuple[tuple[float, float], ...], ...] | None,
) -> GridTables:
    cells, stride_rows, anchor_rows = [], [], []
    for level, stride in enumerate(strides):
        rows, cols = input_size[0] // stride, input_size[1] // stride
        level_anchors = np.ones((1, 2)) if anchors is None else np.asarray(anchors[level]) / stride
        A = len(level_anchors)
        row, col, _ = np.meshgrid(np.arange(rows), np.arange(cols), np.arange(A), indexing="ij")
        cells.append(np.stack([col.ravel(), row.ravel()], axis=1))
        stride_rows.append(np.full(rows * cols * A, float(stride)))
        anchor_rows.append(np.tile(level_anchors, (rows * cols, 1)))
    tables = GridTables(
        np.concatenate(cells).astype(np.float64),
        np.concatenate(stride_rows),
        np.concatenate(anchor_rows).astype(np.float64),
    )
    for array in (tables.cells, tables.strides, tables.anchors):
        array.setflags(write=False)
    return tables


def grid_tables(spec: ModelSpec) -> GridTables:
    """The (cached) grid tables of a model's input size, strides and anchors."""
    anchors = None
    if spec.anchors is not None:
        anchors = tuple(tuple((float(w), float(h)) for w, h in level) for level in spec.anchors)
    return _tables(tuple(spec.input_size), tuple(int(s) for s in spec.strides), anchors)


@dataclass
class Candidates:
    """Decoded predictions that passed the score threshold.

    Attributes:
        keypoints: (M, 9, 2) float64 px in the letterboxed input (as decoded; the
            post-processor maps them to original image pixels).
        scores: (M,) float64 class-specific score (confidence x class probability).
        class_ids: (M,) int64 class index into the model's classes.
        direct: (M, D) float64 direct pose channels (D = 0 for a keypoints-only model;
            ``direct.py`` says what they mean).
    """

    keypoints: np.ndarray
    scores: np.ndarray
    class_ids: np.ndarray
    direct: np.ndarray

    def __len__(self) -> int:
        return len(self.scores)

    @classmethod
    def concatenate(cls, parts: list[Candidates]) -> Candidates:
        """All candidates of ``parts`` (keypoints in one pixel frame) as one set."""
        if len(parts) == 1:
            return parts[0]  # one pass, the usual case: no copy
        return cls(
            np.concatenate([p.keypoints for p in parts]),
            np.concatenate([p.scores for p in parts]),
            np.concatenate([p.class_ids for p in parts]),
            np.concatenate([p.direct for p in parts]),
        )


def _sigmoid(x: np.ndarray) -> np.ndarray:
    """1 / (1 + exp(-x)) written with tanh, which cannot overflow (no warnings for x << 0)."""
    return 0.5 + 0.5 * np.tanh(0.5 * x)


def _logit(p: float) -> float:
    if p <= 0.0:
        return -np.inf
    if p >= 1.0:
        return np.inf
    return float(np.log(p / (1.0 - p)))


def decode(
    raw: np.ndarray,
    tables: GridTables,
    conf: float,
    max_candidates: int = 1000,
    num_direct: int = 0,
) -> Candidates:
    """Decode one image's raw output into candidates whose score is at least ``conf``.

    Args:
        raw: (N, 19 + C + D) pre-activation head values, rows as in ``tables``.
        tables: the model's grid tables.
        conf: threshold on the class-specific score, in [0, 1].
        max_candidates: keep at most this many, the highest-scoring.
        num_direct: D, the direct pose channels after the classes (0: none).

    Returns:
        The surviving candidates, keypoints decoded only for them.
    """
    if (
        raw.ndim != 2
        or raw.shape[0] != tables.num_predictors
        or raw.shape[1] <= CLASS_CHANNEL + num_direct
    ):
        raise ValueError(
            f"raw output has shape {raw.shape}, expected ({tables.num_predictors}, 19 + C"
            + (f" + {num_direct})" if num_direct else ")")
        )
    class_end = raw.shape[1] - num_direct
    rows = np.flatnonzero(raw[:, CONF_CHANNEL] >= _logit(conf))
    selected = raw[rows].astype(np.float64)
    if not np.isfinite(selected.sum()):  # rare (a broken model): drop non-finite rows
        finite = np.isfinite(selected).all(axis=1)
        rows, selected = rows[finite], selected[finite]
    class_logits = selected[:, CLASS_CHANNEL:class_end]
    class_ids = np.argmax(class_logits, axis=1)
    best_logit = np.take_along_axis(class_logits, class_ids[:, None], axis=1)[:, 0]
    scores = _sigmoid(selected[:, CONF_CHANNEL]) * _sigmoid(best_logit)
    passed = np.flatnonzero(scores >= conf)
    if len(passed) > max_candidates:
        passed = passed[np.argsort(-scores[passed], kind="stable")[:max_candidates]]
    rows, selected = rows[passed], selected[passed]
    offsets = selected[:, :NUM_KEYPOINT_CHANNELS].reshape(-1, NUM_KEYPOINTS, 2)
    cells = tables.cells[rows][:, None, :]
    keypoints = offsets * tables.anchors[rows][:, None, :] + cells
    keypoints[:, 0] = 2.0 * _sigmoid(offsets[:, 0]) - 0.5 + cells[:, 0]
    keypoints *= tables.strides[rows][:, None, None]
    direct = selected[:, class_end:]
    return Candidates(keypoints, scores[passed], class_ids[passed].astype(np.int64), direct)
