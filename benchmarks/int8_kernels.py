"""INT8 weight formats against onnxruntime's x86 kernels: why INT8 scores depend on the CPU.

Each weight format of ``export/quantize.py`` (``s8``: what the export writes; ``s8-7bit``;
``u8``) is made from one fp32 file as ``bislim6d export --int8`` does (MinMax, the 50 real
``train_blocks`` frames; ``--calib-count``: the first N) and run two ways:

* **fused**: onnxruntime as bislim6d runs it (graph optimisations on: QLinearConv and the
  other integer kernels of this CPU);
* **exact**: the QDQ graph unfused (optimisations off: DequantizeLinear -> fp32 op ->
  QuantizeLinear), the integer arithmetic the graph defines, which a CPU with VNNI
  computes up to rounding.

Reported per format: the largest raw-output difference between the two over calibration
frames (small where the kernels only round differently; large where they saturate, as
onnxruntime's U8S8 kernels add pairs of u8 x s8 products in 16 bits on x86 CPUs without
VNNI), and unless ``--no-score``
the val_blocks scores of each way (``bislim6d eval ... --max-per-class 1``; ``--conf``).
Writes ``benchmarks/results/NAME.{md,json}`` (default int8_kernels).

Usage: python benchmarks/int8_kernels.py [--fp32 FILE] [--weights s8 s8-7bit u8]
       [--threads 2] [--conf 0.25] [--no-score] [--name NAME]
(``--fp32`` default: the recipe's fp32 file, ``git show b2aa8cf:models/bislim6d_lmo_lite0.onnx``.)
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np
import onnxruntime as ort
from _common import (
    REPO,
    add_results_option,
    calibration_folder,
    cpu_label,
    git_file,
    val_blocks_scores,
    write_results,
)

from bislim6d.export.quantize import WEIGHT_FORMATS, quantize_int8
from bislim6d.runtime.benchmark import machine_info
from bislim6d.runtime.contract import INPUT_NAME, OUTPUT_NAME
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.image import read_image
from bislim6d.runtime.model import session_options

RECIPE_COMMIT = "b2aa8cf"  # the recipe's pair, trained without val_blocks
RECIPE_FP32 = "models/bislim6d_lmo_lite0.onnx"
PARITY_FRAMES = 10  # calibration frames whose raw outputs are compared


def unfused_session(path: Path, threads: int) -> ort.InferenceSession:
    """An onnxruntime session of ``path`` with every graph optimisation off."""
    options = session_options(threads)
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])


def estimators(path: Path, args: argparse.Namespace) -> dict[str, PoseEstimator]:
    """The fused and the exact estimator of an INT8 file (at most 1 detection per class)."""
    options = {"threads": args.threads, "conf": args.conf, "max_per_class": 1, "refine": "none"}
    fused, exact = PoseEstimator(path, **options), PoseEstimator(path, **options)
    exact.session = unfused_session(path, args.threads)
    return {"fused": fused, "exact": exact}


def largest_raw_difference(made: dict[str, PoseEstimator], frames: list[Path]) -> float:
    """max |fused - exact| over the raw network outputs (batch, cells, channels) of ``frames``."""
    largest = 0.0
    for frame in frames:
        tensor = made["fused"].preprocess(read_image(frame))[0]
        fused, exact = (
            e.session.run([OUTPUT_NAME], {INPUT_NAME: tensor})[0] for e in made.values()
        )
        largest = max(largest, float(np.abs(fused - exact).max()))
    return largest


def measure(fp32: Path, weights: str, calib: Path, work: Path, args) -> dict:
    """One weight format's row: raw difference and (unless --no-score) the scores."""
    int8 = work / f"int8_{weights}.onnx"
    quantize_int8(fp32, int8, calib, limit=args.calib_count, weights=weights)
    made = estimators(int8, args)
    frames = sorted(calib.iterdir())[: min(PARITY_FRAMES, args.calib_count)]
    row = {"weights": weights, "max_raw_difference": largest_raw_difference(made, frames)}
    if not args.no_score:
        row.update({way: val_blocks_scores(e) for way, e in made.items()})
    return row


def markdown(rows: list[dict], args: argparse.Namespace) -> list[str]:
    weights = " ".join(args.weights)
    score = " --no-score" if args.no_score else f" --conf {args.conf}"
    fp32 = f" --fp32 {os.path.relpath(args.fp32, REPO)}" if args.fp32 else ""
    name = f" --name {args.name}" if args.name != "int8_kernels" else ""
    count = f" --calib-count {args.calib_count}" if args.calib_count != 50 else ""
    lines = [
        f"# INT8 weight formats and onnxruntime's kernels ({cpu_label()})",
        "",
        f"`python benchmarks/int8_kernels.py{fp32} --weights {weights} --threads "
        f"{args.threads}{count}{score}{name}`. fused: onnxruntime's integer kernels of this CPU; "
        "exact: the QDQ graph unfused (the arithmetic it defines). Raw difference: the "
        "largest |fused - exact| over the raw outputs of the first "
        f"{min(PARITY_FRAMES, args.calib_count)} calibration frames. Scores on val_blocks "
        "(BOP19 targets, at most 1 per class): recall / 2D proj 5 px / ADD(-S) 0.1 d / "
        "5cm5deg, percent, means over the objects.",
        "",
        "| weights | raw difference | fused | exact |",
        "|---|---:|---|---|",
    ]
    keys = ("recall", "proj_5px", "add_s_01d", "5cm5deg")
    for row in rows:
        cells = [
            " / ".join(f"{row[way][k]:.1f}" for k in keys) if way in row else "-"
            for way in ("fused", "exact")
        ]
        lines.append(
            f"| {row['weights']} | {row['max_raw_difference']:.2f} | {' | '.join(cells)} |"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fp32", type=Path, help="fp32 bislim6d model (default: the recipe's)")
    parser.add_argument(
        "--weights", nargs="+", choices=list(WEIGHT_FORMATS), default=list(WEIGHT_FORMATS)
    )
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--calib-count", type=int, default=50, help="calibration frames")
    parser.add_argument("--conf", type=float, default=0.25, help="score threshold of the scores")
    parser.add_argument("--no-score", action="store_true", help="raw differences only")
    parser.add_argument("--name", default="int8_kernels")
    add_results_option(parser)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        fp32 = args.fp32 or git_file(work, RECIPE_COMMIT, RECIPE_FP32)
        calib = calibration_folder(work, "train_blocks.txt")
        rows = [measure(fp32, weights, calib, work, args) for weights in args.weights]
    record = {
        "machine": machine_info(),
        "fp32": str(args.fp32 or f"{RECIPE_COMMIT}:{RECIPE_FP32}"),
        "conf": args.conf,
        "rows": rows,
    }
    write_results(args.name, record, markdown(rows, args), args.out)


if __name__ == "__main__":
    main()
