"""Torch twin of the runtime's decoding (``bislim6d.runtime.contract``), differentiable.

The training loss needs decoded keypoints with gradients; the formulas are the ones the
contract states, and ``tests/export`` checks this against the runtime's numpy decoder.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from bislim6d.runtime.keypoints import NUM_KEYPOINTS


@dataclass
class PredictorGrid:
    """Per-predictor constants for one input size, in ``raw`` order.

    Attributes:
        cell: (N, 2) grid cell (x, y) of each predictor.
        stride: (N,) its stride in px.
        anchor: (N, 2) its anchor (w, h) in strides; ones when anchor-free.
        level_offsets: index in ``raw`` where each level starts (len = levels + 1).
        shapes: (rows, cols) per level.
    """

    cell: torch.Tensor
    stride: torch.Tensor
    anchor: torch.Tensor
    level_offsets: list[int]
    shapes: list[tuple[int, int]]


def predictor_grid(
    input_size: tuple[int, int],
    strides: tuple[int, ...],
    num_anchors: int = 1,
    anchors: list[list[tuple[float, float]]] | None = None,
) -> PredictorGrid:
    """Build the predictor table for an (H, W) input; anchors are in px (contract)."""
    H, W = input_size
    cells, strides_out, anchors_out, offsets, shapes = [], [], [], [0], []
    for level, s in enumerate(strides):
        rows, cols = H // s, W // s
        gy, gx = torch.meshgrid(torch.arange(rows), torch.arange(cols), indexing="ij")
        cell = torch.stack([gx, gy], dim=-1).reshape(-1, 1, 2).expand(-1, num_anchors, 2)
        if anchors is None:
            anchor = torch.ones(num_anchors, 2)
        else:
            anchor = torch.tensor(anchors[level], dtype=torch.float32) / s
        cells.append(cell.reshape(-1, 2).float())
        anchors_out.append(anchor.expand(rows * cols, num_anchors, 2).reshape(-1, 2))
        strides_out.append(torch.full((rows * cols * num_anchors,), float(s)))
        offsets.append(offsets[-1] + rows * cols * num_anchors)
        shapes.append((rows, cols))
    return PredictorGrid(
        torch.cat(cells), torch.cat(strides_out), torch.cat(anchors_out), offsets, shapes
    )


def decode_keypoints(
    raw_keypoints: torch.Tensor, cell: torch.Tensor, stride: torch.Tensor, anchor: torch.Tensor
) -> torch.Tensor:
    """Decode keypoint channels to input pixels.

    Args:
        raw_keypoints: (P, 18) raw channels 0..17 of P predictors.
        cell: (P, 2), stride: (P,), anchor: (P, 2) from PredictorGrid.

    Returns:
        (P, 9, 2) keypoints in input pixels.
    """
    r = raw_keypoints.reshape(-1, NUM_KEYPOINTS, 2)
    centroid = 2.0 * torch.sigmoid(r[:, :1]) - 0.5 + cell[:, None]
    corners = r[:, 1:] * anchor[:, None] + cell[:, None]
    return torch.cat([centroid, corners], dim=1) * stride[:, None, None]
