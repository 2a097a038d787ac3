"""The FLOP counter against hand computations."""

from __future__ import annotations

from torch import nn

from bislim6d.export.nn.flops import conv_flops, count_flops


def test_single_conv_matches_hand_count() -> None:
    # 3 -> 8 channels, 3x3, stride 2, padding 1 on 32 x 32: a 16 x 16 output.
    model = nn.Sequential(nn.Conv2d(3, 8, 3, 2, 1, bias=True))
    count = count_flops(model, (32, 32))
    multiply_adds = 8 * 3 * 3 * 3 * 16 * 16
    assert count.conv_flops == 2 * multiply_adds + 8 * 16 * 16
    assert count.params == 8 * 3 * 3 * 3 + 8
    assert count.depthwise_flops == 0


def test_groups_and_non_square_inputs() -> None:
    stem = nn.Conv2d(3, 16, 1, bias=False)
    depthwise = nn.Conv2d(16, 16, 5, 1, 2, groups=16, bias=False)
    grouped = nn.Conv2d(16, 32, 1, groups=4, bias=False)
    count = count_flops(nn.Sequential(stem, depthwise, grouped), (24, 40))
    dw = 2 * 16 * 1 * 25 * 24 * 40
    assert count.depthwise_flops == dw
    assert count.conv_flops == 2 * 16 * 3 * 24 * 40 + dw + 2 * 32 * 4 * 24 * 40
    assert conv_flops(grouped, (24, 40)) == 2 * 32 * 4 * 24 * 40
