"""Counting a network's parameters and convolution FLOPs for one input size.

FLOPs are counted from the convolutions actually run by a forward pass (hooks on every
``nn.Conv2d``): a k x k conv with Cin inputs, Cout outputs and g groups producing an
Hout x Wout map costs ``2 * Cout * (Cin / g) * k_h * k_w * Hout * Wout`` FLOPs (one
multiply and one add per weight per output pixel), plus ``Cout * Hout * Wout`` for a bias.
Not counted: batch norm (folded into the convs at export), activations, the element-wise
adds and scalings of residuals and weighted fusions, pooling, upsampling, concatenation,
reshapes and channel shuffles; for these networks they are a few percent of the conv
FLOPs but, being memory-bound, can take a larger share of the time.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from .model import count_parameters


@dataclass(frozen=True)
class FlopCount:
    """Cost of one forward pass of one image.

    Attributes:
        params: trainable parameters.
        conv_flops: FLOPs of all convolutions (see the module docstring).
        depthwise_flops: the part of ``conv_flops`` in depthwise convs (groups == Cin).
    """

    params: int
    conv_flops: int
    depthwise_flops: int

    @property
    def gflops(self) -> float:
        return self.conv_flops / 1e9


def conv_flops(conv: nn.Conv2d, output_hw: tuple[int, int]) -> int:
    """FLOPs of one image through ``conv`` producing an (Hout, Wout) map."""
    k_h, k_w = conv.kernel_size
    pixels = output_hw[0] * output_hw[1]
    flops = 2 * conv.out_channels * (conv.in_channels // conv.groups) * k_h * k_w * pixels
    return flops + (conv.out_channels * pixels if conv.bias is not None else 0)


def count_flops(model: nn.Module, input_size: tuple[int, int]) -> FlopCount:
    """Parameters and conv FLOPs of ``model`` on one (3, H, W) input (run once, in eval mode)."""
    totals = {"all": 0, "depthwise": 0}

    def hook(conv: nn.Conv2d, _inputs, output: torch.Tensor) -> None:
        flops = conv_flops(conv, tuple(output.shape[-2:]))
        totals["all"] += flops
        if conv.groups > 1 and conv.groups == conv.in_channels:
            totals["depthwise"] += flops

    handles = [m.register_forward_hook(hook) for m in model.modules() if isinstance(m, nn.Conv2d)]
    was_training = model.training
    try:
        with torch.no_grad():
            model.eval()(torch.zeros(1, 3, *input_size))
    finally:
        for handle in handles:
            handle.remove()
        model.train(was_training)
    return FlopCount(count_parameters(model), totals["all"], totals["depthwise"])
