"""Which INT8 quantisation pays off on the shipped nano: network time against fp32.

Quantises ``models/bislim6d_lmo_n.onnx`` (QDQ, uint8 activations, int8 per-channel
weights, MinMax calibration on the 50 real ``splits/train.txt`` images, head convs in
fp32, as ``bislim6d export --int8``) in several variants that differ in which operator
types are quantised, then times every variant and the fp32 graph with onnxruntime in
alternating rounds on one real LM-O frame. Writes
``benchmarks/results/int8_variants.{md,json}``.

Usage: python benchmarks/int8_variants.py [--threads 2] [--rounds 6]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
from _common import REPO, SHARED, write_results
from onnxruntime.quantization import (
    CalibrationDataReader,
    CalibrationMethod,
    QuantFormat,
    QuantType,
    quantize_static,
)
from onnxruntime.quantization.shape_inference import quant_pre_process

from bislim6d.export.quantize import excluded_nodes
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.image import read_image
from bislim6d.runtime.model import session_options

FP32 = REPO / "models" / "bislim6d_lmo_n.onnx"
#: variant -> operator types to quantise (None: onnxruntime's default, every supported op)
VARIANTS = {
    "all supported ops (shipped recipe)": None,
    "Conv only (SiLU, Concat, Add in fp32)": ["Conv"],
    "Conv, Concat, Add (SiLU in fp32)": ["Conv", "Concat", "Add"],
}


class _Images(CalibrationDataReader):
    def __init__(self, tensors: list[np.ndarray]) -> None:
        self.remaining = iter(tensors)

    def get_next(self) -> dict | None:
        tensor = next(self.remaining, None)
        return None if tensor is None else {"images": tensor}


def calibration_tensors() -> list[np.ndarray]:
    lmo = SHARED / "data" / "lmo"
    estimator = PoseEstimator(FP32, camera=np.eye(3))
    names = (lmo / "splits" / "train.txt").read_text().split()
    paths = [
        lmo / "test" / name.split("/")[0] / "rgb" / f"{name.split('/')[1]}.png" for name in names
    ]
    return [estimator.preprocess(read_image(p))[0] for p in paths]


def quantised(prepared: Path, out: Path, tensors: list, op_types: list[str] | None) -> Path:
    extra = {} if op_types is None else {"op_types_to_quantize": op_types}
    quantize_static(
        str(prepared), str(out), _Images(tensors), quant_format=QuantFormat.QDQ,
        activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8, per_channel=True,
        nodes_to_exclude=excluded_nodes(onnx.load(str(prepared))),
        calibrate_method=CalibrationMethod.MinMax, **extra,
    )  # fmt: skip
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=6)
    args = parser.parse_args()
    tensors = calibration_tensors()
    work = Path(tempfile.mkdtemp(prefix="bislim6d_int8_"))
    prepared = work / "prepared.onnx"
    quant_pre_process(str(FP32), str(prepared), skip_symbolic_shape=True)
    files = {"fp32": FP32}
    for i, (name, op_types) in enumerate(VARIANTS.items()):
        files[name] = quantised(prepared, work / f"variant{i}.onnx", tensors, op_types)
    options = session_options(args.threads)
    sessions = {
        name: ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        for name, path in files.items()
    }
    frame = {"images": tensors[0]}
    reference = sessions["fp32"].run(None, frame)[0]
    times: dict[str, list[float]] = {name: [] for name in sessions}
    for session in sessions.values():
        for _ in range(5):
            session.run(None, frame)
    for _ in range(args.rounds):
        for name, session in sessions.items():
            for _ in range(10):
                start = time.perf_counter()
                session.run(None, frame)
                times[name].append(1e3 * (time.perf_counter() - start))
    fp32_ms = float(np.median(times["fp32"]))
    rows = [
        {
            "variant": name,
            "network_ms": float(np.median(times[name])),
            "speedup": fp32_ms / float(np.median(times[name])),
            "max_keypoint_logit_diff": float(
                np.abs(session.run(None, frame)[0] - reference)[..., :18].max()
            ),
        }
        for name, session in sessions.items()
    ]
    lines = [
        "# INT8 variants of the shipped nano (onnxruntime, network only)",
        "",
        f"`python benchmarks/int8_variants.py --threads {args.threads} --rounds "
        f"{args.rounds}`: one real 640x480 LM-O frame, alternating rounds, medians.",
        "",
        "| variant | network ms | vs fp32 | max keypoint-logit difference to fp32 |",
        "|---|---:|---:|---:|",
    ]
    lines += [
        f"| {r['variant']} | {r['network_ms']:.1f} | {r['speedup']:.2f}x | "
        f"{r['max_keypoint_logit_diff']:.2f} |"
        for r in rows
    ]
    write_results("int8_variants", {"threads": args.threads, "rows": rows}, lines)


if __name__ == "__main__":
    main()
