"""Quantization-aware training: the INT8 export's rounding, simulated in the training network.

``bislim6d export --int8`` (export/quantize.py) turns a trained fp32 network into onnxruntime's
QDQ U8S8 graph: int8 weights, symmetric per output channel, and uint8 activations with a
MinMax range per tensor; the heads stay fp32. A network trained in fp32 meets that rounding
only at export, and on the pretrained EfficientNet-Lite backbone it loses about 3 ADD(-S)
points there (benchmarks/results/int8_calibration_lite0_56.md). ``FakeQuantization`` puts
the same rounding into the forward pass while training (straight-through gradients), so the
weights learn to live with it; the export is unchanged (the checkpoint holds plain fp32
weights and is quantized and calibrated as before).

What is rounded, by module, following the QDQ graph that onnxruntime builds:

* every Conv2d weight outside ``skip`` (the heads): int8 in [-127, 127], one scale per
  output channel (max |w| / 127). Quantizing the raw weight per channel equals quantizing
  the BatchNorm-folded weight per channel, since folding scales each output channel;
* the output of each Conv2d, BatchNorm2d, activation, residual MBConv (its add) and BiFPN
  fusion outside ``skip``, as uint8 over the min/max (with 0) of the training batches, except
  where the output feeds a BatchNorm (folded into the conv) or a ReLU/ReLU6 (onnxruntime
  drops those and clips by the quantization range instead).

Which outputs feed what is found once, by a probe forward pass that records the tensors
each module receives and returns. A module called more than once per pass (an MBConv's
ReLU6 serves its expand and its depthwise conv) keeps one range over all its calls, where
the export has one per tensor, so its simulated steps are coarser than the export's there.
The network's state_dict is not touched (no new parameters or buffers), so checkpoints
stay loadable by a plain network.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch
from torch import nn

from .nn.blocks import WeightedFusion
from .nn.efficientnet import MBConv

#: modules whose output is a tensor of the exported graph (before the fusions below)
_ACTIVATIONS = (nn.ReLU, nn.ReLU6, nn.SiLU, nn.Hardswish, nn.LeakyReLU, nn.Sigmoid)
#: modules that consume a producer's output inside the same quantized step
_FUSING = (nn.BatchNorm2d, nn.ReLU, nn.ReLU6)
_WEIGHT_LEVELS = 127  # symmetric int8 weights: [-127, 127]
_ACTIVATION_LEVELS = 255  # uint8 activations


def fake_quantized_weight(weight: torch.Tensor) -> torch.Tensor:
    """``weight`` (C_out, C_in / g, kh, kw) rounded to int8 per output channel
    (symmetric, scale max |w| / 127); straight-through gradient."""
    amax = weight.detach().abs().amax(dim=(1, 2, 3)).clamp_min(1e-12)
    scale = (amax / _WEIGHT_LEVELS).float()
    zero = torch.zeros_like(scale, dtype=torch.int32)
    return torch.fake_quantize_per_channel_affine(
        weight, scale, zero, 0, -_WEIGHT_LEVELS, _WEIGHT_LEVELS
    )


class ActivationRange:
    """The uint8 range of one activation: its min and max (with 0) over every batch seen
    while training, as the export's MinMax calibration takes them over its images; rounds
    tensors to it."""

    def __init__(self) -> None:
        self.low: float | None = None
        self.high: float | None = None

    def observe(self, x: torch.Tensor) -> None:
        low = min(float(x.detach().min()), 0.0)
        high = max(float(x.detach().max()), 0.0)
        if self.low is None:
            self.low, self.high = low, high
        else:
            self.low, self.high = min(self.low, low), max(self.high, high)

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        if self.low is None or self.high - self.low <= 0:
            return x
        scale = (self.high - self.low) / _ACTIVATION_LEVELS
        zero_point = min(_ACTIVATION_LEVELS, max(0, round(-self.low / scale)))
        rounded = torch.fake_quantize_per_tensor_affine(
            x.float(), scale, zero_point, 0, _ACTIVATION_LEVELS
        )
        return rounded.to(x.dtype)


def _producers(model: nn.Module, skip: set[int]) -> list[nn.Module]:
    """The modules whose output the QDQ graph quantizes, outside the skipped subtrees."""
    found = []
    for module in _modules_outside(model, skip):
        if isinstance(module, MBConv):
            if module.residual:
                found.append(module)
        elif isinstance(module, (nn.Conv2d, nn.BatchNorm2d, WeightedFusion, *_ACTIVATIONS)):
            found.append(module)
    return found


def _modules_outside(model: nn.Module, skip: set[int]) -> Iterable[nn.Module]:
    """``model`` and its submodules, but not those whose id is in ``skip`` nor theirs."""
    stack = [model]
    while stack:
        module = stack.pop()
        if id(module) in skip:
            continue
        yield module
        stack.extend(module.children())


def _unfused(model: nn.Module, producers: list[nn.Module], example: torch.Tensor) -> list:
    """The producers whose output no fusing module consumes, by one probe forward pass."""
    outputs: dict[int, torch.Tensor] = {}  # id(module) -> its output
    fused_inputs: list[torch.Tensor] = []  # held, so that no tensor id is reused
    handles = [
        m.register_forward_hook(lambda m, _i, out: outputs.__setitem__(id(m), out))
        for m in producers
    ]
    handles += [
        m.register_forward_pre_hook(lambda _m, inputs: fused_inputs.append(inputs[0]))
        for m in model.modules()
        if isinstance(m, _FUSING)
    ]
    was_training = model.training
    try:
        model.eval()
        with torch.no_grad():
            model(example)
    finally:
        model.train(was_training)
        for handle in handles:
            handle.remove()
    fused = {id(t) for t in fused_inputs}
    return [m for m in producers if id(m) in outputs and id(outputs[id(m)]) not in fused]


class FakeQuantization:
    """Simulated INT8 export in ``model``'s forward pass until ``remove()``.

    Args:
        model: the training network (modified in place: hooks and conv forwards).
        example: an input batch (B, 3, H, W) for the probe pass (its values do not matter).
        skip: subtrees left in fp32 (the heads, as the export leaves them).
    """

    def __init__(
        self,
        model: nn.Module,
        example: torch.Tensor,
        skip: Iterable[nn.Module] = (),
    ) -> None:
        self.model = model
        self.calibrating = False
        skipped = {id(m) for m in skip}
        producers = _producers(model, skipped)
        self.ranges: dict[nn.Module, ActivationRange] = {
            m: ActivationRange() for m in _unfused(model, producers, example)
        }
        self.handles = [m.register_forward_hook(self._round_output) for m in self.ranges]
        self.convs = [m for m in _modules_outside(model, skipped) if isinstance(m, nn.Conv2d)]
        for conv in self.convs:
            conv.forward = _quantized_conv_forward(conv)

    def _round_output(self, module: nn.Module, _inputs, output: torch.Tensor) -> torch.Tensor:
        rounding = self.ranges[module]
        if self.model.training or self.calibrating or rounding.low is None:
            rounding.observe(output)
        return rounding(output)

    @torch.no_grad()
    def calibrate(self, batches: Iterable[torch.Tensor]) -> None:
        """Set the activation ranges to the min/max over ``batches`` (B, 3, H, W), in eval
        mode, as the export's MinMax calibration does over its images."""
        for rounding in self.ranges.values():
            rounding.low = rounding.high = None
        was_training, self.calibrating = self.model.training, True
        try:
            self.model.eval()
            for batch in batches:
                self.model(batch)
        finally:
            self.calibrating = False
            self.model.train(was_training)

    def remove(self) -> None:
        """Back to the plain fp32 forward pass."""
        for handle in self.handles:
            handle.remove()
        for conv in self.convs:
            del conv.forward
        self.handles, self.convs = [], []


def _quantized_conv_forward(conv: nn.Conv2d):
    def forward(x: torch.Tensor) -> torch.Tensor:
        return conv._conv_forward(x, fake_quantized_weight(conv.weight), conv.bias)

    return forward
