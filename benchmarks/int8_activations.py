"""Does INT8 pay off on the nano when its SiLUs become ReLU or HardSwish? Network time only.

Builds bislim n with the shipped model's classes, input size (480x640) and heads (on
CSPDarknet, the nano shipped until 2026-12-22; with ``--backbone``, the same neck and
heads on another backbone, such as the shipped model's efficientnet-lite0) once per
activation (``activation:`` in a training config), exports it to ONNX, quantises it as
``bislim6d export --int8`` does (QDQ, uint8 activations, int8 per-channel weights,
MinMax calibration on the 50 real ``splits/train_blocks.txt`` frames, head convs in fp32)
and times fp32 and INT8 of every activation with onnxruntime in alternating rounds on
one real LM-O frame. The networks are untrained (seeded initialisation): this measures
speed only, which does not depend on the weights' values. A pretrained backbone keeps
its own activation (EfficientNet-Lite's ReLU6): the option swaps the neck's and heads'.
Writes ``benchmarks/results/int8_activations.{md,json}`` (``int8_activations_BACKBONE``
for another backbone; ``--name`` for another name, e.g. another CPU's run).

Usage: python benchmarks/int8_activations.py [--backbone efficientnet-lite0] [--threads 2]
[--rounds 6] [--out DIR] [--name NAME]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import onnxruntime as ort
import torch
from _common import (
    REPO,
    add_results_option,
    alternating_medians,
    calibration_folder,
    cpu_label,
    write_results,
)

from bislim6d.export.nn.blocks import ACTIVATIONS
from bislim6d.export.nn.model import BACKBONES, NetworkConfig, PoseNet
from bislim6d.export.onnx_export import export_onnx
from bislim6d.export.quantize import quantize_int8
from bislim6d.runtime.benchmark import machine_info
from bislim6d.runtime.contract import ModelSpec
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.image import read_image
from bislim6d.runtime.model import session_options

SHIPPED = REPO / "models" / "bislim6d_lmo_lite0_dev100.onnx"  # only its classes and input size


def export_variant(
    spec: ModelSpec, backbone: str, activation: str, work: Path, calibration: Path
) -> tuple[Path, Path]:
    """(fp32, INT8) ONNX files of the network ``spec`` describes on ``backbone``, with
    ``activation``."""
    torch.manual_seed(0)
    config = NetworkConfig(
        "bislim",
        "n",
        len(spec.obj_ids),
        backbone=backbone,
        direct=spec.direct_pose is not None,  # the heads' channels as the shipped model's
        activation=activation,
    )
    fp32, int8 = work / f"{activation}.onnx", work / f"{activation}_int8.onnx"
    export_onnx(PoseNet(config).eval(), spec, fp32)
    quantize_int8(fp32, int8, calibration, limit=50)
    return fp32, int8


def timed_activations(args: argparse.Namespace, work: Path) -> list[dict]:
    """One row per activation: median fp32 and INT8 network ms on one real frame."""
    calibration = calibration_folder(work, "train_blocks.txt")
    shipped = PoseEstimator(SHIPPED, camera=np.eye(3), refine="none")
    options = session_options(args.threads)
    sessions = {}
    for activation in ACTIVATIONS:
        files = export_variant(shipped.spec, args.backbone, activation, work, calibration)
        for precision, path in zip(("fp32", "int8"), files, strict=True):
            sessions[activation, precision] = ort.InferenceSession(
                str(path), options, providers=["CPUExecutionProvider"]
            )
    first = sorted(calibration.iterdir())[0]
    frame = {"images": shipped.preprocess(read_image(first))[0]}
    medians = alternating_medians(sessions, frame, args.rounds)
    return [
        {
            "activation": activation,
            "fp32_ms": medians[activation, "fp32"],
            "int8_ms": medians[activation, "int8"],
            "speedup": medians[activation, "fp32"] / medians[activation, "int8"],
        }
        for activation in ACTIVATIONS
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backbone", choices=BACKBONES, default="cspdarknet")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=6)
    add_results_option(parser)
    parser.add_argument("--name", help="results file name [int8_activations(_BACKBONE)]")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bislim6d_int8_act_") as tmp:
        rows = timed_activations(args, Path(tmp))
    default_backbone = args.backbone == "cspdarknet"
    option = "" if default_backbone else f" --backbone {args.backbone}"
    option += f" --name {args.name}" if args.name else ""
    network = f"bislim n on {args.backbone} with the shipped model's heads"
    lines = [
        "# INT8 on the nano with SiLU, ReLU or HardSwish (onnxruntime, network only, "
        f"{cpu_label()})",
        "",
        f"`python benchmarks/int8_activations.py{option} --threads {args.threads} --rounds "
        f"{args.rounds}`: {network} (untrained) at 640x480, one real LM-O frame, "
        "alternating rounds, medians.",
        "",
        "| activation | fp32 ms | INT8 ms | INT8 vs fp32 |",
        "|---|---:|---:|---:|",
    ]
    lines += [
        f"| {r['activation']} | {r['fp32_ms']:.1f} | {r['int8_ms']:.1f} | {r['speedup']:.2f}x |"
        for r in rows
    ]
    record = {
        "backbone": args.backbone,
        "threads": args.threads,
        "rounds": args.rounds,
        "rows": rows,
        "machine": machine_info(),
    }
    name = "int8_activations" if default_backbone else f"int8_activations_{args.backbone}"
    write_results(args.name or name, record, lines, args.out)


if __name__ == "__main__":
    main()
