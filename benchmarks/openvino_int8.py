"""OpenVINO's own INT8 path (NNCF post-training quantisation) for the shipped nano.

Quantises the nano shipped until 2026-12-22 (``models/bislim6d_lmo_n.onnx`` at
``_common.NANO_COMMIT``, read from git) with NNCF (``pip install nncf``; not a
dependency of bislim6d): MinMax statistics on the 50 real ``splits/train_blocks.txt``
frames, the ``mixed`` preset by default (symmetric weights, asymmetric activations;
``--preset performance``: symmetric both), the heads' 1x1
convs kept in fp32 as ``bislim6d export --int8`` keeps them, saved as OpenVINO IR in a
temporary folder. Then scores on LM-O val_blocks (``bislim6d eval`` with
``--max-per-class 1`` and the BOP19 targets) and times the network alone (one real
640x480 frame, alternating rounds, medians):

- onnxruntime fp32 and the shipped onnxruntime INT8 file,
- OpenVINO f32 and bf16 on the fp32 file, and OpenVINO on the NNCF file with the layers
  left in float in f32 and in bf16 (bf16 runs as f32 on CPUs without bf16 units).

Writes ``benchmarks/results/NAME.{md,json}`` (``--name``, default ``openvino_int8``),
headed by the CPU it ran on: INT8 and bf16 speed and INT8 arithmetic depend on the CPU's
instruction sets.

Usage: python benchmarks/openvino_int8.py [--threads 2] [--rounds 6] [--preset mixed]
    [--name openvino_int8]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
from _common import (
    LMO,
    add_results_option,
    alternating_medians,
    calibration_folder,
    nano_model,
    score_val_blocks,
    write_results,
)

from bislim6d.export.quantize import excluded_nodes
from bislim6d.runtime.benchmark import machine_info
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.image import read_image
from bislim6d.runtime.model import session_options
from bislim6d.runtime.openvino_backend import OpenVinoSession


def nncf_quantize(fp32: Path, out: Path, calibration: Path, preset: str) -> Path:
    """Write ``out`` (.xml + .bin), NNCF's INT8 of ``fp32`` with its head convs in fp32;
    ``preset``: mixed or performance (NNCF's QuantizationPreset)."""
    try:
        import nncf
        import openvino as ov
    except ImportError:
        raise SystemExit(
            "this benchmark needs NNCF and OpenVINO: pip install nncf openvino"
        ) from None
    proto = onnx.load(fp32)
    op_types = {node.name: node.op_type for node in proto.graph.node}
    head_convs = [name for name in excluded_nodes(proto) if op_types[name] == "Conv"]
    estimator = PoseEstimator(fp32, camera=np.eye(3))
    tensors = [estimator.preprocess(read_image(p))[0] for p in sorted(calibration.iterdir())]
    quantized = nncf.quantize(
        ov.Core().read_model(str(fp32)),
        nncf.Dataset(tensors),
        preset=nncf.QuantizationPreset(preset),
        subset_size=len(tensors),
        ignored_scope=nncf.IgnoredScope(names=head_convs),
    )
    ov.save_model(quantized, str(out))
    return out


def measured_cases(args: argparse.Namespace, work: Path) -> list[dict]:
    """One row per case: median network ms on one real frame and the val_blocks rates."""
    calibration = calibration_folder(work, "train_blocks.txt")
    fp32, ort_int8 = nano_model(work), nano_model(work, int8=True)
    nncf_file = nncf_quantize(fp32, work / "bislim6d_lmo_n_nncf.xml", calibration, args.preset)
    cases = {  # name: (file, backend, OpenVINO's precision for what stays in float)
        "onnxruntime fp32": (fp32, "onnxruntime", "f32"),  # onnxruntime ignores it
        "onnxruntime INT8 (shipped file)": (ort_int8, "onnxruntime", "f32"),
        "OpenVINO f32": (fp32, "openvino", "f32"),
        "OpenVINO bf16": (fp32, "openvino", "bf16"),
        "OpenVINO NNCF INT8, f32 elsewhere": (nncf_file, "openvino", "f32"),
        "OpenVINO NNCF INT8, bf16 elsewhere": (nncf_file, "openvino", "bf16"),
    }
    options = session_options(args.threads)
    sessions = {
        name: ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        if backend == "onnxruntime"
        else OpenVinoSession(path, args.threads, precision)
        for name, (path, backend, precision) in cases.items()
    }
    frame = read_image(LMO / "test" / "000002" / "rgb" / "000102.png")
    feed = {"images": PoseEstimator(fp32, camera=np.eye(3)).preprocess(frame)[0]}
    medians = alternating_medians(sessions, feed, args.rounds)
    rows = []
    for name, (path, backend, precision) in cases.items():
        row = {"case": name, "network_ms": medians[name]}
        row |= score_val_blocks(
            path, args.threads, backend=backend, precision=precision, refine="none"
        )
        rows.append(row)
        print(row, flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=6)
    parser.add_argument("--preset", choices=("mixed", "performance"), default="mixed")
    parser.add_argument("--name", default="openvino_int8", help="results file name")
    add_results_option(parser)
    args = parser.parse_args()
    machine = machine_info()
    with tempfile.TemporaryDirectory(prefix="bislim6d_nncf_") as tmp:
        rows = measured_cases(args, Path(tmp))
    lines = [
        "# OpenVINO's INT8 (NNCF) on the shipped nano",
        "",
        f"`python benchmarks/openvino_int8.py --threads {args.threads} --rounds "
        f"{args.rounds} --preset {args.preset} --name {args.name}` (NNCF, heads in fp32, "
        "calibrated on the 50 train_blocks frames). Accuracy on LM-O val_blocks (means over "
        "the 8 objects, %; the shipped file's val_blocks figures are inflated, see "
        "models/history.md, so read the differences); network ms on one real 640x480 frame.",
        "",
        f"CPU: {machine['cpu']}, {machine['cores']} cores, instruction sets "
        f"{', '.join(machine['isa']) or 'none of note'}; onnxruntime {machine['onnxruntime']}, "
        f"{machine['date']}.",
        "",
        "| case | network ms | recall | 2D proj 5 px | ADD(-S) 0.1 d | 5cm5deg |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    lines += [
        f"| {r['case']} | {r['network_ms']:.1f} | {r['recall']:.1f} | {r['proj_5px']:.1f} | "
        f"{r['add_s_01d']:.1f} | {r['5cm5deg']:.1f} |"
        for r in rows
    ]
    record = {"threads": args.threads, "rounds": args.rounds, "preset": args.preset,
              "machine": machine, "rows": rows}  # fmt: skip
    write_results(args.name, record, lines, args.out)


if __name__ == "__main__":
    main()
