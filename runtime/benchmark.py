"""Timing the pipeline: per-stage median and p90 (ms), end-to-end FPS, and how close the
network runs to this CPU's measured convolution peak.

``peak_gflops`` measures the peak with a dense-convolution micro-benchmark in onnxruntime
(fp32 Conv or U8S8 QLinearConv, 3x3, 256 channels, 52 x 52), with the same session options
as the models, so that a model's achieved GFLOP/s can be read as a fraction of what this
machine does at that moment (absolute times drift on shared machines).
"""

from __future__ import annotations

import datetime
import itertools
import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import onnxruntime as ort

from .contract import DEFAULT_IOU, DEFAULT_MAX_DETECTIONS, ModelSpec
from .errors import Bislim6dError
from .estimator import PoseEstimator
from .model import session_options
from .postprocess import PostProcessor
from .sources import Source
from .synthetic import SYNTHETIC_IMAGE_SIZE, SYNTHETIC_K, synthetic_raw
from .tracking import Tracker


@dataclass
class BenchmarkResult:
    """Timings of N runs.

    Attributes:
        stages: stage -> {"median": ms, "p90": ms, "mean": ms}; includes ``total``.
        runs: number of timed runs.
        fps: 1000 / median total ms (``settings["fps_of"]`` says when it is the mean).
        settings: what was measured (threads, input, ...).
        gflops: the network's GFLOPs per image, if known.
        peak_gflops: this CPU's measured peak GFLOP/s (``peak_gflops``), if measured.
    """

    stages: dict[str, dict[str, float]]
    runs: int
    fps: float
    settings: dict
    gflops: float | None = None
    peak_gflops: float | None = None

    @property
    def achieved_gflops(self) -> float | None:
        """Network GFLOP/s: GFLOPs / median inference time (None without GFLOPs)."""
        if self.gflops is None or "inference" not in self.stages:
            return None
        return self.gflops / (self.stages["inference"]["median"] / 1e3)

    @property
    def peak_fraction(self) -> float | None:
        """Achieved / peak GFLOP/s (None unless both are known)."""
        achieved = self.achieved_gflops
        return None if achieved is None or not self.peak_gflops else achieved / self.peak_gflops

    def to_json(self) -> dict:
        result = {
            "stages_ms": self.stages,
            "runs": self.runs,
            "fps": self.fps,
            "settings": self.settings,
        }
        if self.gflops is not None or self.peak_gflops is not None:
            result["compute"] = {
                "gflops": self.gflops,
                "achieved_gflops_per_s": self.achieved_gflops,
                "peak_gflops_per_s": self.peak_gflops,
                "peak_fraction": self.peak_fraction,
            }
        return result

    def table(self) -> str:
        lines = [f"{'stage':<12}{'median ms':>11}{'p90 ms':>9}"]
        for stage, s in self.stages.items():
            lines.append(f"{stage:<12}{s['median']:>11.3f}{s['p90']:>9.3f}")
        fps_of = self.settings.get("fps_of", "median")
        lines.append(f"FPS (1000 / {fps_of} total): {self.fps:.1f} over {self.runs} runs")
        if "refine_ms_per_object" in self.settings:
            frames = "followed frames" if self.settings.get("mode") == "tracking" else "frames"
            lines.append(
                f"refine ({self.settings['refine']}): {self.settings['refine_ms_per_object']:.2f} "
                "ms per object (median over "
                f"the {frames}, {self.settings['refined_per_frame']:.1f} objects per frame)"
            )
        if self.settings.get("mode") == "tracking":
            lines.append(
                f"tracking: the network ran on {self.settings['detected_frames']} of "
                f"{self.runs} frames (--detect-every {self.settings['detect_every']})"
            )
        if self.settings.get("passes", 1) > 1:
            lines.append(f"test-time augmentation: {self.settings['passes']} passes per image")
        if self.peak_gflops is not None:
            lines.append(f"peak of this CPU (dense conv): {self.peak_gflops:.0f} GFLOP/s")
        if self.achieved_gflops is not None:
            fraction = "" if self.peak_fraction is None else f", {self.peak_fraction:.0%} of peak"
            lines.append(
                f"network: {self.gflops:.2f} GFLOPs at {self.achieved_gflops:.0f} GFLOP/s{fraction}"
            )
        return "\n".join(lines)


