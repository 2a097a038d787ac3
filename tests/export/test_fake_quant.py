"""Quantization-aware training: the simulated rounding is the INT8 export's, and it goes away."""

from __future__ import annotations

import numpy as np
import onnx
import torch
from onnx import numpy_helper
from torch import nn

from bislim6d.export.fake_quant import FakeQuantization, fake_quantized_weight
from bislim6d.export.quantize import quantize_int8

from .test_quantize import _tiny_model


def _on_uint8_grid(x: torch.Tensor) -> bool:
    """Whether the values of ``x`` are at most 256 evenly spaced levels that hold 0."""
    values = torch.unique(x.detach())
    steps = torch.diff(values)
    step = steps.min()
    return len(values) <= 256 and torch.allclose(steps / step, (steps / step).round(), atol=1e-3)


def test_weights_are_rounded_like_the_int8_exports(tmp_path) -> None:
    fp32, calib, _ = _tiny_model(tmp_path, images=2)
    int8 = tmp_path / "int8.onnx"
    quantize_int8(fp32, int8, calib, limit=2)
    folded = {i.name: numpy_helper.to_array(i) for i in onnx.load(str(fp32)).graph.initializer}
    graph = onnx.load(str(int8)).graph
    values = {i.name: numpy_helper.to_array(i) for i in graph.initializer}
    dequantized = {n.output[0]: n for n in graph.node if n.op_type == "DequantizeLinear"}
    compared = mismatched = 0
    for node in graph.node:
        weight = dequantized.get(node.input[1]) if node.op_type == "Conv" else None
        if weight is None or weight.input[0] not in values:
            continue
        q, scale = values[weight.input[0]].astype(np.float32), values[weight.input[1]]
        exported = q * scale.reshape(-1, *[1] * (q.ndim - 1))
        source = folded[weight.input[0].removesuffix("_quantized")]
        ours = fake_quantized_weight(torch.from_numpy(source.copy())).numpy()
        steps = np.abs(ours - exported) / scale.reshape(-1, *[1] * (q.ndim - 1))
        assert steps.max() < 1.01, node.name  # torch rounds w * (1 / scale), numpy w / scale:
        mismatched += int((steps > 0.01).sum())  # a value at a tie may go either way
        compared += steps.size
    assert compared > 10_000 and mismatched <= 1e-3 * compared


def _layers(activation: nn.Module | None) -> nn.Sequential:
    torch.manual_seed(0)
    layers = [nn.Conv2d(3, 8, 3, padding=1, bias=False), nn.BatchNorm2d(8)]
    return nn.Sequential(*layers, *([activation] if activation else [])).eval()


def test_outputs_are_rounded_once_where_the_export_rounds_them() -> None:
    x = torch.randn(2, 3, 16, 16)
    for activation in (None, nn.ReLU6(), nn.SiLU()):
        net = _layers(activation)
        plain, before = net(x), net[:2](x)  # before the activation: the widest range
        FakeQuantization(net, x)
        net.train()
        net[1].eval()  # a frozen BatchNorm: the rounding alone changes the output
        rounded = net(x)
        assert _on_uint8_grid(rounded), activation
        assert not torch.equal(rounded, plain)
        step = (before.max() - before.min()).item() / 255  # BN -> SiLU: rounded twice
        assert torch.allclose(rounded, plain, atol=1.1 * step)
    # conv -> BN -> ReLU6 is one quantized step: its BN output (with negatives) is not
    # rounded on its own, so the ReLU6's output grid starts at 0, not below
    net = _layers(nn.ReLU6())
    fake = FakeQuantization(net, x)
    assert list(fake.ranges) == [net[2]]


def test_gradients_pass_and_removal_restores_the_fp32_network() -> None:
    x = torch.randn(2, 3, 16, 16)
    net = _layers(nn.SiLU())
    plain, state = net(x).detach(), {k: v.clone() for k, v in net.state_dict().items()}
    fake = FakeQuantization(net, x)
    net.train()
    net[1].eval()  # BatchNorm statistics held, so that only the rounding comes and goes
    net(x).square().mean().backward()
    assert net[0].weight.grad is not None and net[0].weight.grad.abs().sum() > 0
    fake.remove()
    net.eval()
    assert net.state_dict().keys() == state.keys()
    assert torch.equal(net(x), plain)


def test_calibration_takes_the_range_over_every_batch() -> None:
    net = _layers(None)
    small, large = torch.randn(1, 3, 16, 16), 3 * torch.randn(1, 3, 16, 16)
    fake = FakeQuantization(net, small)
    (rounding,) = fake.ranges.values()
    alone = {}
    for name, batch in (("small", small), ("large", large)):
        fake.calibrate([batch])
        alone[name] = rounding.low, rounding.high
    fake.calibrate([small, large])
    assert rounding.low == min(alone["small"][0], alone["large"][0]) < 0
    assert rounding.high == max(alone["small"][1], alone["large"][1]) > 0
    assert alone["small"] != alone["large"] and not net.training
