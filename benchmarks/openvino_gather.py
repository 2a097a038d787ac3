"""Reproduce docs/openvino.md: OpenVINO computes a channel-permuting Gather between
convolutions with the inverse permutation.

1. Small torch modules (32 channels, N(0, 1) weights, input (1, 32, 16, 16)) exported to
   ONNX (opset 17) and run by OpenVINO's CPU plugin, against torch.
2. Optionally (``--models OLD.onnx NEW.onnx``) two bislim6d graphs on one real LM-O frame:
   the largest raw difference OpenVINO vs onnxruntime, and the cells above 0.1 confidence
   on each engine.

Usage: python benchmarks/openvino_gather.py [--models OLD.onnx NEW.onnx]
(needs torch and openvino; OLD: ``git show 7ddd7fe:models/bislim6d_lmo_n.onnx``)
"""

from __future__ import annotations

import argparse
import io
import warnings

import numpy as np
import openvino as ov
import torch
from _common import SHARED

from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.image import read_image

CHANNELS = 32
CONF_CHANNEL = 18


class _Case(torch.nn.Module):
    def __init__(self, forward, permutation: torch.Tensor) -> None:
        super().__init__()
        self.first = torch.nn.Conv2d(CHANNELS, CHANNELS, 1)
        self.second = torch.nn.Conv2d(CHANNELS, 8, 1)
        self.register_buffer("permutation", permutation)
        self.case = forward

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.case(self, x)


def _interleave() -> torch.Tensor:
    half = CHANNELS // 2
    return torch.stack([torch.arange(half), torch.arange(half) + half], 1).flatten()


CASES = {
    "x -> Gather": (lambda m, x: x.index_select(1, m.permutation), _interleave),
    "conv -> Gather": (lambda m, x: m.first(x).index_select(1, m.permutation), _interleave),
    "conv -> Gather -> conv, interleave": (
        lambda m, x: m.second(m.first(x).index_select(1, m.permutation)),
        _interleave,
    ),
    "conv -> ReLU -> Gather -> conv, interleave": (
        lambda m, x: m.second(torch.relu(m.first(x)).index_select(1, m.permutation)),
        _interleave,
    ),
    "conv -> Gather -> conv, reversal": (
        lambda m, x: m.second(m.first(x).index_select(1, m.permutation)),
        lambda: torch.arange(CHANNELS).flip(0),
    ),
    "conv -> Gather -> conv, random permutation": (
        lambda m, x: m.second(m.first(x).index_select(1, m.permutation)),
        lambda: torch.randperm(CHANNELS),
    ),
}


def openvino_output(module: torch.nn.Module, x: torch.Tensor) -> np.ndarray:
    buffer = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(module, (x,), buffer, dynamo=False, opset_version=17)
    core = ov.Core()
    return core.compile_model(core.read_model(buffer.getvalue(), b""), "CPU")([x.numpy()])[0]


def small_cases() -> None:
    torch.manual_seed(0)
    print("| case | max abs difference OpenVINO vs torch | output scale |")
    print("|---|---:|---:|")
    for name, (forward, permutation) in CASES.items():
        module = _Case(forward, permutation()).eval()
        for p in module.parameters():
            p.data.normal_()
        x = torch.randn(1, CHANNELS, 16, 16)
        got = openvino_output(module, x)
        with torch.no_grad():
            want = module(x).numpy()
            inverse = torch.argsort(module.permutation)
            as_inverse = module.second(module.first(x).index_select(1, inverse)).numpy()
        print(f"| {name} | {np.abs(got - want).max():.3g} | {np.abs(want).max():.3g} |")
        if "random" in name:
            print(f"| the same, torch with argsort(p) | {np.abs(got - as_inverse).max():.3g} | |")


def compare_models(paths: list[str]) -> None:
    frame = sorted((SHARED / "data" / "lmo" / "test" / "000002" / "rgb").glob("*.png"))[0]
    for path in paths:
        estimator = PoseEstimator(path, camera=np.eye(3), threads=2)
        x = estimator.preprocess(read_image(frame))[0]
        onnxruntime_raw = estimator.session.run(None, {"images": x})[0]
        openvino_raw = ov.Core().compile_model(path, "CPU")([x])[0]

        def confident(raw: np.ndarray) -> int:
            return int((1 / (1 + np.exp(-raw[0, :, CONF_CHANNEL])) > 0.1).sum())

        largest = np.abs(openvino_raw - onnxruntime_raw).max()
        print(
            f"{path}: max |OpenVINO - onnxruntime| {largest:.3g};"
            f" cells above 0.1 confidence: onnxruntime {confident(onnxruntime_raw)},"
            f" OpenVINO {confident(openvino_raw)}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="*", default=[])
    args = parser.parse_args()
    small_cases()
    compare_models(args.models)


if __name__ == "__main__":
    main()