def benchmark_images(source: str | Path | None, count: int = 4) -> list[np.ndarray]:
    """BGR images of a folder/glob/file, or ``count`` generated noise images (480 x 640)."""
    if source is None:
        rng = np.random.default_rng(0)
        return [rng.integers(0, 256, (*SYNTHETIC_IMAGE_SIZE, 3), np.uint8) for _ in range(count)]
    images = [item.image for item in Source(source) if item.image is not None]
    if not images:
        raise Bislim6dError(f"{source}: no readable images to benchmark on")
    return images


def summarize(
    timings: list[dict[str, float]], settings: dict, fps_of: str = "median"
) -> BenchmarkResult:
    """Median/p90/mean per stage of a list of per-run timings (ms); ``total`` is their sum.
    FPS is 1000 / the ``fps_of`` ("median" or "mean") total."""
    stages = list(timings[0])
    table = np.array([[run[s] for s in stages] for run in timings])
    table = np.column_stack([table, table.sum(axis=1)])
    stats = {
        name: {
            "median": float(np.median(col)),
            "p90": float(np.percentile(col, 90)),
            "mean": float(np.mean(col)),
        }
        for name, col in zip([*stages, "total"], table.T, strict=True)
    }
    if fps_of != "median":
        settings = {**settings, "fps_of": fps_of}
    return BenchmarkResult(stats, len(timings), 1e3 / stats["total"][fps_of], settings)


def _time(run: Callable[[int], dict[str, float]], warmup: int, runs: int) -> list[dict[str, float]]:
    for i in range(warmup):
        run(i)
    return [run(i) for i in range(runs)]


def benchmark_estimator(
    estimator: PoseEstimator,
    images: list[np.ndarray],
    warmup: int = 10,
    runs: int = 100,
    gflops: float | None = None,
    peak: float | None = None,
) -> BenchmarkResult:
    """Time the full pipeline, cycling through ``images`` (BGR uint8).

    ``gflops`` (the network's, per pass) and ``peak`` (GFLOP/s) add the achieved
    throughput and its fraction of the peak to the result; with TTA an image costs one
    pass per shift.
    """

    counts = []

    def run(i: int) -> dict[str, float]:
        counts.append(len(estimator(images[i % len(images)])))
        return dict(estimator.last_timings)

    passes = len(estimator.shifts)
    timings = _time(run, warmup, runs)
    settings = {
        **_pipeline_settings(estimator, images),
        **_refine_settings(list(zip(timings, counts[warmup:], strict=True))),
    }
    result = summarize(timings, settings)
    result.gflops = None if gflops is None else gflops * passes
    result.peak_gflops = peak
    return result


def benchmark_tracker(
    tracker: Tracker, images: list[np.ndarray], warmup: int = 10, runs: int = 100
) -> BenchmarkResult:
    """Time tracking through ``images`` (BGR uint8) in order, cycling: give the frames of
    one sequence (the wrap-around is a cut that the tracker has to recover from).

    FPS is 1000 / the mean total ms: detection frames cost several times what followed
    frames do, and the mean is what a sequence costs per frame (the median would be a
    followed frame's).
    """
    detected, counts = [], []

    def run(i: int) -> dict[str, float]:
        counts.append(len(tracker(images[i % len(images)])))
        detected.append(tracker.last_detected)
        return dict(tracker.last_timings)

    timings = _time(run, warmup, runs)
    frames = zip(timings, counts[warmup:], detected[warmup:], strict=True)
    settings = {
        **_pipeline_settings(tracker.estimator, images),
        **_refine_settings([(t, n) for t, n, detection in frames if not detection]),
        "mode": "tracking",
        "detect_every": tracker.detect_every,
        "detected_frames": int(sum(detected[warmup:])),
    }
    return summarize(timings, settings, fps_of="mean")


