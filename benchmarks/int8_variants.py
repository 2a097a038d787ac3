"""Which INT8 quantisation pays off on the shipped nano: network time against fp32.

Quantises the nano shipped until 2026-12-22 (``models/bislim6d_lmo_n.onnx`` at
``_common.NANO_COMMIT``, read from git) (QDQ, uint8 activations, int8 per-channel
weights, MinMax calibration on the 50 real ``splits/train.txt`` images, head convs in
fp32, as ``bislim6d export --int8``) in several variants that differ in which operator
types are quantised, then times every variant and the fp32 graph with onnxruntime in
alternating rounds on one real LM-O frame. Writes
``benchmarks/results/int8_variants.{md,json}`` (``--out``: another folder).

Usage: python benchmarks/int8_variants.py [--threads 2] [--rounds 6] [--calib-count 50]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import onnxruntime as ort
from _common import (
    add_results_option,
    alternating_medians,
    calibration_folder,
    nano_model,
    write_results,
)

from bislim6d.export.quantize import quantize_int8
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.image import read_image
from bislim6d.runtime.model import session_options

#: variant -> operator types to quantise (None: onnxruntime's default, every supported op)
VARIANTS = {
    "all supported ops (shipped recipe)": None,
    "Conv only (SiLU, Concat, Add in fp32)": ["Conv"],
    "Conv, Concat, Add (SiLU in fp32)": ["Conv", "Concat", "Add"],
}


def timed_variants(args: argparse.Namespace, work: Path) -> list[dict]:
    """One row per variant (and fp32): median network ms, speed-up over fp32 and the
    largest keypoint-logit difference to fp32 on one real frame."""
    calibration = calibration_folder(work)
    fp32 = nano_model(work)
    files = {"fp32": fp32}
    for i, (name, op_types) in enumerate(VARIANTS.items()):
        files[name] = work / f"variant{i}.onnx"
        quantize_int8(fp32, files[name], calibration, limit=args.calib_count, op_types=op_types)
    options = session_options(args.threads)
    sessions = {
        name: ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        for name, path in files.items()
    }
    first = sorted(calibration.iterdir())[0]
    frame = {"images": PoseEstimator(fp32, camera=np.eye(3)).preprocess(read_image(first))[0]}
    reference = sessions["fp32"].run(None, frame)[0]
    medians = alternating_medians(sessions, frame, args.rounds)
    return [
        {
            "variant": name,
            "network_ms": medians[name],
            "speedup": medians["fp32"] / medians[name],
            "max_keypoint_logit_diff": float(
                np.abs(session.run(None, frame)[0] - reference)[..., :18].max()
            ),
        }
        for name, session in sessions.items()
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=6)
    parser.add_argument("--calib-count", type=int, default=50, help="calibration frames")
    add_results_option(parser)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bislim6d_int8_") as tmp:
        rows = timed_variants(args, Path(tmp))
    lines = [
        "# INT8 variants of the shipped nano (onnxruntime, network only)",
        "",
        f"`python benchmarks/int8_variants.py --threads {args.threads} --rounds "
        f"{args.rounds} --calib-count {args.calib_count}`: one real 640x480 LM-O frame, "
        "alternating rounds, medians.",
        "",
        "| variant | network ms | vs fp32 | max keypoint-logit difference to fp32 |",
        "|---|---:|---:|---:|",
    ]
    lines += [
        f"| {r['variant']} | {r['network_ms']:.1f} | {r['speedup']:.2f}x | "
        f"{r['max_keypoint_logit_diff']:.2f} |"
        for r in rows
    ]
    record = {"threads": args.threads, "calib_count": args.calib_count, "rows": rows}
    write_results("int8_variants", record, lines, args.out)


if __name__ == "__main__":
    main()
