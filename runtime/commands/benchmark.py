"""``bislim6d benchmark [MODEL]``: per-stage timings on this CPU."""

from __future__ import annotations

import json
from pathlib import Path

import click

from ..benchmark import (
    benchmark_estimator,
    benchmark_images,
    benchmark_postprocess,
    machine_info,
    peak_gflops,
)
from ..estimator import PoseEstimator
from ..model import load_model
from ..pnp import PNP_METHODS
from ..synthetic import SYNTHETIC_K, synthetic_spec
from .options import MAX_PER_CLASS_OPTION, THREADS_OPTION, TTA_OPTION


@click.command()
@click.argument("model", type=click.Path(path_type=Path), required=False)
@click.option("--source", help="Images to run on (folder, glob or file) [default: generated].")
@click.option("--runs", default=100, show_default=True, type=click.IntRange(1))
@click.option("--warmup", default=10, show_default=True, type=click.IntRange(0))
@THREADS_OPTION
@click.option("--pnp", "pnp_method", type=click.Choice(PNP_METHODS), default="sqpnp",
              show_default=True)  # fmt: skip
@TTA_OPTION
@MAX_PER_CLASS_OPTION
@click.option(
    "--postprocess-only",
    is_flag=True,
    help="Time decode + NMS + PnP alone on generated raw outputs (no network).",
)
@click.option(
    "--objects",
    default=10,
    show_default=True,
    type=click.IntRange(1),
    help="Objects per generated raw output (--postprocess-only).",
)
@click.option(
    "--size",
    default=416,
    show_default=True,
    type=click.IntRange(32),
    help="Input size of the generated model when no MODEL is given.",
)
@click.option(
    "--gflops",
    type=click.FloatRange(min=0.0, min_open=True),
    help="The network's GFLOPs per image (benchmarks/results/model_table.md): adds its GFLOP/s.",
)
@click.option(
    "--peak",
    is_flag=True,
    help="Also measure this CPU's dense-conv peak (fp32, or INT8 for a quantized model) "
    "and report the network's fraction of it (needs --gflops and the onnx package).",
)
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
def benchmark(model, source, runs, warmup, threads, pnp_method, tta, max_per_class,
              postprocess_only, objects, size, gflops, peak, as_json) -> None:  # fmt: skip
    """Time each stage (median and p90 ms) and the end-to-end FPS.

    Stages: preprocess (letterbox, HWC->CHW, /255), inference (onnxruntime), postprocess
    (decode + NMS + mapping to image pixels), pnp. With --postprocess-only, MODEL is
    optional: without it a generated 10-class model of --size x --size input is used.
    """
    if postprocess_only:
        if model is not None:
            spec = load_model(model, threads=1)[1]
            if spec.camera_matrix is None:
                spec.camera_matrix = SYNTHETIC_K
        else:
            spec = synthetic_spec(10, (size, size))
        result = benchmark_postprocess(
            spec, objects, warmup, runs, pnp_method=pnp_method, max_per_class=max_per_class
        )
    elif model is None:
        raise click.UsageError("MODEL is required unless --postprocess-only is given")
    else:
        estimator = PoseEstimator(
            model, threads=threads, pnp=pnp_method, tta=tta, max_per_class=max_per_class
        )
        if estimator.camera is None:  # any camera will do for timing
            estimator.camera = SYNTHETIC_K
        images = benchmark_images(source, 4)
        int8 = "quantization" in estimator.spec.training
        peak_value = peak_gflops(threads, int8) if peak else None
        result = benchmark_estimator(estimator, images, warmup, runs, gflops, peak_value)
    if as_json:
        click.echo(json.dumps({**result.to_json(), "machine": machine_info()}, indent=1))
    else:
        click.echo(result.table())