def _refine_settings(frames: list[tuple[dict[str, float], int]]) -> dict:
    """What region refinement cost per object over ``frames`` (each frame's timings and
    the objects it returned): the median over the frames with objects of refine ms /
    objects (``refine_ms_per_object``), and the mean objects per frame
    (``refined_per_frame``); nothing without a refine stage."""
    per_object = [t["refine"] / n for t, n in frames if n and "refine" in t]
    if not per_object:
        return {}
    return {
        "refine_ms_per_object": float(np.median(per_object)),
        "refined_per_frame": float(np.mean([n for _, n in frames])),
    }


def _pipeline_settings(estimator: PoseEstimator, images: list[np.ndarray]) -> dict:
    """What a pipeline benchmark measured: the estimator's settings and the images."""
    refiner = estimator.region_refiner
    return {
        "mode": "pipeline",
        "backend": estimator.backend,
        "precision": estimator.precision,
        "threads": estimator.threads,
        "input_size": list(estimator.spec.input_size),
        "images": len(images),
        "image_size": list(images[0].shape[:2]),
        "conf": estimator.postprocessor.conf,
        "max_per_class": estimator.postprocessor.max_per_class,
        "pnp": estimator.postprocessor.pnp.method,
        "pose": estimator.postprocessor.pose,
        "refine": estimator.refine,
        "refine_steps": refiner and len(refiner.settings.scales),
        "passes": len(estimator.shifts),
    }


def benchmark_postprocess(
    spec: ModelSpec,
    num_objects: int = 10,
    warmup: int = 20,
    runs: int = 500,
    conf: float | None = None,
    iou: float = DEFAULT_IOU,
    pnp_method: str = "sqpnp",
    variants: int = 20,
    max_per_class: int | None = None,
    pose: str | None = None,
) -> BenchmarkResult:
    """Time decode + NMS + PnP alone on generated raw outputs with ``num_objects`` objects."""
    from .pnp import PnPSolver

    post = PostProcessor(
        spec, conf, iou, PnPSolver(pnp_method), DEFAULT_MAX_DETECTIONS, max_per_class, pose
    )
    K = spec.camera_matrix if spec.camera_matrix is not None else SYNTHETIC_K
    inputs = [synthetic_raw(spec, num_objects, seed=s, K=K) for s in range(variants)]
    found = []

    def run(i: int) -> dict[str, float]:
        raw, letterbox = inputs[i % variants]
        found.append(len(post(raw, letterbox, K)))
        return dict(post.last_timings)

    timings = _time(run, warmup, runs)
    settings = {
        "mode": "postprocess",
        "input_size": list(spec.input_size),
        "predictors": spec.num_predictors,
        "classes": spec.num_classes,
        "objects": num_objects,
        "mean_detections": float(np.mean(found[warmup:])),
        "conf": post.conf,
        "pnp": pnp_method,
        "pose": post.pose,
    }
    return summarize(timings, settings)


#: The peak micro-benchmark: two chained 3x3 convs, 256 -> 256 channels, on 52 x 52.
PEAK_CHANNELS, PEAK_SIZE, PEAK_LAYERS = 256, 52, 2


