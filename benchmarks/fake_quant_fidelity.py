"""How closely quantization-aware training's simulated rounding follows onnxruntime's INT8.

Quantizes a checkpoint's fp32 export as ``bislim6d export --int8`` does (MinMax, on the 50
real LM-O ``splits/train_blocks.txt`` frames), sets ``FakeQuantization``'s activation
ranges on the same frames, and compares the raw outputs of the fp32 network, the INT8
graph and the simulation on those frames: the mean absolute error of INT8 and of the
simulation against fp32, and the correlation of the two errors, for the keypoint and the
confidence channels. Writes ``benchmarks/results/NAME.{md,json}`` (default
fake_quant_fidelity).

Usage: python benchmarks/fake_quant_fidelity.py CHECKPOINT.pt MODEL.onnx [--name NAME] [--out DIR]
       (MODEL.onnx: the checkpoint's fp32 export, ``bislim6d export CHECKPOINT.pt``)
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import torch
from _common import add_results_option, calibration_folder, cpu_label, write_results

from bislim6d.export.checkpoint import load_checkpoint, model_from_checkpoint
from bislim6d.export.fake_quant import FakeQuantization
from bislim6d.export.quantize import calibration_images, calibration_inputs, quantize_int8
from bislim6d.runtime.contract import INPUT_NAME, NUM_BOX_CHANNELS, OUTPUT_NAME
from bislim6d.runtime.model import load_model

CHANNELS = {"keypoints": slice(0, NUM_BOX_CHANNELS - 1), "confidence": NUM_BOX_CHANNELS - 1}


def raw_outputs(args: argparse.Namespace) -> dict[str, np.ndarray]:
    """Raw outputs (N, P, channels) of fp32, INT8 and the simulation on the calibration frames."""
    with tempfile.TemporaryDirectory() as tmp:
        calib = calibration_folder(Path(tmp), "train_blocks.txt")
        int8 = Path(tmp) / "int8.onnx"
        quantize_int8(args.model, int8, calib, limit=50)
        frames = list(calibration_inputs(args.model, calibration_images(calib, 50))[1])
        outputs = {"fp32": onnx_outputs(args.model, frames), "int8": onnx_outputs(int8, frames)}
    network = model_from_checkpoint(load_checkpoint(args.checkpoint))
    simulation = FakeQuantization(network, torch.from_numpy(frames[0]), skip=[network.head])
    simulation.calibrate(torch.from_numpy(f) for f in frames)
    with torch.no_grad():
        simulated = [network(torch.from_numpy(f)).numpy() for f in frames]
    outputs["simulated"] = np.concatenate(simulated)
    return outputs


def onnx_outputs(path: Path, frames: list[np.ndarray]) -> np.ndarray:
    """raw (N, P, channels) of an ONNX model, one (1, 3, H, W) frame at a time."""
    session, _ = load_model(path)
    return np.concatenate([session.run([OUTPUT_NAME], {INPUT_NAME: f})[0] for f in frames])


def comparison(outputs: dict[str, np.ndarray]) -> dict[str, dict[str, float]]:
    rows = {}
    for name, channels in CHANNELS.items():
        int8_error = (outputs["int8"] - outputs["fp32"])[..., channels].ravel()
        simulated_error = (outputs["simulated"] - outputs["fp32"])[..., channels].ravel()
        rows[name] = {
            "int8_vs_fp32": float(np.abs(int8_error).mean()),
            "simulated_vs_fp32": float(np.abs(simulated_error).mean()),
            "int8_vs_simulated": float(np.abs(int8_error - simulated_error).mean()),
            "correlation": float(np.corrcoef(int8_error, simulated_error)[0, 1]),
        }
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("model", type=Path)
    parser.add_argument("--name", default="fake_quant_fidelity")
    add_results_option(parser)
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = comparison(raw_outputs(args))
    name = f" --name {args.name}" if args.name != "fake_quant_fidelity" else ""
    lines = [
        f"# Simulated INT8 rounding against onnxruntime INT8 ({cpu_label()})",
        "",
        f"`python benchmarks/fake_quant_fidelity.py {args.checkpoint} {args.model}{name}`: "
        "raw outputs on the 50 real train_blocks frames (which both calibrations used); "
        "mean absolute differences in raw output units.",
        "",
        "| channels | INT8 - fp32 | simulated - fp32 | INT8 - simulated | correlation |",
        "|---|---:|---:|---:|---:|",
    ]
    for channel, r in rows.items():
        lines.append(
            f"| {channel} | {r['int8_vs_fp32']:.4f} | {r['simulated_vs_fp32']:.4f} "
            f"| {r['int8_vs_simulated']:.4f} | {r['correlation']:.3f} |"
        )
    data = {"checkpoint": str(args.checkpoint), "model": str(args.model), "rows": rows}
    write_results(args.name, data, lines, args.out)


if __name__ == "__main__":
    main()
