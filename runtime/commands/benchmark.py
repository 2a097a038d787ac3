"""``bislim6d benchmark [MODEL]``: per-stage timings on this CPU."""

from __future__ import annotations

import json
from pathlib import Path

import click
import numpy as np

from ..benchmark import benchmark_estimator, benchmark_postprocess
from ..errors import Bislim6dError
from ..estimator import PoseEstimator
from ..model import load_model
from ..pnp import PNP_METHODS
from ..sources import Source
from ..synthetic import SYNTHETIC_IMAGE_SIZE, SYNTHETIC_K, synthetic_spec


def _images(source: str | None, count: int) -> list[np.ndarray]:
    """Images of a folder/glob/file, or ``count`` generated noise images (480 x 640)."""
    if source is None:
        rng = np.random.default_rng(0)
        return [rng.integers(0, 256, (*SYNTHETIC_IMAGE_SIZE, 3), np.uint8) for _ in range(count)]
    images = [item.image for item in Source(source) if item.image is not None]
    if not images:
        raise Bislim6dError(f"{source}: no readable images to benchmark on")
    return images


@click.command()
@click.argument("model", type=click.Path(path_type=Path), required=False)
@click.option("--source", help="Images to run on (folder, glob or file) [default: generated].")
@click.option("--runs", default=100, show_default=True, type=click.IntRange(1))
@click.option("--warmup", default=10, show_default=True, type=click.IntRange(0))
@click.option("--threads", type=click.IntRange(1), help="onnxruntime threads [default: all cores].")
@click.option("--pnp", "pnp_method", type=click.Choice(PNP_METHODS), default="sqpnp",
              show_default=True)  # fmt: skip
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
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
def benchmark(model, source, runs, warmup, threads, pnp_method, postprocess_only, objects, size,
              as_json) -> None:  # fmt: skip
    """Time each stage (median and p90 ms) and the end-to-end FPS.

    With --postprocess-only, MODEL is optional: without it a generated 10-class model
    of --size x --size input is used.
    """
    if postprocess_only:
        if model is not None:
            spec = load_model(model, threads=1)[1]
            if spec.camera_matrix is None:
                spec.camera_matrix = SYNTHETIC_K
        else:
            spec = synthetic_spec(10, (size, size))
        result = benchmark_postprocess(spec, objects, warmup, runs, pnp_method=pnp_method)
    elif model is None:
        raise click.UsageError("MODEL is required unless --postprocess-only is given")
    else:
        estimator = PoseEstimator(model, threads=threads, pnp=pnp_method)
        if estimator.camera is None:  # any camera will do for timing
            estimator.camera = SYNTHETIC_K
        images = _images(source, 4)
        result = benchmark_estimator(estimator, images, warmup, runs)
    click.echo(json.dumps(result.to_json(), indent=1) if as_json else result.table())
