"""Speed of the whole pipeline on this CPU, against its measured peak and the YOLO6D baseline.

For every model (bislim n/s/m and yolo6d m by default; plus the shipped ``models/*.onnx``),
input size, thread count and precision (fp32, INT8) it times the real pipeline with
``bislim6d.runtime.benchmark.benchmark_estimator`` (``PoseEstimator`` on 640x480 LM-O
images: letterbox + HWC->CHW + /255, onnxruntime, decode + NMS + PnP) and measures,
right before each model's fp32/INT8 pair, the CPU's dense-convolution peak at that
thread count (``peak_gflops``), so that the achieved GFLOP/s can be read as a fraction
of what the machine does at that moment. Untrained networks detect nothing, so the
post-processing of 8 objects (the LM-O count) is timed separately on generated raw
outputs (``benchmark_postprocess``) and used for the "FPS @8" column and the
post-processing share. Writes ``OUT/NAME.md`` and ``OUT/NAME.json`` (NAME: ``--name``,
default speed).

Usage: python benchmarks/speed.py [--out benchmarks/results] [--quick] [--note TEXT]
       [--name speed]
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from speed_models import LMO, REPO, BenchModel, camera_matrix, shipped_models, untrained_model
from speed_report import markdown

from bislim6d.runtime.benchmark import (
    benchmark_estimator,
    benchmark_images,
    benchmark_postprocess,
    machine_info,
    peak_gflops,
)
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.image import read_image
from bislim6d.runtime.results import write_text_atomic

DEFAULT_MODELS = ["bislim-n", "bislim-s", "bislim-m", "yolo6d-m"]
SYNTH_RGB = REPO / ".." / "data_synth" / "lmo_pbr" / "train_pbr" / "000000" / "rgb"
LMO_RGB = LMO / "test" / "000002" / "rgb"
POST_OBJECTS = 8


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results")
    parser.add_argument("--quick", action="store_true", help="bislim-n at 320, 1 thread, short")
    parser.add_argument("--models", nargs="+", help=f"NETWORK-SIZE [default {DEFAULT_MODELS}]")
    parser.add_argument("--sizes", type=int, nargs="+", help="square inputs [320 416 640]")
    parser.add_argument("--threads", type=int, nargs="+", help="[1 2]")
    parser.add_argument("--budget", type=float, help="seconds of timed runs per row [4]")
    parser.add_argument("--images", type=Path, help=f"640x480 test images [{LMO_RGB}]")
    parser.add_argument("--calib", type=Path, help=f"INT8/batch-norm calibration [{SYNTH_RGB}]")
    parser.add_argument("--cache", type=Path, help="keep exported models here [a temp folder]")
    parser.add_argument("--shipped", type=Path, default=REPO / "models", help="shipped models")
    parser.add_argument("--note", default="", help="a line for the table header")
    parser.add_argument("--name", default="speed", help="results file name [speed]")
    args = parser.parse_args(argv)
    quick = args.quick
    args.models = args.models or (["bislim-n"] if quick else DEFAULT_MODELS)
    args.sizes = args.sizes or ([320] if quick else [320, 416, 640])
    args.threads = args.threads or ([1] if quick else [1, 2])
    args.budget = args.budget if args.budget is not None else (0.3 if quick else 4.0)
    return args


def first_existing(*folders: Path | None) -> Path | None:
    return next((f for f in folders if f is not None and f.is_dir() and any(f.iterdir())), None)


def pipeline_images(folder: Path | None, count: int = 8) -> tuple[list[np.ndarray], str]:
    """Up to ``count`` images of ``folder`` (BGR), else generated 640x480 ones; and a label."""
    if folder is None:
        return benchmark_images(None, count), "generated 640x480 noise"
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in {".png", ".jpg"})[:count]
    images = [read_image(p) for p in files]
    return images, f"{len(images)} images of {folder}"


def time_row(model: BenchModel, path: Path, threads: int, images, budget: float, peak: float):
    """Pipeline timings of one model file; as many runs as fit ``budget`` seconds (10-300)."""
    estimator = PoseEstimator(path, camera=camera_matrix(), threads=threads, refine="none")
    start = time.perf_counter()
    for image in images[:3]:
        estimator(image)
    per_run = (time.perf_counter() - start) / min(3, len(images))
    runs = int(np.clip(budget / per_run, 10, 300))
    return benchmark_estimator(estimator, images, 5, runs, model.gflops, peak)


def post_times(models: list[BenchModel]) -> dict[tuple[int, int], dict]:
    """Decode + NMS + PnP of 8 generated objects, per input size (no network, 1 thread)."""
    from bislim6d.runtime.model import load_model

    times = {}
    for model in models:
        if model.input_size not in times:
            spec = load_model(model.fp32, threads=1)[1]
            result = benchmark_postprocess(spec, POST_OBJECTS, warmup=20, runs=300)
            times[model.input_size] = {"ms": result.stages["total"]["median"], **result.settings}
    return times


def row(model: BenchModel, precision: str, threads: int, result, post8: dict) -> dict:
    stages = result.stages
    pre, net = stages["preprocess"]["median"], stages["inference"]["median"]
    post = stages["postprocess"]["median"] + stages["pnp"]["median"]
    return {
        "model": model.name,
        "weights": model.weights,
        "input": list(model.input_size),
        "precision": precision,
        "threads": threads,
        "params": model.params,
        "gflops": model.gflops,
        "network_ms": {"median": net, "p90": stages["inference"]["p90"]},
        "preprocess_ms": pre,
        "postprocess_ms_pipeline": post,
        "postprocess_ms_8_objects": post8["ms"],
        "fps_pipeline": result.fps,
        "fps_8_objects": 1e3 / (pre + net + post8["ms"]),
        "post_share_8_objects": post8["ms"] / (pre + net + post8["ms"]),
        "post_share_pipeline": post / stages["total"]["median"],
        "achieved_gflops_per_s": result.achieved_gflops,
        "peak_gflops_per_s": result.peak_gflops,
        "peak_fraction": result.peak_fraction,
        "runs": result.runs,
    }


def prepare(args: argparse.Namespace, calib: Path, cache: Path) -> list[BenchModel]:
    models = []
    for name in args.models:
        network, _, size = name.rpartition("-")
        for s in args.sizes:
            print(f"exporting {name} at {s}x{s} ...", flush=True)
            models.append(untrained_model(network, size, (s, s), calib, cache))
    if args.shipped.is_dir() and not args.quick:
        models += shipped_models(args.shipped, calib, cache)
    return models


def run(args: argparse.Namespace, cache: Path) -> dict:
    calib = first_existing(args.calib, SYNTH_RGB, LMO_RGB)
    if calib is None:
        sys.exit("no calibration images: pass --calib FOLDER")
    images, images_label = pipeline_images(first_existing(args.images, LMO_RGB))
    started = machine_info()
    models = prepare(args, calib, cache)
    post8 = post_times(models)
    rows = []
    for model in models:
        for threads in args.threads:
            peaks = {p: peak_gflops(threads, p == "int8", runs=10) for p in ("fp32", "int8")}
            for precision in ("fp32", "int8"):
                path = model.fp32 if precision == "fp32" else model.int8
                result = time_row(model, path, threads, images, args.budget, peaks[precision])
                rows.append(row(model, precision, threads, result, post8[model.input_size]))
                print(f"{model.name} {model.input_size} {precision} {threads}t: "
                      f"net {rows[-1]['network_ms']['median']:.2f} ms, "
                      f"{rows[-1]['fps_8_objects']:.1f} FPS @8", flush=True)  # fmt: skip
    return {
        "machine": started,
        "machine_at_end": machine_info(),
        "command": shlex.join(["python", "benchmarks/speed.py", *sys.argv[1:]]),
        "note": args.note,
        "images": images_label,
        "calibration": str(calib),
        "postprocess_8_objects": {f"{k[0]}x{k[1]}": v for k, v in post8.items()},
        "rows": rows,
    }


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    if args.cache is not None:
        args.cache.mkdir(parents=True, exist_ok=True)
        record = run(args, args.cache)
    else:
        with tempfile.TemporaryDirectory(prefix="bislim6d-speed-") as tmp:
            record = run(args, Path(tmp))
    text = markdown(record)
    write_text_atomic(args.out / f"{args.name}.json", json.dumps(record, indent=1))
    write_text_atomic(args.out / f"{args.name}.md", text)
    print(text)


if __name__ == "__main__":
    main()
