"""``bislim6d benchmark [MODEL]``: per-stage timings on this CPU."""

from __future__ import annotations

import json
from pathlib import Path

import click

from ..benchmark import (
    benchmark_estimator,
    benchmark_images,
    benchmark_postprocess,
    benchmark_tracker,
    machine_info,
    peak_gflops,
)
from ..estimator import PoseEstimator
from ..model import BACKENDS, load_model
from ..pnp import PNP_METHODS
from ..synthetic import SYNTHETIC_K, synthetic_spec
from ..tracking import Tracker
from .options import (
    MAX_PER_CLASS_OPTION,
    POSE_OPTION,
    PRECISION_OPTION,
    REFINE_OPTION,
    REFINE_STEPS_OPTION,
    THREADS_OPTION,
    TTA_OPTION,
    refinement,
    track_options,
)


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
    "--backend", "backends", type=click.Choice(BACKENDS), multiple=True,
    default=("onnxruntime",), show_default=True,
    help="Inference engine; repeat to time several in one run, one after the other.",
)  # fmt: skip
@PRECISION_OPTION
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
@POSE_OPTION
@REFINE_OPTION
@REFINE_STEPS_OPTION
@track_options
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
def benchmark(model, source, runs, warmup, threads, pnp_method, tta, max_per_class,
              backends, precision, postprocess_only, objects, size, gflops, peak,
              pose, refine, refine_steps, track, detect_every, as_json) -> None:  # fmt: skip
    """Time each stage (median and p90 ms) and the end-to-end FPS.

    Stages: preprocess (letterbox, HWC->CHW, /255), inference (the backend), postprocess
    (decode + NMS + mapping to image pixels), pnp, and refine with --refine region (lm
    runs inside pnp). With --track the --source frames are one sequence, taken in order
    (cycled), and FPS is 1000 / the mean total (frames where the network ran cost several
    times the others). With --postprocess-only, MODEL is
    optional: without it a generated 10-class model of --size x --size input is used.
    """
    if postprocess_only and (refine not in (None, "none") or track):
        flag = "--track" if track else "--refine"
        raise click.UsageError(f"{flag} times the whole pipeline: leave out --postprocess-only")
    if track and (gflops is not None or peak):
        raise click.UsageError(
            "--gflops and --peak rate the network, which --track skips on most frames"
        )
    refine, refine_steps = refinement(track, refine, refine_steps)
    if postprocess_only:
        if model is not None:
            spec = load_model(model, threads=1)[1]
            if spec.camera_matrix is None:
                spec.camera_matrix = SYNTHETIC_K
        else:
            spec = synthetic_spec(10, (size, size))
        result = benchmark_postprocess(
            spec, objects, warmup, runs, pnp_method=pnp_method, max_per_class=max_per_class,
            pose=pose,
        )  # fmt: skip
    elif model is None:
        raise click.UsageError("MODEL is required unless --postprocess-only is given")
    else:
        images = benchmark_images(source, 4)
        results, peak_value = {}, None
        for backend in dict.fromkeys(backends):  # each once, in the order given
            estimator = PoseEstimator(
                model, threads=threads, pnp=pnp_method, tta=tta, max_per_class=max_per_class,
                backend=backend, precision=precision, pose=pose, refine=refine,
                refine_steps=refine_steps,
            )  # fmt: skip
            if estimator.camera is None:  # any camera will do for timing
                estimator.camera = SYNTHETIC_K
            if peak and peak_value is None:  # the CPU's peak, once for all backends
                peak_value = peak_gflops(threads, "quantization" in estimator.spec.training)
            if track:
                tracker = Tracker(estimator, detect_every)
                results[backend] = benchmark_tracker(tracker, images, warmup, runs)
            else:
                results[backend] = benchmark_estimator(
                    estimator, images, warmup, runs, gflops, peak_value
                )
        _report(results, as_json)
        return
    if as_json:
        click.echo(json.dumps({**result.to_json(), "machine": machine_info()}, indent=1))
    else:
        click.echo(result.table())


def _report(results: dict, as_json: bool) -> None:
    """One table per backend (a heading line when there are several, with the precision
    OpenVINO ran), or one JSON."""
    if as_json:
        runs = {backend: {**r.to_json(), "backend": backend} for backend, r in results.items()}
        body = next(iter(runs.values())) if len(runs) == 1 else {"backends": runs}
        click.echo(json.dumps({**body, "machine": machine_info()}, indent=1))
        return
    for backend, result in results.items():
        if len(results) > 1:
            precision = result.settings["precision"]
            shown = f"{backend} ({precision})" if precision else backend
            click.echo(f"backend: {shown}")
        click.echo(result.table())
