"""Timing the pipeline: per-stage median and p90 (ms) and end-to-end FPS."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .contract import ModelSpec
from .estimator import PoseEstimator
from .postprocess import PostProcessor
from .synthetic import SYNTHETIC_K, synthetic_raw


@dataclass
class BenchmarkResult:
    """Timings of N runs.

    Attributes:
        stages: stage -> {"median": ms, "p90": ms, "mean": ms}; includes ``total``.
        runs: number of timed runs.
        fps: 1000 / median total ms.
        settings: what was measured (threads, input, ...).
    """

    stages: dict[str, dict[str, float]]
    runs: int
    fps: float
    settings: dict

    def to_json(self) -> dict:
        return {
            "stages_ms": self.stages,
            "runs": self.runs,
            "fps": self.fps,
            "settings": self.settings,
        }

    def table(self) -> str:
        lines = [f"{'stage':<12}{'median ms':>11}{'p90 ms':>9}"]
        for stage, s in self.stages.items():
            lines.append(f"{stage:<12}{s['median']:>11.3f}{s['p90']:>9.3f}")
        lines.append(f"FPS (1000 / median total): {self.fps:.1f} over {self.runs} runs")
        return "\n".join(lines)


def summarize(timings: list[dict[str, float]], settings: dict) -> BenchmarkResult:
    """Median/p90/mean per stage of a list of per-run timings (ms); ``total`` is their sum."""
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
    return BenchmarkResult(stats, len(timings), 1e3 / stats["total"]["median"], settings)


def _time(run: Callable[[int], dict[str, float]], warmup: int, runs: int) -> list[dict[str, float]]:
    for i in range(warmup):
        run(i)
    return [run(i) for i in range(runs)]


def benchmark_estimator(
    estimator: PoseEstimator, images: list[np.ndarray], warmup: int = 10, runs: int = 100
) -> BenchmarkResult:
    """Time the full pipeline, cycling through ``images`` (BGR uint8)."""

    def run(i: int) -> dict[str, float]:
        estimator(images[i % len(images)])
        return dict(estimator.last_timings)

    settings = {
        "mode": "pipeline",
        "threads": estimator.session.get_session_options().intra_op_num_threads,
        "input_size": list(estimator.spec.input_size),
        "images": len(images),
        "image_size": list(images[0].shape[:2]),
        "pnp": estimator.postprocessor.pnp.method,
    }
    return summarize(_time(run, warmup, runs), settings)


def benchmark_postprocess(
    spec: ModelSpec,
    num_objects: int = 10,
    warmup: int = 20,
    runs: int = 500,
    conf: float = 0.25,
    iou: float = 0.45,
    pnp_method: str = "sqpnp",
    variants: int = 20,
) -> BenchmarkResult:
    """Time decode + NMS + PnP alone on generated raw outputs with ``num_objects`` objects."""
    from .pnp import PnPSolver

    post = PostProcessor(spec, conf, iou, PnPSolver(pnp_method))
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
        "pnp": pnp_method,
    }
    return summarize(timings, settings)
