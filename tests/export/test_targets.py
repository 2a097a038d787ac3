"""Target assignment and the torch decoder's agreement with the runtime's."""

from __future__ import annotations

import numpy as np
import torch

from bislim6d.export.decode import decode_keypoints, predictor_grid
from bislim6d.export.targets import assign_targets
from bislim6d.runtime.contract import ModelSpec
from bislim6d.runtime.decode import decode, grid_tables

STRIDES = (8, 16, 32)
INPUT = (64, 96)


def _spec(anchors=None) -> ModelSpec:
    return ModelSpec(
        ["a"], [1], np.zeros((1, 9, 3)), np.ones(1), [False], INPUT, list(STRIDES), anchors
    )


def test_torch_decoder_matches_the_runtime_decoder() -> None:
    anchors = [[(8, 8), (20, 12)], [(30, 30), (40, 20)], [(60, 60), (90, 40)]]
    for spec in (_spec(), _spec(anchors)):
        grid = predictor_grid(INPUT, STRIDES, spec.num_anchors, spec.anchors)
        raw = np.random.default_rng(0).normal(size=(spec.num_predictors, 20)).astype(np.float32)
        raw[:, 18:] = 10.0  # every predictor passes the runtime's threshold
        ours = decode_keypoints(
            torch.from_numpy(raw[:, :18]).double(),
            grid.cell.double(),
            grid.stride.double(),
            grid.anchor.double(),
        )
        theirs = decode(raw, grid_tables(spec), conf=0.0, max_candidates=10**6)
        np.testing.assert_allclose(ours.numpy(), theirs.keypoints, atol=1e-9)


def _object_at(cx: float, cy: float, size: float) -> np.ndarray:
    kp = np.zeros((9, 2))
    kp[0] = (cx, cy)
    kp[1:] = (cx, cy) + np.random.default_rng(0).uniform(-size / 2, size / 2, (8, 2))
    kp[1], kp[2] = (cx - size / 2, cy - size / 2), (cx + size / 2, cy + size / 2)
    return kp


def test_an_object_goes_to_its_centroid_cell_and_the_nearest_neighbours() -> None:
    grid = predictor_grid(INPUT, STRIDES)
    kp = _object_at(19.0, 43.0, 40.0)  # stride 8: cell (2, 5), in the left/top half of it
    t = assign_targets([kp[None]], [np.array([0])], grid, STRIDES, INPUT)
    cols = INPUT[1] // 8
    level0 = {int(p) for p in t.predictor if p < grid.level_offsets[1]}
    assert level0 == {5 * cols + 2, 5 * cols + 1, 4 * cols + 2}
    assert (t.keypoints == torch.tensor(kp, dtype=torch.float32)).all()
    assert (t.class_id == 0).all() and (t.batch_index == 0).all()


def test_small_objects_go_to_the_fine_level_and_large_ones_to_coarse_levels() -> None:
    grid = predictor_grid((256, 256), STRIDES)
    small = assign_targets(
        [_object_at(100, 100, 20)[None]], [np.array([0])], grid, STRIDES, (256, 256)
    )
    large = assign_targets(
        [_object_at(100, 100, 200)[None]], [np.array([0])], grid, STRIDES, (256, 256)
    )
    assert all(p < grid.level_offsets[1] for p in small.predictor)
    assert all(p >= grid.level_offsets[1] for p in large.predictor)


def test_objects_centred_outside_the_input_are_not_assigned() -> None:
    grid = predictor_grid(INPUT, STRIDES)
    t = assign_targets([_object_at(-5.0, 10.0, 20)[None]], [np.array([0])], grid, STRIDES, INPUT)
    assert len(t) == 0
