"""End-to-end speed of the shipped models on each inference backend, in alternating rounds.

Every (model, backend) pair gets a ``PoseEstimator`` on 2 threads (``--threads``),
OpenVINO twice (f32 and bf16, once where the CPU has no bf16 units); the
rounds cycle through all pairs, each round running every pair on the same real 640x480
LM-O frames (letterbox, network, decode + NMS, PnP of every detection), so that a change
in the machine's speed while it runs (other jobs share its cores) touches all pairs alike.
Medians over all rounds. Writes ``benchmarks/results/backends_speed.{md,json}``.

``--model PATH`` (repeatable) times other exports instead of the shipped models, e.g.
untrained networks at 416 x 416 made with configs/smoke.yaml; those detect nothing, so
their end-to-end time holds no PnP.

Usage: python benchmarks/backends.py [--rounds 12] [--frames 8] [--threads 2]
       [--model PATH ...] [--name backends_speed]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from _common import REPO, SHARED, write_results

from bislim6d.runtime.benchmark import machine_info
from bislim6d.runtime.bop import read_camera_json
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.image import read_image
from bislim6d.runtime.openvino_backend import openvino_available

SHIPPED = tuple(
    REPO / "models" / f"{name}.onnx"
    for name in ("bislim6d_lmo_lite0_dev100", "bislim6d_lmo_lite0_dev100_int8")
)


def engine_label(estimator: PoseEstimator) -> str:
    """``onnxruntime``, or ``openvino`` and the precision it runs (bf16 asked of a CPU
    without bf16 units runs f32: that pair is then timed once)."""
    if estimator.backend == "openvino":
        return f"openvino {estimator.session.precision}"
    return estimator.backend


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=12)
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--model", action="append", type=Path, help="[default: shipped]")
    parser.add_argument("--name", default="backends_speed", help="results file name")
    args = parser.parse_args()
    models = args.model or list(SHIPPED)
    engines = [("onnxruntime", "f32")]
    if openvino_available():
        engines += [("openvino", "f32"), ("openvino", "bf16")]
    scene = SHARED / "data" / "lmo" / "test" / "000002"
    frames = [read_image(p) for p in sorted((scene / "rgb").glob("*.png"))[: args.frames]]
    K = read_camera_json(SHARED / "data" / "lmo" / "camera.json")
    estimators = {}
    for model in models:
        for backend, precision in engines:
            estimator = PoseEstimator(
                model, K, threads=args.threads, backend=backend, precision=precision, refine="none"
            )
            estimators.setdefault((model.stem, engine_label(estimator)), estimator)
    total = {pair: [] for pair in estimators}
    network = {pair: [] for pair in estimators}
    for estimator in estimators.values():  # warm-up
        for frame in frames[:3]:
            estimator(frame)
    for _ in range(args.rounds):
        for pair, estimator in estimators.items():
            for frame in frames:
                start = time.perf_counter()
                estimator(frame)
                total[pair].append(1e3 * (time.perf_counter() - start))
                network[pair].append(estimator.last_timings["inference"])
    rows = [
        {
            "model": model,
            "backend": backend,
            "inference_ms": float(np.median(network[(model, backend)])),
            "total_ms": float(np.median(total[(model, backend)])),
        }
        for model, backend in estimators
    ]
    machine = machine_info()
    lines = [
        f"# End-to-end speed per backend ({machine['cpu']}, {args.threads} threads)",
        "",
        f"Instruction sets: {', '.join(machine['isa']) or 'none of note'}.",
        "",
        f"`python benchmarks/backends.py --rounds {args.rounds} --frames {args.frames} "
        f"--threads {args.threads}{''.join(f' --model {m}' for m in args.model or [])}"
        f"{'' if args.name == 'backends_speed' else f' --name {args.name}'}`: "
        f"{args.frames} real LM-O frames (640x480), alternating "
        f"rounds, medians; load average {machine['load_average_1_5_15']}.",
        "",
        "| model | backend | network ms | end to end ms | FPS |",
        "|---|---|---:|---:|---:|",
    ]
    lines += [
        f"| `{r['model']}` | {r['backend']} | {r['inference_ms']:.1f} | {r['total_ms']:.1f} | "
        f"{1e3 / r['total_ms']:.1f} |"
        for r in rows
    ]
    write_results(args.name, {"rows": rows, "machine": machine}, lines)


if __name__ == "__main__":
    main()