def _peak_graph(int8: bool) -> tuple[bytes, float]:
    """The serialised micro-benchmark model and its GFLOPs per run."""
    try:
        from onnx import TensorProto, helper, numpy_helper
    except ImportError:
        raise Bislim6dError(
            "measuring the CPU peak needs the onnx package (pip install onnx)"
        ) from None
    rng = np.random.default_rng(0)
    C, S = PEAK_CHANNELS, PEAK_SIZE
    nodes, weights, x = [], [], "x"
    for i in range(PEAK_LAYERS):
        if int8:
            w = rng.integers(-127, 128, (C, C, 3, 3), dtype=np.int8)
            weights += [numpy_helper.from_array(np.full(C, 1e-3, np.float32), f"w{i}_scale"),
                        numpy_helper.from_array(np.zeros(C, np.int8), f"w{i}_zero")]  # fmt: skip
            inputs = [x, "x_scale", "x_zero", f"w{i}", f"w{i}_scale", f"w{i}_zero"]
            node = helper.make_node("QLinearConv", [*inputs, "x_scale", "x_zero"], [f"y{i}"])
        else:
            w = rng.standard_normal((C, C, 3, 3)).astype(np.float32) * 0.02
            node = helper.make_node("Conv", [x, f"w{i}"], [f"y{i}"])
        node.attribute.append(helper.make_attribute("pads", [1, 1, 1, 1]))
        nodes.append(node)
        weights.append(numpy_helper.from_array(w, f"w{i}"))
        x = f"y{i}"
    if int8:
        weights += [numpy_helper.from_array(np.array(0.05, np.float32), "x_scale"),
                    numpy_helper.from_array(np.array(128, np.uint8), "x_zero")]  # fmt: skip
    dtype = TensorProto.UINT8 if int8 else TensorProto.FLOAT
    graph = helper.make_graph(
        nodes,
        "peak",
        [helper.make_tensor_value_info("x", dtype, [1, C, S, S])],
        [helper.make_tensor_value_info(x, dtype, [1, C, S, S])],
        weights,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    return model.SerializeToString(), 2 * C * C * 9 * S * S * PEAK_LAYERS / 1e9


def peak_gflops(threads: int | None = None, int8: bool = False, runs: int = 20) -> float:
    """This CPU's dense-convolution throughput in onnxruntime, GFLOP/s (GOP/s for ``int8``).

    Median over ``runs`` of the micro-benchmark described in the module docstring, with
    the models' session options (``threads`` intra-op threads, default all cores).
    """
    serialised, gflops = _peak_graph(int8)
    session = ort.InferenceSession(
        serialised, sess_options=session_options(threads), providers=["CPUExecutionProvider"]
    )
    shape = (1, PEAK_CHANNELS, PEAK_SIZE, PEAK_SIZE)
    rng = np.random.default_rng(0)
    x = rng.integers(0, 256, shape, np.uint8) if int8 else rng.random(shape, np.float32)
    seconds = []
    for i in range(runs + 3):
        start = time.perf_counter()
        session.run(None, {"x": x})
        if i >= 3:  # the first runs warm up
            seconds.append(time.perf_counter() - start)
    return gflops / float(np.median(seconds))


#: The CPU instruction sets that decide INT8 and bf16 speed (and INT8 arithmetic: AVX2's
#: u8 x s8 multiply-add saturates, VNNI's does not), as /proc/cpuinfo names them.
NOTABLE_ISA = ("avx2", "avx512f", "avx512_vnni", "avx_vnni", "avx512_bf16", "amx_bf16", "amx_int8")


def machine_info() -> dict:
    """CPU model, its notable instruction sets (``NOTABLE_ISA``; empty where
    /proc/cpuinfo is not readable), core count, load, library versions and the date, for
    result headers."""
    cpu, flags = platform.processor() or platform.machine(), set()
    try:
        with open("/proc/cpuinfo") as f:
            fields = dict(line.split(":", 1) for line in itertools.takewhile(str.strip, f))
        fields = {key.strip(): value.strip() for key, value in fields.items()}
        cpu, flags = fields.get("model name", cpu), set(fields.get("flags", "").split())
    except (OSError, ValueError):
        pass
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {
        "cpu": cpu,
        "isa": [name for name in NOTABLE_ISA if name in flags],
        "cores": os.cpu_count(),
        "load_average_1_5_15": None if load is None else [round(v, 2) for v in load],
        "python": platform.python_version(),
        "onnxruntime": ort.__version__,
        "numpy": np.__version__,
        "opencv": cv2.__version__,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
