"""``bislim6d eval MODEL BOP_DIR``: accuracy on a BOP dataset."""

from __future__ import annotations

import json
from pathlib import Path

import click
from tqdm import tqdm

from .. import evaluation
from ..bop import BopDataset, Frame
from ..detection import Detection
from ..errors import ImageReadError
from ..estimator import PoseEstimator
from ..image import read_image
from ..results import write_text_atomic
from .options import MODEL_ARGUMENT, model_options, split_options, timing_summary


@click.command("eval")
@MODEL_ARGUMENT
@click.argument("bop_dir", type=click.Path(path_type=Path))
@split_options
@click.option(
    "--targets",
    type=click.Path(path_type=Path),
    help="BOP test targets JSON (e.g. test_targets_bop19.json): which instances count.",
)
@click.option(
    "--json",
    "json_path",
    type=click.Path(path_type=Path),
    help="Also write the full report (per instance) as JSON here ('-' for stdout).",
)
@model_options
def evaluate(model, bop_dir, split, split_file, targets, json_path, conf, iou, threads,
                     pnp_method, refine, max_det, tta) -> None:  # fmt: skip
    """Score MODEL on BOP_DIR: 2D projection 5 px, ADD(-S) 0.1 d, 5cm5deg, recall.

    Each image is processed with its own camera from scene_camera.json. Metrics use the
    meshes of BOP_DIR/models_eval when present, else BOP_DIR/models.
    """
    dataset = BopDataset(bop_dir, split, split_file)
    target_list = evaluation.read_targets(targets) if targets else None
    estimator = PoseEstimator(model, None, conf, iou, threads, pnp_method, refine, max_det, tta)
    timings, failures = [], []

    def detect(frame: Frame) -> list[Detection]:
        try:
            image = read_image(frame.rgb_path)
        except ImageReadError as exc:
            failures.append(str(exc))
            return []
        detections = estimator(image, camera=frame.K)
        timings.append(estimator.last_timings)
        return detections

    frames = evaluation.frames_to_evaluate(dataset, target_list)
    names = dict(zip(estimator.spec.obj_ids, estimator.spec.class_names, strict=True))
    progress = tqdm(frames, unit="img", desc="eval")
    report = evaluation.evaluate(dataset, detect, target_list, progress, names)
    click.echo(report.table())
    click.echo(
        f"{len(frames)} images, {report.pooled.instances} instances; {timing_summary(timings)}"
    )
    if json_path is not None:
        text = json.dumps(report.to_json(), indent=1)
        if str(json_path) == "-":
            click.echo(text)
        else:
            write_text_atomic(json_path, text)
    if failures:
        click.echo(f"{len(failures)} images could not be read (scored as missed):", err=True)
        for failure in failures:
            click.echo(f"  {failure}", err=True)
        raise SystemExit(1)
